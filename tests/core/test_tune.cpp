// Shift-angle selection against the thesis's observations on a symmetric rectangle seen
// fronto-parallel (2.4.4.1): responsiveness maxima of rs1 and rs3 at 0 and 180 degrees,
// the diagonal D1 = D2 singular.
#include <gtest/gtest.h>

#include <cmath>

#include "moment_features.hpp"
#include "plane_render.hpp"
#include "tune.hpp"

using namespace phomo;

TEST(Tune, SymmetricRectangleFrontoParallel) {
  const Intrinsics cam = intrinsics_from_fovy(160, 120, 50.0);
  const Pose pose{Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 1.0)};
  // a white 0.4 x 0.2 m rectangle on black, centred, with area-sampled edges
  const test::Texture rect = [](double X, double Y) { return std::fabs(X) < 0.2 && std::fabs(Y) < 0.1 ? 1.0 : 0.0; };
  const test::Rendered img = test::render_plane(cam, pose, rect, 4);
  for (int rs : {1, 3}) {
    FeatureParams fp;
    fp.rs = rs;
    fp.z_star = 1.0;
    MomentFeatureModel model = make_moment_feature_model(cam, Weight{}, fp);
    MomentFeatureData d = make_moment_feature_data(model);
    ASSERT_EQ(compute_moments(model.moments, d.moments, img.view()), MomentStatus::ok);
    model.features.a_star = d.moments.m[0];
    evaluate_interaction(model.interaction, d.moments.m.data(), Plane::parallel(1.0), d.Lm.data());
    const TuneResult t = tune_shift_angles(model.features, d.moments.m.data(), d.Lm.data(), 72);  // 5-degree grid
    // maxima of F1 at 0 and 180 degrees (grid indices 0 and 36), within one grid step
    const auto& f = t.responsiveness;
    const double fmax = *std::max_element(f.begin(), f.end());
    auto near_max = [&](int i) { return f[i] > 0.999 * fmax; };
    EXPECT_TRUE(near_max(0)) << "rs" << rs << " F1(0) " << f[0] << " max " << fmax;
    EXPECT_TRUE(near_max(36)) << "rs" << rs << " F1(180) " << f[36];
    EXPECT_LT(f[18], 0.9 * fmax) << "rs" << rs << " F1(90) should not be a maximum";
    // D1 = D2: the two rs rows coincide, L_s is singular
    for (int i = 0; i < 72; i += 9) EXPECT_LT(t.inv_condition[i * 72 + i], 1e-10) << i;
    EXPECT_GT(t.condition_joint, 1.0);
    EXPECT_LE(t.condition_joint, t.condition_default * (1 + 1e-12));
    std::printf("[ tune ] rectangle rs%d: F1 maxima at", rs);
    for (int i : t.responsiveness_maxima) std::printf(" %g", i * t.step_deg);
    std::printf(" deg; orthogonal D2 = %g; joint (%g, %g) cond %.3g; default (0, 90) cond %.3g\n",
                t.d2_orthogonal * t.step_deg, t.d1_joint * t.step_deg, t.d2_joint * t.step_deg, t.condition_joint,
                t.condition_default);
  }
}
