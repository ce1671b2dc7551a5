// Rigid poses and twists in ViSP's convention: cMo is the object (target) frame expressed
// in the camera frame, X_c = R X_o + t; a camera twist (v, w) is expressed in the camera
// frame, and moving with it for dt gives oMc <- oMc exp([v w] dt).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "interaction.hpp"

namespace phomo {

using Vector6d = Eigen::Matrix<double, 6, 1>;

struct Pose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();

  Pose inverse() const { return Pose{R.transpose(), -(R.transpose() * t)}; }
  Pose operator*(const Pose& o) const { return Pose{R * o.R, R * o.t + t}; }
  Eigen::Vector3d operator*(const Eigen::Vector3d& X) const { return R * X + t; }
};

// Rotation from a theta-u vector (axis times angle, radians).
Eigen::Matrix3d rotation_from_theta_u(const Eigen::Vector3d& tu);
Eigen::Vector3d theta_u_from_rotation(const Eigen::Matrix3d& R);
// Pose from (tx, ty, tz, theta-u x, y, z): ViSP's vpPoseVector order.
Pose pose_from_vector(const Vector6d& p);
Vector6d vector_from_pose(const Pose& T);

// Exponential map of a twist (v, w) applied for dt: the exact constant-twist displacement.
Pose se3_exp(const Vector6d& twist, double dt);

// Camera pose after moving with the camera-frame twist for dt: cMo' = (oMc exp)^-1.
Pose move_camera(const Pose& cMo, const Vector6d& twist, double dt);

// A twist expressed in another frame of the same rigid body: with aMb the pose of frame b
// in frame a (X_a = R X_b + t), the twist (v_b, w_b) of b is, in a,
//   w_a = R w_b,   v_a = R v_b + t x (R w_b)
// (the adjoint of aMb). The hand-eye mapping: the flange twist from the camera twist is
// twist_in_frame(eMc, v_c); the camera twist from the flange twist is
// twist_in_frame(eMc.inverse(), v_e). Moving b with (v_b, w_b) and a with (v_a, w_a) is
// then the same rigid motion: a' = a exp(v_a dt), b' = a' aMb = b exp(v_b dt).
Vector6d twist_in_frame(const Pose& aMb, const Vector6d& twist_b);

// The target plane z_o = 0 in the camera frame as 1/Z = A x + B y + C.
Plane plane_from_pose(const Pose& cMo);

}  // namespace phomo
