#include "features.hpp"

#include <cmath>
#include <unsupported/Eigen/AutoDiff>

#include "moments.hpp"

namespace phomo {

namespace {

using Dual = Eigen::AutoDiffScalar<Eigen::Matrix<double, 6, 1>>;

// atan2 for both scalar types. Eigen's AutoDiff atan2 returns a dynamic-size derivative
// (a heap allocation per call), so the dual version is written out:
// d atan2(a, b) = (b da - a db) / (a^2 + b^2).
inline double atan2_(double a, double b) { return std::atan2(a, b); }
inline Dual atan2_(const Dual& a, const Dual& b) {
  const double r2 = a.value() * a.value() + b.value() * b.value();
  return Dual(std::atan2(a.value(), b.value()),
              (b.value() * a.derivatives() - a.value() * b.derivatives()) / r2);
}

constexpr double kBinom[4][4] = {{1, 0, 0, 0}, {1, 1, 0, 0}, {1, 2, 1, 0}, {1, 3, 3, 1}};

// Works for double and Dual alike. m: 10 moments of order <= 3.
template <typename S>
struct Geometry {
  S xg, yg, alpha, mu[10];
};

template <typename S>
S power(const S& x, int k) {
  S r = S(1.0);
  for (int i = 0; i < k; ++i) r = r * x;
  return r;
}

// The branch of 1/2 atan2 nearest ref (adding k pi changes no derivative).
inline double branch_offset(double principal, double ref) {
  return std::isfinite(ref) ? M_PI * std::round((ref - principal) / M_PI) : 0.0;
}
inline double value_of(double x) { return x; }
inline double value_of(const Dual& x) { return x.value(); }

template <typename S>
Geometry<S> geometry(const S* m, double alpha_ref) {
  Geometry<S> g;
  g.xg = m[moment_index(1, 0)] / m[0];
  g.yg = m[moment_index(0, 1)] / m[0];
  // mu_pq = sum_k sum_l C(p,k) C(q,l) (-xg)^(p-k) (-yg)^(q-l) m_kl
  const S nx = -g.xg, ny = -g.yg;
  for (int p = 0; p <= 3; ++p)
    for (int q = 0; p + q <= 3; ++q) {
      S acc = S(0.0);
      for (int k = 0; k <= p; ++k)
        for (int l = 0; l <= q; ++l)
          acc = acc + kBinom[p][k] * kBinom[q][l] * power(nx, p - k) * power(ny, q - l) * m[moment_index(k, l)];
      g.mu[moment_index(p, q)] = acc;
    }
  const S mu11 = g.mu[moment_index(1, 1)], mu20 = g.mu[moment_index(2, 0)], mu02 = g.mu[moment_index(0, 2)];
  const S num = 2.0 * mu11, den = mu20 - mu02;
  g.alpha = 0.5 * atan2_(num, den);
  g.alpha = g.alpha + branch_offset(value_of(g.alpha), alpha_ref);
  return g;
}

// rs_k at the shift point at angle `delta` from the orientation axis (2.114, 2.102, 2.107-2.112).
template <typename S>
S shifted_ratio(const Geometry<S>& g, const S& m00, double delta, int rs) {
  using std::cos;
  using std::pow;
  using std::sin;
  using std::sqrt;
  const S r = sqrt(m00);
  const S xs = r * cos(g.alpha + delta), ys = r * sin(g.alpha + delta);
  S t[10];  // shifted moments mu~_pq
  for (int p = 0; p <= 3; ++p)
    for (int q = 0; p + q <= 3; ++q) {
      S acc = S(0.0);
      for (int k = 0; k <= p; ++k)
        for (int l = 0; l <= q; ++l)
          acc = acc + kBinom[p][k] * kBinom[q][l] * power(xs, k) * power(ys, l) * g.mu[moment_index(p - k, q - l)];
      t[moment_index(p, q)] = acc;
    }
  auto T = [&](int p, int q) -> const S& { return t[moment_index(p, q)]; };
  const S Is1 = T(2, 0) * T(0, 2) - T(1, 1) * T(1, 1);
  const S Is2 = -T(3, 0) * T(1, 2) + T(2, 1) * T(2, 1) - T(0, 3) * T(2, 1) + T(1, 2) * T(1, 2);
  const S Is3 = 3.0 * T(3, 0) * T(1, 2) + T(3, 0) * T(3, 0) + 3.0 * T(0, 3) * T(2, 1) + T(0, 3) * T(0, 3);
  switch (rs) {
    case 1: return Is2 / pow(Is1, 1.25);
    case 2: return Is3 / pow(Is1, 1.25);
    default: return Is3 / Is2;
  }
}

template <typename S>
void features(const FeatureParams& p, const S* m, S* out) {
  using std::sqrt;
  const Geometry<S> g = geometry(m, p.alpha_ref);
  const S an = p.z_star * sqrt(p.a_star / m[0]);
  out[0] = g.xg * an;
  out[1] = g.yg * an;
  out[2] = an;
  if (p.set == FeatureSet::dof6) {
    out[3] = shifted_ratio(g, m[0], p.d1, p.rs);
    out[4] = shifted_ratio(g, m[0], p.d2, p.rs);
    out[5] = g.alpha;
  } else {
    out[3] = g.alpha;
  }
}

}  // namespace

const char* feature_name(const FeatureParams& p, int i) {
  static const char* k6[3][6] = {{"xn", "yn", "an", "rs1_p1", "rs1_p2", "alpha"},
                                 {"xn", "yn", "an", "rs2_p1", "rs2_p2", "alpha"},
                                 {"xn", "yn", "an", "rs3_p1", "rs3_p2", "alpha"}};
  static const char* k4[4] = {"xn", "yn", "an", "alpha"};
  if (p.set == FeatureSet::dof4) return k4[i];
  return k6[(p.rs >= 1 && p.rs <= 3 ? p.rs : 3) - 1][i];
}

int feature_columns(const FeatureParams& p, std::array<int, 6>* cols) {
  if (p.set == FeatureSet::dof4) {
    *cols = {kVx, kVy, kVz, kWz, -1, -1};
    return 4;
  }
  *cols = {kVx, kVy, kVz, kWx, kWy, kWz};
  return 6;
}

void compute_features(const FeatureParams& p, const double* m, FeatureVector* s) {
  double out[kMaxFeatures] = {};
  features<double>(p, m, out);
  s->setZero();
  for (int i = 0; i < p.size(); ++i) (*s)[i] = out[i];
}

void compute_features_and_interaction(const FeatureParams& p, const double* m, const double* Lm,
                                      FeatureVector* s, FeatureMatrix* L) {
  Dual md[10];
  for (int i = 0; i < 10; ++i) {
    md[i].value() = m[i];
    for (int j = 0; j < 6; ++j) md[i].derivatives()[j] = Lm[6 * i + j];
  }
  Dual out[kMaxFeatures];
  features<Dual>(p, md, out);
  s->setZero();
  L->setZero();
  for (int i = 0; i < p.size(); ++i) {
    (*s)[i] = out[i].value();
    L->row(i) = out[i].derivatives().transpose();
  }
}

void feature_error(const FeatureParams& p, const FeatureVector& s, const FeatureVector& s_star,
                   FeatureVector* e) {
  *e = s - s_star;
  const int a = alpha_index(p);
  double d = (*e)[a];
  // wrap to (-pi/2, pi/2]
  d = std::fmod(d + M_PI / 2, M_PI);
  if (d <= 0) d += M_PI;
  (*e)[a] = d - M_PI / 2;
  for (int i = p.size(); i < kMaxFeatures; ++i) (*e)[i] = 0.0;
}

MomentGeometry moment_geometry(const double* m) {
  const Geometry<double> g = geometry(m, NAN);
  MomentGeometry out;
  out.xg = g.xg;
  out.yg = g.yg;
  out.alpha = g.alpha;
  for (int i = 0; i < 10; ++i) out.mu[i] = g.mu[i];
  return out;
}

}  // namespace phomo
