// Poses of the thesis's experiments, for the closed-loop and alignment tests.
#pragma once

#include <cmath>

#include "pose.hpp"

namespace phomo::test {

constexpr double kDeg = M_PI / 180.0;

// A displacement c*Mc: translation (m) and theta-u (degrees).
inline Vector6d disp(double tx, double ty, double tz, double rx_deg, double ry_deg, double rz_deg) {
  Vector6d d;
  d << tx, ty, tz, rx_deg * kDeg, ry_deg * kDeg, rz_deg * kDeg;
  return d;
}

// The start cMo from the displacement c*Mc of the thesis's experiments: cMo = (c*Mc)^-1 c*Mo.
inline Pose start_from(const Pose& desired, const Vector6d& d) { return pose_from_vector(d).inverse() * desired; }

// cMc* of a start, from the poses: X_c = cMo oMc* X_c*.
inline Pose truth(const Pose& cMo, const Pose& desired) { return cMo * desired.inverse(); }

inline double angle_of(const Eigen::Matrix3d& R) { return theta_u_from_rotation(R).norm(); }

}  // namespace phomo::test
