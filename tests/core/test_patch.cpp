// The taught patch's moments (patch.hpp): the kernel against the plain definition (a
// Jacobian by differences, every moment by pow), the features' interaction matrix against
// finite differences of rendered frames (the camera moved along each twist component, the
// frames rendered anew: an independent computation of how the features move), the
// features unchanged by a light change the alignment fits, and the moment law in closed loop
// from the thesis's 4.5.1 displacement.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "homography.hpp"
#include "patch.hpp"
#include "patch_probe.hpp"
#include "plane_render.hpp"
#include "poses.hpp"
#include "servo.hpp"

using namespace phomo;
using namespace phomo::test;  // poses.hpp

namespace {

using Scene = test::PatchScene;

// The patch model taught at the scene's desired pose: a* from the taught sums (alpha's branch left
// principal: the tests compare features, not errors).
PatchModel taught_patch_model(const Scene& sc, const HomographyModel& m) {
  PatchModel pm = make_patch_model(sc.z, 0);
  const double unit[4] = {1, 0, 0, 0};
  pm.params.a_star = patch_sums_at(sc, m, sc.desired, unit).m[0];
  return pm;
}

}  // namespace

// The kernel (powers by products, the Jacobian in closed form det G / w^3, quarters by row and
// column) against the definition, with part of the patch out of view and a light model.
TEST(Patch, SumsMatchThePlainDefinition) {
  const Scene sc;
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, sc.tex);
  const HomographyModel m = patch_scene_model(sc, des);
  const Pose start = start_from(sc.desired, disp(0.12, -0.05, 0.08, 4, -3, 20));
  const test::Rendered cur = test::render_plane(sc.cam, start, sc.tex);
  HomographyData d = make_homography_data(m);
  ASSERT_EQ(prepare_homography_frame(m, d, cur.view()), MomentStatus::ok);
  const Eigen::Matrix3d G = homography_of(truth(start, sc.desired), sc.z);
  const double photo[4] = {1.1, 0.05, -0.03, 0.02};
  for (int level : {0, 1}) {
    const PatchSums k = patch_sums(m, d, level, G, photo);
    const PatchSums r = reference_patch_sums(m, d, level, G, photo);
    EXPECT_EQ(k.occluded, 0);
    ASSERT_TRUE(k.ok);
    ASSERT_TRUE(r.ok);
    EXPECT_EQ(k.samples, r.samples);
    EXPECT_EQ(k.in_view, r.in_view);
    EXPECT_LT(k.in_view, k.samples);  // part of the patch is out of view: T stands in
    EXPECT_GT(k.in_view, k.samples / 2);
    for (int i = 0; i < kPatchMoments; ++i)
      EXPECT_NEAR(k.m[i], r.m[i], 1e-7 * std::abs(r.m[0])) << "level " << level << " m" << i;
    for (int q = 0; q < 4; ++q)
      for (int i = 0; i < 3; ++i)
        EXPECT_NEAR(k.quarter[q][i], r.quarter[q][i], 1e-7 * std::abs(r.m[0])) << "level " << level << " quarter " << q << " m" << i;
  }
  // an occluder (a dark square) and the alignment's cut: its samples take T, alike in both
  test::Rendered occ = cur;
  for (int v = 60; v < 120; ++v)
    for (int u = 100; u < 170; ++u) occ.pixels[static_cast<std::size_t>(v) * sc.cam.width + u] = 0.02;
  HomographyData od = make_homography_data(m);
  ASSERT_EQ(prepare_homography_frame(m, od, occ.view()), MomentStatus::ok);
  const PatchSums ko = patch_sums(m, od, 0, G, photo, 0.08), ro = reference_patch_sums(m, od, 0, G, photo, 0.08);
  EXPECT_GT(ko.occluded, 2000);
  EXPECT_EQ(ko.occluded, ro.occluded);
  for (int i = 0; i < kPatchMoments; ++i) EXPECT_NEAR(ko.m[i], ro.m[i], 1e-7 * std::abs(ro.m[0])) << "occluded m" << i;
  // behind the camera: refused
  Eigen::Matrix3d back = G;
  back.row(2) *= -1;
  EXPECT_FALSE(patch_sums(m, d, 0, back, photo).ok);
}

// L of (xn, yn, an, tx, ty, alpha) for the alignment's plane against the features of frames
// rendered with the camera moved by +-h along each twist component; at the goal, at a pose
// with the patch wholly in view and tilted, and at one with part of it out of view.
TEST(Patch, InteractionMatchesFiniteDifferencesOfRenderedFrames) {
  const Scene sc;
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, sc.tex);
  const HomographyModel m = patch_scene_model(sc, des);
  const PatchModel pm = taught_patch_model(sc, m);
  const double unit[4] = {1, 0, 0, 0};
  const Vector6d starts[3] = {Vector6d::Zero(), disp(0.03, -0.02, -0.30, 6, -8, 15), disp(0.08, 0.05, 0.05, -4, 3, -20)};
  const double h = 1e-3;
  for (int c = 0; c < 3; ++c) {
    const Pose cMo = start_from(sc.desired, starts[c]);
    const PatchSums s0 = patch_sums_at(sc, m, cMo, unit);
    ASSERT_TRUE(s0.ok);
    FeatureVector f0;
    FeatureMatrix L;
    patch_features(pm, s0, plane_of(truth(cMo, sc.desired), sc.z), &f0, &L);
    for (int j = 0; j < 6; ++j) {
      Vector6d tw = Vector6d::Zero();
      tw[j] = 1.0;
      FeatureVector fp, fm;
      FeatureMatrix unused;
      patch_features(pm, patch_sums_at(sc, m, move_camera(cMo, tw, h), unit), plane_of(truth(move_camera(cMo, tw, h), sc.desired), sc.z), &fp, &unused);
      patch_features(pm, patch_sums_at(sc, m, move_camera(cMo, tw, -h), unit), plane_of(truth(move_camera(cMo, tw, -h), sc.desired), sc.z), &fm, &unused);
      const FeatureVector fd = (fp - fm) / (2 * h);
      for (int i = 0; i < 6; ++i) {
        // a wrong sign, a missing term or a column swapped is of the order of the entries (0.1-3).
        // At the goal the patch's border is the image's: a shift moves the frame level's edge
        // rows (smoothed with the edge replicated) over the patch, about 1 % of the row's scale
        // (alpha: 0.007-0.009 on vy and wx, whose entries are near 0, against 1 on wz)
        const double edge = c == 0 ? 1e-2 * L.row(i).norm() : 0.0;
        EXPECT_NEAR(L(i, j), fd[i], 2e-3 + 2e-2 * std::abs(fd[i]) + edge)
            << "start " << c << " feature " << patch_feature_name(i) << " dof " << kDofNames[j];
      }
    }
  }
}

// The alignment's light model undone: a gain and a bias between teach and servo change the
// features by what interpolation leaves, not by what the light did (an without it: the area
// read 1.3 times larger is an 0.88 times the depth).
TEST(Patch, FeaturesAreUnchangedByTheLightTheAlignmentFits) {
  const Scene sc;
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, sc.tex);
  const HomographyModel m = patch_scene_model(sc, des);
  const PatchModel pm = taught_patch_model(sc, m);
  const Pose cMo = start_from(sc.desired, disp(0.03, -0.02, -0.2, 6, -8, 15));
  const Plane pl = plane_of(truth(cMo, sc.desired), sc.z);
  const double unit[4] = {1, 0, 0, 0}, light[4] = {1.3, 0, 0, 0.1};
  FeatureVector a, b, raw;
  FeatureMatrix L;
  patch_features(pm, patch_sums_at(sc, m, cMo, unit), pl, &a, &L);
  patch_features(pm, patch_sums_at(sc, m, cMo, light, 1.3, 0.1), pl, &b, &L);
  patch_features(pm, patch_sums_at(sc, m, cMo, unit, 1.3, 0.1), pl, &raw, &L);
  // (the samples are single precision, 6e-8 of a grey level's scale: their rounding is all that differs)
  EXPECT_LT((a - b).cwiseAbs().maxCoeff(), 5e-8);
  EXPECT_GT(std::abs(raw[2] - a[2]), 0.05);  // the light not undone reads as depth
  // a gain that clips the bright parts white: the clipped samples take T, the others the light
  // undone (without: the white parts read darker than taught, 17 cm of depth at gain 1.6)
  auto sums8 = [&](double gain, const double photo[4]) {  // the frame in 8 bits, white at 255
    test::Rendered img = test::render_plane(sc.cam, cMo, sc.tex);
    for (double& p : img.pixels) p = std::clamp(gain * p, 0.0, 1.0);
    const std::vector<std::uint8_t> q = test::quantize(img, PixelType::u8, sc.cam.width);
    HomographyData d = make_homography_data(m);
    EXPECT_EQ(prepare_homography_frame(m, d, ImageView{q.data(), sc.cam.width, sc.cam.height,
                                                      static_cast<std::size_t>(sc.cam.width), PixelType::u8}),
              MomentStatus::ok);
    return patch_sums(m, d, 0, homography_of(truth(cMo, sc.desired), sc.z), photo);
  };
  const double bright[4] = {1.6, 0, 0, 0};
  const PatchSums clipped = sums8(1.6, bright), plain8 = sums8(1.0, unit);
  EXPECT_GT(clipped.occluded, clipped.samples / 50);
  EXPECT_EQ(plain8.occluded, 0);
  FeatureVector c, c0;
  patch_features(pm, clipped, pl, &c, &L);
  patch_features(pm, plain8, pl, &c0, &L);
  EXPECT_LT((c0 - c).cwiseAbs().maxCoeff(), 2e-4) << "clipped " << clipped.occluded << " of " << clipped.samples;
}

// An occluder's pixels, beyond the alignment's cut, take the taught value: the features move by
// a fraction of what the occluder itself does to them.
TEST(Patch, AnOccluderBeyondTheCutHardlyMovesTheFeatures) {
  const Scene sc;
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, sc.tex);
  const HomographyModel m = patch_scene_model(sc, des);
  const PatchModel pm = taught_patch_model(sc, m);
  const double unit[4] = {1, 0, 0, 0};
  const Pose cMo = start_from(sc.desired, disp(0.03, -0.02, -0.1, 4, -5, 10));
  const Plane pl = plane_of(truth(cMo, sc.desired), sc.z);
  const Eigen::Matrix3d G = homography_of(truth(cMo, sc.desired), sc.z);
  test::Rendered img = test::render_plane(sc.cam, cMo, sc.tex);
  auto features = [&](const test::Rendered& f, double cut) {
    HomographyData d = make_homography_data(m);
    EXPECT_EQ(prepare_homography_frame(m, d, f.view()), MomentStatus::ok);
    FeatureVector s;
    FeatureMatrix L;
    patch_features(pm, patch_sums(m, d, 0, G, unit, cut), pl, &s, &L);
    return s;
  };
  const FeatureVector clean = features(img, INFINITY);
  for (int v = 40; v < 110; ++v)
    for (int u = 180; u < 260; ++u) img.pixels[static_cast<std::size_t>(v) * sc.cam.width + u] = 0.95;  // a bright card
  const FeatureVector raw = features(img, INFINITY), cut = features(img, 0.08);
  const double moved = (raw - clean).cwiseAbs().maxCoeff(), left = (cut - clean).cwiseAbs().maxCoeff();
  EXPECT_GT(moved, 5e-3);
  EXPECT_LT(left, 0.05 * moved) << "moved " << moved << ", left " << left;
  std::printf("[ occluder ] the features moved %.3g by the card, %.3g with its pixels beyond the cut\n", moved, left);
}

// The moment law from the thesis's 4.5.1 displacement (every sign of one combination): the
// camera ends at the goal, measured on the poses, and the feature error decreases.
// The patch servo on a blob texture, current L, no speed limit (the closed-loop tests).
ServoConfig patch_config(const Scene& sc) {
  ServoConfig cfg;
  cfg.method = Method::patch;
  cfg.z_star = sc.z;
  cfg.control.lhat = LhatMode::current;
  cfg.control.max_linear = cfg.control.max_angular = INFINITY;
  cfg.control.gain = 2.0;
  return cfg;
}

TEST(Patch, ClosedLoopReachesTheGoalFromTheThesisDisplacement) {
  Scene sc;
  sc.tex = test::blob_texture(3);
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, sc.tex);
  const ServoModel model = make_servo_model(sc.cam, patch_config(sc), des.view());
  EXPECT_LT(lhat_condition(FeatureParams{}, model.L_star), 100.0);
  for (const Vector6d& d : {disp(0.05, -0.125, 0.10, -5, 5, 25), disp(-0.05, 0.125, -0.10, 5, -5, -25)}) {
    ServoData data = make_servo_data(model);
    Pose pose = start_from(sc.desired, d);
    double e0 = -1, e_last = 0;
    for (int k = 0; k < 130; ++k) {  // exp(-2 x 0.04 x 130) = 3e-5
      const test::Rendered img = test::render_plane(sc.cam, pose, sc.tex);
      const StepResult r = servo_step(model, data, img.view(), nullptr);
      ASSERT_EQ(r.status, StepStatus::ok) << k;
      if (e0 < 0) e0 = r.error_norm;
      e_last = r.error_norm;
      pose = move_camera(pose, r.twist, 0.04);
    }
    const Pose final_ = sc.desired * pose.inverse();
    EXPECT_LT(final_.t.norm(), 1e-4);
    EXPECT_LT(angle_of(final_.R), 0.01 * kDeg);
    EXPECT_LT(e_last, 1e-3 * e0);
  }
}

// alpha is an orientation modulo a half turn: a view turned more than a quarter turn about the
// optical axis reads, wrapped, as turned the other way, and the law would turn the camera to the
// half turn, where every feature is at its target again. The alignment's own turn picks the
// branch: a frame turned 100 deg (tracked from the true G) has alpha's error +100 deg, not -80,
// and the commanded wz turns the camera back the way it came.
TEST(Patch, AlphasBranchIsTheAlignmentsBeyondAQuarterTurn) {
  Scene sc;
  sc.tex = test::blob_texture(3);
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, sc.tex);
  const ServoModel model = make_servo_model(sc.cam, patch_config(sc), des.view());
  for (double turn : {100.0, -100.0, 60.0}) {
    const Pose start = start_from(sc.desired, disp(0, 0, 0, 0, 0, turn));
    const test::Rendered img = test::render_plane(sc.cam, start, sc.tex);
    ServoData data = make_servo_data(model);
    data.homography.G = homography_of(truth(start, sc.desired), sc.z);
    data.homography.valid = true;
    const StepResult r = servo_step(model, data, img.view(), nullptr);
    ASSERT_EQ(r.status, StepStatus::ok) << turn;
    // the image turns the other way from the camera (c*Mc about +z by turn: the scene by -turn)
    const double image_turn = -turn * kDeg;
    EXPECT_NEAR(r.e[5], image_turn, 2 * kDeg) << turn;
    // driven back: the camera's wz opposes its turn, whichever way is shorter for the wrapped error
    EXPECT_LT(r.twist[5] * turn, 0.0) << turn << " wz " << r.twist[5];
  }
}

// A search for wrong zeros (patch_probe.hpp): from poses drawn in the thesis's 4.5.1
// displacement, damped Newton steps on the features at the true G and plane (no alignment: the
// features themselves are searched). Every run of the patch features ends at the goal, with
// cond(L) bounded over every pose visited. The whole image's 6-DOF moments and the thesis's
// features on the patch are searched from the same starts and printed: what the patch replaces.
// phomo-zeros runs the same search on every shipped texture (docs/results.md).
TEST(Patch, NoWrongZeroWithinTheThesisDisplacement) {
  const test::Texture textures[2] = {test::dense_texture(), test::structured_texture()};
  const char* names[2] = {"dense", "structured"};
  for (int ti = 0; ti < 2; ++ti) {
    Scene sc;
    sc.tex = textures[ti];
    constexpr int kRuns = 8;
    const test::ZeroSearch z = test::search_wrong_zeros(sc, kRuns, 11 + ti);
    for (int run = 0; run < kRuns; ++run) {
      const test::ZeroRun& r = z.patch_runs[run];
      EXPECT_TRUE(r.home) << names[ti] << " run " << run << ": ended " << r.end_m << " m, " << r.end_deg
                          << " deg from the goal, |e| " << r.e_norm;
    }
    EXPECT_EQ(z.goal, kRuns) << names[ti];
    EXPECT_LT(z.max_cond, 1e3) << names[ti];
    std::printf("[ zeros    ] %s: patch %d of %d at the goal, %d wrong zeros, %d stalled, max cond(L) %.1f; "
                "whole-image 6-DOF quartic moments %d at the goal, %d wrong zeros (|e| < 1e-4 away from it); "
                "the thesis's features (rs3) on the patch %d at the goal, %d wrong zeros\n",
                names[ti], z.goal, kRuns, z.wrong, z.stalled, z.max_cond, z.whole_goal, z.whole_wrong, z.thesis_goal,
                z.thesis_wrong);
  }
}
