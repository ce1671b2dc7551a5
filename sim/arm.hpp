// The six-joint arm's driver: turns a commanded camera twist (camera frame) into joint
// velocities through the camera site's Jacobian with damped least squares,
//   qdot = J^T (J J^T + lambda^2 I)^-1 [R_wc v; R_wc w],
// holds joints that are at a limit and pushing into it (the others share the motion),
// stops the arm when the twist is no longer achievable that way, and scales the whole
// qdot so no joint exceeds the speed limit (direction kept). Runs at the physics rate.
#pragma once

#include <Eigen/Core>
#include <array>
#include <mujoco/mujoco.h>

#include "pose.hpp"

namespace phomo::sim {

constexpr int kArmJoints = 6;

struct ArmDriver {
  const mjModel* m = nullptr;
  int site = -1;                               // the camera site
  std::array<int, kArmJoints> qpos{}, dof{};   // addresses of the six hinges
  std::array<double, kArmJoints> lo{}, hi{};
  double damping = 0.01, max_speed = 2.0, margin = 0.01;  // rad
  int blocked = 0;                             // joints held at a limit last call
  bool stopped_at_limit = false;               // the twist was not achievable: all held

  // Joint velocities for the camera twist at the current state (d's kinematics current).
  Eigen::Matrix<double, 6, 1> joint_velocities(const mjData* d, const Vector6d& twist_camera,
                                               const Eigen::Matrix3d& R_wc);
  // The 6x6 Jacobian of the camera site (rows: world linear, world angular).
  Eigen::Matrix<double, 6, 6> jacobian(const mjData* d) const;
};

ArmDriver make_arm_driver(const mjModel* m, const char* site, double damping, double max_speed);

}  // namespace phomo::sim
