#include "control.hpp"

#include <Eigen/SVD>
#include <cmath>

namespace phomo {

const char* lhat_mode_name(LhatMode m) {
  switch (m) {
    case LhatMode::current: return "current";
    case LhatMode::desired: return "desired";
    case LhatMode::mean: return "mean";
  }
  return "?";
}

bool parse_lhat_mode(const std::string& s, LhatMode* out) {
  if (s == "current") *out = LhatMode::current;
  else if (s == "desired") *out = LhatMode::desired;
  else if (s == "mean") *out = LhatMode::mean;
  else return false;
  return true;
}

void lhat_from(LhatMode mode, const FeatureMatrix& L, const FeatureMatrix& L_star, FeatureMatrix* Lhat) {
  switch (mode) {
    case LhatMode::current: *Lhat = L; break;
    case LhatMode::desired: *Lhat = L_star; break;
    case LhatMode::mean: *Lhat = 0.5 * (L + L_star); break;
  }
}

namespace {
using Mat6 = Eigen::Matrix<double, 6, 6>;

// The n x n block of Lhat on the controlled columns, zero-padded to 6 x 6 so that one
// fixed-size SVD (no heap) serves both feature sets. The padding only adds zero singular
// values at the end of the sorted list, and its singular vectors never mix with the
// block's for non-zero singular values.
Mat6 padded_block(const FeatureParams& f, const FeatureMatrix& Lhat, std::array<int, 6>* cols, int* n) {
  *n = feature_columns(f, cols);
  Mat6 B = Mat6::Zero();
  for (int i = 0; i < *n; ++i)
    for (int j = 0; j < *n; ++j) B(i, j) = Lhat(i, (*cols)[j]);
  return B;
}
}  // namespace

double condition_number(const Mat6& M, int n) {
  Mat6 B = Mat6::Zero();
  B.topLeftCorner(n, n) = M.topLeftCorner(n, n);
  const Eigen::JacobiSVD<Mat6> svd(B);
  const auto& sv = svd.singularValues();
  return sv[n - 1] > 0 ? sv[0] / sv[n - 1] : INFINITY;
}

double lhat_condition(const FeatureParams& f, const FeatureMatrix& Lhat) {
  std::array<int, 6> cols;
  int n = 0;
  const Mat6 B = padded_block(f, Lhat, &cols, &n);  // sets n before it is read
  return condition_number(B, n);
}

ControlResult control_step(const ControlParams& c, const FeatureParams& f, const FeatureMatrix& Lhat,
                           const FeatureVector& e) {
  ControlResult r;
  std::array<int, 6> cols;
  int n;
  const Mat6 B = padded_block(f, Lhat, &cols, &n);
  const Eigen::JacobiSVD<Mat6> svd(B, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const auto& sv = svd.singularValues();
  const double smax = sv[0], smin = sv[n - 1];
  r.condition = smin > 0 ? smax / smin : INFINITY;
  Eigen::Matrix<double, 6, 1> rhs = Eigen::Matrix<double, 6, 1>::Zero();
  for (int i = 0; i < n; ++i) rhs[i] = e[i];
  const Eigen::Matrix<double, 6, 1> ut = svd.matrixU().transpose() * rhs;
  Eigen::Matrix<double, 6, 1> y = Eigen::Matrix<double, 6, 1>::Zero();
  // Above max_condition: damped least squares with mu = smax / max_condition, which bounds
  // the gain of every direction by max_condition / (2 smax) instead of 1 / smin.
  r.damped = !(r.condition <= c.max_condition);
  const double mu = r.damped ? smax / c.max_condition : 0.0;
  for (int i = 0; i < n; ++i) {
    const double s = sv[i];
    const double inv = r.damped ? (s > 0 ? s / (s * s + mu * mu) : 0.0) : 1.0 / s;
    y[i] = inv * ut[i];
  }
  const Eigen::Matrix<double, 6, 1> sol = svd.matrixV() * y;
  r.twist.setZero();
  for (int j = 0; j < n; ++j) r.twist[cols[j]] = -c.gain * sol[j];
  r.finite = r.twist.allFinite();
  if (!r.twist.allFinite()) r.twist.setZero();
  r.saturated = saturate(&r.twist, c.max_linear, c.max_angular);
  return r;
}

namespace {
// The factor that brings a norm n within the limit lim (a limit that is not a positive number
// allows nothing).
double within(double n, double lim) {
  if (!(lim > 0)) return n > 0 ? 0.0 : 1.0;
  return n > lim ? lim / n : 1.0;
}
}  // namespace

bool saturate(Vector6d* v, double max_linear, double max_angular) {
  const double k = std::min(within(v->head<3>().norm(), max_linear), within(v->tail<3>().norm(), max_angular));
  if (k < 1.0) *v *= k;
  return k < 1.0;
}

bool limit_acceleration(const Vector6d& previous, Vector6d* next, double dt, double max_linear_accel,
                        double max_angular_accel) {
  if (!(dt > 0)) dt = 0;  // no time: no change
  const Vector6d d = *next - previous;
  const double k = std::min(within(d.head<3>().norm(), max_linear_accel * dt), within(d.tail<3>().norm(), max_angular_accel * dt));
  if (k >= 1.0) return false;
  *next = previous + k * d;
  return true;
}

}  // namespace phomo
