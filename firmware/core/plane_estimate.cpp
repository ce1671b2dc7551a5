#include "plane_estimate.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

namespace phomo {

void reset_plane_estimator(PlaneEstimator* e, const Plane& prior) {
  *e = PlaneEstimator{};
  e->plane = prior;
  e->theta = Eigen::Vector3d(prior.A, prior.B, prior.C);
}

Plane update_plane_estimator(const PlaneEstimatorParams& p, const FeatureParams& f, const Plane& prior,
                             const FeatureVector& s, const PlaneBasis& b, double dt, PlaneEstimator* e) {
  const Eigen::Matrix3d J0 = p.prior_weight * Eigen::Matrix3d::Identity();
  if (e->J.isZero()) e->J = J0;
  if (e->have_prev && dt > 0) {
    // predict: the plane as the commanded twist moved the camera
    const Eigen::Vector3d v = e->twist_prev.head<3>(), w = e->twist_prev.tail<3>();
    const Eigen::Vector3d th = e->theta;
    const Eigen::Vector3d pred = th + dt * (-w.cross(th) + th * th.dot(v));
    // correct: the features' measured change
    FeatureVector ds;
    feature_error(f, s, e->s_prev, &ds);  // the orientation's change wrapped like an error
    const Vector6d vdt = e->twist_prev * dt;
    Eigen::Matrix<double, kMaxFeatures, 3> Phi;
    Phi.col(0) = b.LA * vdt;
    Phi.col(1) = b.LB * vdt;
    Phi.col(2) = b.LC * vdt;
    FeatureVector y = ds - b.L0 * vdt;
    for (int i = f.size(); i < kMaxFeatures; ++i) {
      Phi.row(i).setZero();
      y[i] = 0;
    }
    if (Phi.allFinite() && y.allFinite() && pred.allFinite()) {
      Eigen::Matrix3d Jp = p.forgetting * e->J;
      for (int i = 0; i < 3; ++i) Jp(i, i) = std::max(Jp(i, i), J0(i, i));
      const Eigen::Matrix3d Jn = Jp + Phi.transpose() * Phi;
      const Eigen::Vector3d tn = Jn.ldlt().solve(Jp * pred + Phi.transpose() * y);
      if (tn.allFinite()) {
        e->J = Jn;
        e->theta = tn;
      }
    }
  }
  // clamped to a plane in front of the camera; theta keeps the clamped value too
  const double c0 = prior.C;
  Plane q;
  q.C = std::clamp(e->theta[2], 0.1 * c0, 10.0 * c0);
  q.A = std::clamp(e->theta[0], -2.0 * q.C, 2.0 * q.C);
  q.B = std::clamp(e->theta[1], -2.0 * q.C, 2.0 * q.C);
  e->theta = Eigen::Vector3d(q.A, q.B, q.C);
  e->plane = q;
  e->s_prev = s;
  e->have_prev = true;
  return e->plane;
}

}  // namespace phomo
