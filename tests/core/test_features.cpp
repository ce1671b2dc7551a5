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
