// Features and their interaction matrix L_s: against central finite differences of the
// features of rendered images (every weight, 4 and 6 DOF, parallel and tilted poses),
// the parallel-plane structure of plain moments (thesis 2.113, MATH.md section 5), and
// the control law closing the loop on the test renderer.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "control.hpp"
#include "moment_features.hpp"
#include "plane_render.hpp"

using namespace phomo;

namespace {

struct WeightCase {
  Weight w;
  test::Texture tex;
};

std::vector<WeightCase> weights(const Intrinsics& cam) {
  const double r = cam.r_border();
  return {{Weight{}, test::target_on_black(0.22)},
          {Weight{WeightKind::gauss, 1.0, weight_a_for_border(WeightKind::gauss, 1.0, 1e-10, r)},
           test::dense_texture()},
          {Weight{WeightKind::quartic, 1.0, weight_a_for_border(WeightKind::quartic, 1.0, 1e-10, r)},
           test::dense_texture()}};
}

Pose parallel_pose() {
  return Pose{rotation_from_theta_u(Eigen::Vector3d(0, 0, 0.3)), Eigen::Vector3d(0.01, -0.02, 1.0)};
}
Pose tilted_pose() {
  return Pose{rotation_from_theta_u(Eigen::Vector3d(0.2, -0.15, 0.4)), Eigen::Vector3d(0.03, -0.02, 1.1)};
}

struct Eval {
  FeatureVector s;
  FeatureMatrix L;
};

Eval evaluate(const MomentFeatureModel& model, const Pose& cMo, const test::Texture& tex) {
  MomentFeatureData data = make_moment_feature_data(model);
  const test::Rendered img = test::render_plane(model.moments.camera, cMo, tex);
  Eval e;
  EXPECT_EQ(moment_features(model, data, img.view(), plane_from_pose(cMo), &e.s, &e.L), MomentStatus::ok);
  return e;
}

FeatureParams params(FeatureSet set, double a_star) {
  FeatureParams p;
  p.set = set;
  p.z_star = 1.0;
  p.a_star = a_star;
  return p;
}

}  // namespace

TEST(Features, InteractionAgreesWithFiniteDifferencesOfRenderedFeatures) {
  const Intrinsics cam = test::fd_camera();
  for (const WeightCase& wc : weights(cam))
    for (FeatureSet set : {FeatureSet::dof4, FeatureSet::dof6})
      for (const auto& [pose_name, pose] : {std::pair{"parallel", parallel_pose()}, std::pair{"tilted", tilted_pose()}}) {
        // a* from the pose itself: an = Z* there, features of order 1.
        MomentFeatureModel model = make_moment_feature_model(cam, wc.w, params(set, 1.0));
        {
          MomentFeatureData d = make_moment_feature_data(model);
          const test::Rendered img = test::render_plane(cam, pose, wc.tex);
          compute_moments(model.moments, d.moments, img.view());
          model.features.a_star = d.moments.m[0];
        }
        const Eval at = evaluate(model, pose, wc.tex);
        const double h = 1e-4;
        double worst = 0;
        for (int j = 0; j < 6; ++j) {
          Vector6d v = Vector6d::Zero();
          v[j] = 1;
          const Eval p = evaluate(model, move_camera(pose, v, h), wc.tex);
          const Eval m = evaluate(model, move_camera(pose, v, -h), wc.tex);
          FeatureVector dp, dm;
          feature_error(model.features, p.s, at.s, &dp);
          feature_error(model.features, m.s, at.s, &dm);
          for (int i = 0; i < model.features.size(); ++i) {
            const double fd = (dp[i] - dm[i]) / (2 * h);
            const double scale = at.L.row(i).cwiseAbs().maxCoeff();
            const double err = std::fabs(fd - at.L(i, j)) / scale;
            worst = std::max(worst, err);
            // Measured <= 5e-6: the moment-level 1e-6 (test_interaction) amplified by the
            // divisions and cancellations of centred and shifted moments; 1e-4 leaves 20x.
            EXPECT_LT(err, 1e-4) << weight_name(wc.w.kind) << " " << model.features.size() << "dof "
                                 << feature_name(model.features, i) << " col " << kDofNames[j]
                                 << " fd " << fd << " L " << at.L(i, j);
          }
        }
        std::printf("[ fd ] %-8s %d DOF %-8s: worst row error %.2e (tolerance 1e-4)\n",
                    weight_name(wc.w.kind), model.features.size(), pose_name, worst);
      }
}

TEST(Features, ParallelPlaneStructureOfPlainMoments) {
  const Intrinsics cam = test::fd_camera();
  const Pose pose = parallel_pose();
  MomentFeatureModel model = make_moment_feature_model(cam, Weight{}, params(FeatureSet::dof6, 1.0));
  MomentFeatureData d = make_moment_feature_data(model);
  const test::Rendered img = test::render_plane(cam, pose, test::target_on_black(0.22));
  compute_moments(model.moments, d.moments, img.view());
  model.features.a_star = d.moments.m[0];
  model.features.z_star = pose.t.z();  // the desired pose: an = Z*
  FeatureVector s;
  FeatureMatrix L;
  ASSERT_EQ(moment_features(model, d, img.view(), plane_from_pose(pose), &s, &L), MomentStatus::ok);
  const double tiny = 1e-9;
  // an: (0, 0, -1, ., ., 0) at the desired depth
  EXPECT_NEAR(s[2], pose.t.z(), 1e-12);
  EXPECT_NEAR(L(2, kVx), 0, tiny);
  EXPECT_NEAR(L(2, kVy), 0, tiny);
  EXPECT_NEAR(L(2, kVz), -1.0, 1e-12);
  EXPECT_NEAR(L(2, kWz), 0, tiny);
  // alpha: (0, 0, 0, ., ., -1)
  EXPECT_NEAR(L(5, kVx), 0, tiny);
  EXPECT_NEAR(L(5, kVy), 0, tiny);
  EXPECT_NEAR(L(5, kVz), 0, tiny);
  EXPECT_NEAR(L(5, kWz), -1.0, 1e-12);
  // rs3 at P1 and P2: no translational part, invariant to rotation about the optic axis
  for (int i : {3, 4}) {
    const double scale = L.row(i).cwiseAbs().maxCoeff();
    ASSERT_GT(scale, 0);
    for (int j : {kVx, kVy, kVz, kWz}) EXPECT_NEAR(L(i, j) / scale, 0, tiny) << i << " " << j;
  }
  // xn, yn: vx, vy columns are -1 on the diagonal (an xg with an = Z)
  EXPECT_NEAR(L(0, kVx), -1.0, 1e-12);
  EXPECT_NEAR(L(1, kVy), -1.0, 1e-12);
  EXPECT_NEAR(L(0, kVy), 0, tiny);
  EXPECT_NEAR(L(1, kVx), 0, tiny);
}

TEST(Features, ErrorWrapsTheOrientation) {
  FeatureParams p = params(FeatureSet::dof4, 1.0);
  FeatureVector s = FeatureVector::Zero(), t = FeatureVector::Zero(), e;
  s[3] = 1.5;
  t[3] = -1.5;  // 3.0 apart, i.e. 3.0 - pi = -0.14 modulo pi
  feature_error(p, s, t, &e);
  EXPECT_NEAR(e[3], 3.0 - M_PI, 1e-12);
  s[3] = M_PI / 2;
  t[3] = 0;
  feature_error(p, s, t, &e);
  EXPECT_NEAR(e[3], M_PI / 2, 1e-12);
}

namespace {
// Features of a quartic-weighted dense texture seen at depth 1 m, rotated by theta about
// the optical axis (parallel plane).
Pose rotated_pose(double theta) {
  return Pose{rotation_from_theta_u(Eigen::Vector3d(0, 0, theta)), Eigen::Vector3d(0.01, -0.02, 1.0)};
}
}  // namespace

// The principal value of alpha has a cut at +-90 deg: across it the shift points P1, P2 at
// alpha + delta jump to the opposite side of the centroid and both shifted-moment features
// jump. With alpha's branch chosen nearest alpha* (alpha_ref) a rotation about the optical
// axis that crosses the cut gives continuous features, and L_s still matches finite
// differences on both sides of the cut.
TEST(Features, ContinuousAcrossTheOrientationCut) {
  const Intrinsics cam = test::fd_camera();
  const Weight w{WeightKind::quartic, 1.0, weight_a_for_border(WeightKind::quartic, 1.0, 1e-10, cam.r_border())};
  const test::Texture tex = test::dense_texture();
  MomentFeatureModel model = make_moment_feature_model(cam, w, params(FeatureSet::dof6, 1.0));
  // The taught rotation: one whose principal alpha* lies in [65, 80] deg, found by a scan,
  // and the sign of d alpha / d theta for this pose parametrisation, measured.
  double taught = NAN;
  for (int k = 0; k < 180 && !std::isfinite(taught); k += 2) {
    const double a = evaluate(model, rotated_pose(k * M_PI / 180.0), tex).s[5] * 180.0 / M_PI;
    if (a >= 65 && a <= 80) taught = k * M_PI / 180.0;
  }
  ASSERT_TRUE(std::isfinite(taught));
  FeatureVector s_star;
  {
    MomentFeatureData d = make_moment_feature_data(model);
    const test::Rendered img = test::render_plane(cam, rotated_pose(taught), tex);
    compute_moments(model.moments, d.moments, img.view());
    model.features.a_star = d.moments.m[0];
    s_star = evaluate(model, rotated_pose(taught), tex).s;
  }
  const double dir = evaluate(model, rotated_pose(taught + 0.01), tex).s[5] > s_star[5] ? 1.0 : -1.0;
  // A sweep of +-40 deg about the taught rotation: alpha from about 30 to 115 deg crosses 90.
  double principal_jump[6] = {0, 0, 0, 0, 0, 0};
  for (const bool branch : {false, true}) {
    model.features.alpha_ref = branch ? s_star[5] : NAN;
    FeatureVector prev;
    double worst_jump[6] = {0, 0, 0, 0, 0, 0};
    bool crossed = false;
    for (int k = -40; k <= 40; ++k) {
      const Eval e = evaluate(model, rotated_pose(taught + k * M_PI / 180.0), tex);
      if (k > -40)
        for (int i = 0; i < 6; ++i) worst_jump[i] = std::max(worst_jump[i], std::fabs(e.s[i] - prev[i]));
      if (branch) crossed |= e.s[5] > M_PI / 2;
      prev = e.s;
    }
    // 1 deg steps: alpha moves by 0.0175 rad a step; rs3 by at most |L_wz| * 0.0175,
    // small for shifted moments taken along the orientation axis.
    std::printf("[ cut ] branch %s: largest step of rs3_p1 %.3g, rs3_p2 %.3g, alpha %.3g\n",
                branch ? "nearest alpha*" : "principal", worst_jump[3], worst_jump[4], worst_jump[5]);
    if (branch) {
      EXPECT_TRUE(crossed) << "the sweep did not cross the principal cut";
      EXPECT_LT(worst_jump[5], 0.03);
      // measured 15-18x below the principal branch's jump at the cut
      for (int i : {3, 4}) EXPECT_LT(worst_jump[i], principal_jump[i] / 5) << feature_name(model.features, i);
    } else {
      // the defect this guards against: the principal branch jumps by ~pi at the cut
      EXPECT_GT(worst_jump[5], 3.0);
      for (int i = 0; i < 6; ++i) principal_jump[i] = worst_jump[i];
    }
  }
  // Finite differences on both sides of the cut (alpha* - 5 deg and alpha* + 35 deg, past
  // 90) with the branch set.
  model.features.alpha_ref = s_star[5];
  for (const double side : {-5.0, 35.0}) {
    const Pose pose = rotated_pose(taught + dir * side * M_PI / 180.0);
    const Eval at = evaluate(model, pose, tex);
    const double h = 1e-4;
    for (int j = 0; j < 6; ++j) {
      Vector6d v = Vector6d::Zero();
      v[j] = 1;
      const Eval p = evaluate(model, move_camera(pose, v, h), tex);
      const Eval m = evaluate(model, move_camera(pose, v, -h), tex);
      for (int i = 0; i < 6; ++i) {
        const double fd = (p.s[i] - m.s[i]) / (2 * h);
        const double scale = at.L.row(i).cwiseAbs().maxCoeff();
        EXPECT_LT(std::fabs(fd - at.L(i, j)) / scale, 1e-4)
            << "side " << side << " " << feature_name(model.features, i) << " col " << kDofNames[j];
      }
    }
  }
}
