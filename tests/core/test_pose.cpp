// Rotations and the exponential map, against independent constructions.
#include <gtest/gtest.h>

#include <cmath>

#include "pose.hpp"

using namespace phomo;

TEST(Pose, ThetaURoundTripIncludingNearPi) {
  for (double angle : {0.0, 1e-9, 1e-4, 0.5, 2.0, M_PI - 1e-3, M_PI - 1e-9})
    for (Eigen::Vector3d axis : {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0.3, -0.5, 0.8).normalized(),
                                 Eigen::Vector3d(-0.6, 0.0, 0.8)}) {
      const Eigen::Vector3d tu = axis * angle;
      const Eigen::Matrix3d R = rotation_from_theta_u(tu);
      // independent: Eigen's AngleAxis
      const Eigen::Matrix3d Re = Eigen::AngleAxisd(angle, axis).toRotationMatrix();
      EXPECT_LT((R - Re).norm(), 1e-12);
      EXPECT_LT((R * R.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
      EXPECT_LT((theta_u_from_rotation(R) - tu).norm(), 1e-6 + 1e-9 * angle) << angle;
    }
}

TEST(Pose, ExpMatchesManySmallSteps) {
  // A constant twist integrated by 1e5 tiny first-order steps approaches the exact exp.
  Vector6d v;
  v << 0.2, -0.1, 0.3, 0.5, -0.4, 0.7;
  const Pose exact = se3_exp(v, 1.0);
  Pose T;
  const int n = 100000;
  for (int i = 0; i < n; ++i) {
    Pose step{rotation_from_theta_u(v.tail<3>() / n), v.head<3>() / n};
    T = T * step;
  }
  EXPECT_LT((T.t - exact.t).norm(), 1e-5);
  EXPECT_LT((T.R - exact.R).norm(), 1e-5);
}

// The hand-eye mapping against the motion itself: the flange moved with the mapped twist
// carries the camera exactly where the camera twist takes it (exp maps composed, not a
// first-order check), for a generic eMc; and the inverse mapping returns the twist.
TEST(Pose, TwistInAnotherFrameIsTheSameRigidMotion) {
  Pose eMc;
  eMc.R = rotation_from_theta_u(Eigen::Vector3d(0.3, -0.5, 1.1));
  eMc.t = Eigen::Vector3d(0.02, -0.07, 0.11);
  Pose wMe;
  wMe.R = rotation_from_theta_u(Eigen::Vector3d(-0.2, 0.4, 0.1));
  wMe.t = Eigen::Vector3d(0.5, 0.1, 0.9);
  Vector6d vc;
  vc << 0.03, -0.05, 0.02, 0.2, -0.1, 0.35;
  const Vector6d ve = twist_in_frame(eMc, vc);
  for (double dt : {0.04, 0.5, 2.0}) {
    const Pose cam_by_camera = (wMe * eMc) * se3_exp(vc, dt);
    const Pose cam_by_flange = (wMe * se3_exp(ve, dt)) * eMc;
    EXPECT_LT((cam_by_camera.t - cam_by_flange.t).norm(), 1e-12) << dt;
    EXPECT_LT((cam_by_camera.R - cam_by_flange.R).norm(), 1e-12) << dt;
  }
  EXPECT_LT((twist_in_frame(eMc.inverse(), ve) - vc).norm(), 1e-14);
  // the documented formula, written out: w_e = R w_c, v_e = R v_c + t x (R w_c)
  const Eigen::Vector3d w = eMc.R * vc.tail<3>();
  EXPECT_LT((ve.head<3>() - (eMc.R * vc.head<3>() + eMc.t.cross(w))).norm(), 1e-15);
}
