// Online estimate of the plane 1/Z = A x + B y + C that the current interaction matrix
// needs, from the image alone: the features' measured change between two frames against
// the change the commanded twist predicts.
//
// L_m is affine in (A, B, C) (the translational columns are linear in them, the
// rotational ones do not depend on them), and so is L_s = (ds/dm) L_m. With
// L_s(plane) = L0 + A LA + B LB + C LC, a twist v held for dt changes the features by
//   s(k) - s(k-1) - L0 v dt  =  [LA v, LB v, LC v] dt (A, B, C)^T  + noise,
// one linear equation in (A, B, C) per feature and frame. Between frames the estimate moves
// as a static plane does in a moving camera's frame, theta = (A, B, C) = n / d:
//   theta' = -w x theta + theta (theta . v)
// and its information decays by the forgetting factor (never below the prior's); each
// frame's equations are then added (recursive least squares in information form). A
// camera at rest adds no information and leaves the estimate where it is. The depth (C) is
// well observed by xn, yn, an; the tilt (A, B) only through second-order terms, weakly
// (figures in docs/validation.md). The simulator's ground truth only validates it (tests,
// phomo-study traces).
#pragma once

#include <Eigen/Core>

#include "features.hpp"
#include "interaction.hpp"
#include "pose.hpp"

namespace phomo {

struct PlaneEstimatorParams {
  bool enabled = false;
  double forgetting = 0.98;    // weight of the past per frame (0.98: ~50 frames)
  double prior_weight = 1e-5;  // information of the prior plane, in the units of (L v dt)^2
};

struct PlaneEstimator {
  Eigen::Matrix3d J = Eigen::Matrix3d::Zero();  // information of the estimate
  Eigen::Vector3d theta = Eigen::Vector3d::Zero();  // (A, B, C) before clamping
  Plane plane;                                  // the estimate
  FeatureVector s_prev = FeatureVector::Zero();
  Vector6d twist_prev = Vector6d::Zero();
  bool have_prev = false;
};

// The plane sensitivities of L_s at the current moments: L_s = L0 + A LA + B LB + C LC.
struct PlaneBasis {
  FeatureMatrix L0, LA, LB, LC;
};

void reset_plane_estimator(PlaneEstimator* e, const Plane& prior);

// One update: s, the basis at s, the twist applied since the previous frame over dt
// seconds (dt <= 0: no update). Returns the estimate, clamped to a plane in front of the
// camera (1/(10 Z*) <= C <= 10/Z*, |A|, |B| <= 2 C: tilts up to 63 deg).
Plane update_plane_estimator(const PlaneEstimatorParams& p, const FeatureParams& f, const Plane& prior,
                             const FeatureVector& s, const PlaneBasis& basis, double dt, PlaneEstimator* e);

}  // namespace phomo
