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
