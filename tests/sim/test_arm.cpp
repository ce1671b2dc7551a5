// The arm plant's driver: the commanded camera twist is achieved (measured from the
// camera site over the physics), and joints stop cleanly at their limits.
#include <gtest/gtest.h>

#include <cmath>

#include "world.hpp"

using namespace phomo;
using namespace phomo::sim;

namespace {
Scene arm_scene() {
  Scene s = default_scene();
  s.plant = "arm";
  s.width = 64;
  s.height = 48;
  return s;
}

// The constant camera-frame twist that takes pose a to pose b in time t: log(a^-1 b)/t,
// from the camera's world poses (first-order log: the step is small).
Vector6d measured_twist(const Pose& wMc_a, const Pose& wMc_b, double t) {
  const Pose d = wMc_a.inverse() * wMc_b;
  const Eigen::Vector3d w = theta_u_from_rotation(d.R);
  // translation part of the SE(3) log: V^-1 t
  const double th = w.norm();
  Eigen::Matrix3d W;
  W << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  Eigen::Matrix3d V = Eigen::Matrix3d::Identity();
  if (th > 1e-12) V += (1 - std::cos(th)) / (th * th) * W + (th - std::sin(th)) / (th * th * th) * W * W;
  Vector6d v;
  v.head<3>() = V.inverse() * d.t / t;
  v.tail<3>() = w / t;
  return v;
}
}  // namespace

TEST(Arm, AchievesTheCommandedCameraTwist) {
  World world(arm_scene());
  Vector6d v;
  v << 0.03, -0.02, 0.025, 0.06, -0.05, 0.1;
  // let the joint-velocity actuators settle on the command
  for (int i = 0; i < 5; ++i) world.move_camera(v, 0.04);
  const Pose a = world.camera().inverse();  // camera in the target frame (fixed target)
  const double T = 0.2;
  for (int i = 0; i < 5; ++i) world.move_camera(v, 0.04);
  const Pose b = world.camera().inverse();
  const Vector6d got = measured_twist(a, b, T);
  const double rel = (got - v).norm() / v.norm();
  std::printf("[ arm ] commanded %.4f %.4f %.4f %.4f %.4f %.4f achieved %.4f %.4f %.4f %.4f %.4f %.4f: relative error %.2e\n",
              v[0], v[1], v[2], v[3], v[4], v[5], got[0], got[1], got[2], got[3], got[4], got[5], rel);
  EXPECT_LT(rel, 0.01);
  EXPECT_EQ(world.arm_driver().blocked, 0);
}

TEST(Arm, StopsCleanlyAtJointLimits) {
  World world(arm_scene());
  const ArmDriver& drv = world.arm_driver();
  Vector6d spin = Vector6d::Zero();
  spin[5] = 1.5;  // roll about the optical axis: j6 (range +-3 rad) runs into its limit
  double peak_over = 0;
  for (int i = 0; i < 150; ++i) {
    world.move_camera(spin, 0.04);
    for (int j = 0; j < kArmJoints; ++j) {
      const double q = world.data()->qpos[drv.qpos[j]];
      peak_over = std::max({peak_over, q - drv.hi[j], drv.lo[j] - q});
    }
  }
  const mjData* d = world.data();
  std::printf("[ arm ] after 6 s of roll: blocked joints %d, stopped %d, worst excursion past a limit %.2e rad, joint speeds",
              drv.blocked, drv.stopped_at_limit, peak_over);
  for (int j = 0; j < kArmJoints; ++j) std::printf(" %.1e", d->qvel[drv.dof[j]]);
  std::printf("\n");
  EXPECT_GE(drv.blocked, 1);
  EXPECT_TRUE(drv.stopped_at_limit);
  EXPECT_LT(peak_over, 1e-3);  // within a milliradian of the range
  for (int j = 0; j < kArmJoints; ++j) EXPECT_LT(std::fabs(d->qvel[drv.dof[j]]), 0.05) << "joint " << j + 1;
  for (int j = 0; j < world.model()->nq; ++j) EXPECT_TRUE(std::isfinite(d->qpos[j]));
}
