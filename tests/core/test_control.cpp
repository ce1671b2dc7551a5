// The control law's solve and saturation against direct linear algebra.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>

#include "control.hpp"

using namespace phomo;

TEST(Control, SolvesTheSquareSystemOnTheControlledColumns) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> U(-1, 1);
  FeatureMatrix L;
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) L(i, j) = U(rng) + (i == j ? 3.0 : 0.0);
  FeatureVector e;
  for (int i = 0; i < 6; ++i) e[i] = U(rng);
  ControlParams c;
  c.max_linear = c.max_angular = INFINITY;  // the solve, not the limits
  c.gain = 0.7;
  FeatureParams six;
  const ControlResult r6 = control_step(c, six, L, e);
  const Vector6d expect6 = -0.7 * L.partialPivLu().solve(e);
  EXPECT_LT((r6.twist - expect6).norm(), 1e-12 * expect6.norm());
  EXPECT_NEAR(r6.condition, condition_number(L, 6), 1e-9 * r6.condition);
  EXPECT_FALSE(r6.damped);
  // 4 DOF: rows 0-3 on columns vx vy vz wz; wx, wy stay zero
  FeatureParams four;
  four.set = FeatureSet::dof4;
  Eigen::Matrix4d L4;
  const int cols[4] = {kVx, kVy, kVz, kWz};
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) L4(i, j) = L(i, cols[j]);
  const Eigen::Vector4d v4 = -0.7 * L4.partialPivLu().solve(e.head<4>());
  const ControlResult r4 = control_step(c, four, L, e);
  for (int j = 0; j < 4; ++j) EXPECT_NEAR(r4.twist[cols[j]], v4[j], 1e-12 * v4.norm());
  EXPECT_EQ(r4.twist[kWx], 0.0);
  EXPECT_EQ(r4.twist[kWy], 0.0);
}

TEST(Control, IllConditionedIsDampedFiniteAndFlagged) {
  FeatureMatrix L = FeatureMatrix::Identity();
  L.row(4) = L.row(3);  // two equal rows: singular (the D1 = D2 case)
  FeatureVector e = FeatureVector::Constant(0.1);
  ControlParams c;
  c.max_linear = c.max_angular = INFINITY;  // the solve, not the limits
  c.max_condition = 1e4;
  const ControlResult r = control_step(c, FeatureParams{}, L, e);
  EXPECT_TRUE(r.damped);
  EXPECT_TRUE(r.finite);
  EXPECT_TRUE(r.twist.allFinite());
  EXPECT_FALSE(std::isfinite(r.condition) && r.condition < 1e12);
  EXPECT_LT(r.twist.norm(), c.gain * 1e4 * e.norm());
  // a non-finite error gives a zero twist, flagged
  e[2] = NAN;
  const ControlResult n = control_step(c, FeatureParams{}, FeatureMatrix::Identity(), e);
  EXPECT_FALSE(n.finite);
  EXPECT_EQ(n.twist.norm(), 0.0);
}

TEST(Control, SaturationKeepsTheDirection) {
  Vector6d v;
  v << 3, -4, 0, 0.2, 0.1, -0.2;  // |v| = 5, |w| = 0.3
  Vector6d s = v;
  EXPECT_TRUE(saturate(&s, 1.0, INFINITY));
  EXPECT_NEAR(s.head<3>().norm(), 1.0, 1e-12);
  EXPECT_NEAR((s / s.norm() - v / v.norm()).norm(), 0.0, 1e-12);
  s = v;
  EXPECT_TRUE(saturate(&s, 10.0, 0.15));
  EXPECT_NEAR(s.tail<3>().norm(), 0.15, 1e-12);
  s = v;
  EXPECT_FALSE(saturate(&s, 10.0, 1.0));
  EXPECT_EQ(s, v);
  s = v;
  EXPECT_FALSE(saturate(&s, INFINITY, INFINITY));  // only an infinite limit lets anything through
  EXPECT_EQ(s, v);
}

// A limit of 0, a negative or a NaN one is no licence: the twist becomes zero, and a zero
// twist stays zero (issue 21: 0 meant "unlimited" and let 0.33-1.6 m/s through).
TEST(Control, AZeroOrNaNSpeedLimitHoldsStill) {
  Vector6d v;
  v << 3, -4, 0, 0.2, 0.1, -0.2;
  for (double bad : {0.0, -1.0, std::nan("")}) {
    Vector6d s = v;
    EXPECT_TRUE(saturate(&s, bad, 1.0)) << bad;
    EXPECT_EQ(s.norm(), 0.0) << bad;
    s = v;
    EXPECT_TRUE(saturate(&s, 10.0, bad)) << bad;
    EXPECT_EQ(s.norm(), 0.0) << bad;
    Vector6d z = Vector6d::Zero();
    EXPECT_FALSE(saturate(&z, bad, bad));
    EXPECT_EQ(z.norm(), 0.0);
    // and an acceleration limit that is no number allows no change at all
    Vector6d next = v;
    EXPECT_TRUE(limit_acceleration(Vector6d::Zero(), &next, 0.04, bad, 1.0)) << bad;
    EXPECT_EQ(next.norm(), 0.0) << bad;
  }
}

// A step to a large twist ramps at the limits, direction kept; a small change passes.
TEST(Control, AccelerationLimitRampsAStepWholeAndKeepsItsDirection) {
  Vector6d prev = Vector6d::Zero(), target;
  target << 0.3, -0.4, 0.0, 0.0, 0.0, 1.0;  // |dv| 0.5 m/s, |dw| 1 rad/s
  Vector6d v = prev;
  int frames = 0;
  const double dt = 0.04, a_lin = 0.5, a_ang = 4.0;  // linear binds: 0.02 m/s a frame
  while ((v - target).norm() > 1e-12 && frames < 1000) {
    Vector6d next = target;
    const Vector6d before = v;
    limit_acceleration(before, &next, dt, a_lin, a_ang);
    EXPECT_LE((next - before).head<3>().norm(), a_lin * dt + 1e-12);
    EXPECT_LE((next - before).tail<3>().norm(), a_ang * dt + 1e-12);
    // the change points at the target: the ramp goes straight there
    const Vector6d d = next - before, full = target - before;
    EXPECT_LT((d - full * (d.norm() / full.norm())).norm(), 1e-12);
    v = next;
    ++frames;
  }
  EXPECT_EQ(frames, 25);  // 0.5 m/s at 0.5 m/s^2 = 1 s = 25 frames of 0.04 s
  Vector6d small = target + Vector6d::Constant(1e-3);
  EXPECT_FALSE(limit_acceleration(target, &small, dt, a_lin, a_ang));
  Vector6d any = -target;
  EXPECT_FALSE(limit_acceleration(target, &any, dt, INFINITY, INFINITY));  // only infinite: no limit
  EXPECT_EQ(any, -target);
  EXPECT_TRUE(limit_acceleration(target, &any, 0.0, a_lin, a_ang));  // no time: no change
  EXPECT_EQ(any, target);
}
