// Closed loop in pure kinematics: the test renderer as the camera, the camera pose
// integrated exactly (T <- T exp(v dt)), the servo step as the controller.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "plane_render.hpp"
#include "poses.hpp"
#include "servo.hpp"

using namespace phomo;
using namespace phomo::test;  // poses.hpp

namespace {

constexpr double kDt = 0.04;
struct Trace {
  std::vector<double> err;
  std::vector<ServoMode> modes;
  Pose final;
  double t_err = 0, r_err = 0;  // final pose error: metres, radians
  std::vector<StepStatus> status;
};

Trace simulate(const ServoModel& model, const Pose& desired, Pose pose, const test::Texture& tex,
             int iterations, bool true_plane, bool quantize = false) {
  ServoData data = make_servo_data(model);
  Trace run;
  const Intrinsics& cam = model.moments.moments.camera;
  for (int k = 0; k < iterations; ++k) {
    const test::Rendered img = test::render_plane(cam, pose, tex);
    std::vector<std::uint8_t> q;
    ImageView view = img.view();
    if (quantize) {
      q = test::quantize(img, PixelType::u8, cam.width);
      view = ImageView{q.data(), cam.width, cam.height, static_cast<std::size_t>(cam.width), PixelType::u8};
    }
    const Plane plane = plane_from_pose(pose);
    const StepResult r = servo_step(model, data, view, true_plane ? &plane : nullptr);
    run.err.push_back(r.error_norm);
    run.modes.push_back(r.mode);
    run.status.push_back(r.status);
    pose = move_camera(pose, r.twist, kDt);
  }
  run.final = pose;
  const Pose delta = desired * pose.inverse();  // identity when the camera is home
  run.t_err = (pose.inverse().t - desired.inverse().t).norm();
  run.r_err = theta_u_from_rotation(delta.R).norm();
  return run;
}

ServoModel model_for(const Intrinsics& cam, const ServoConfig& cfg, const Pose& desired, const test::Texture& tex,
                     bool quantize = false) {
  const test::Rendered img = test::render_plane(cam, desired, tex);
  if (!quantize) return make_servo_model(cam, cfg, img.view());
  const auto q = test::quantize(img, PixelType::u8, cam.width);
  return make_servo_model(cam, cfg, ImageView{q.data(), cam.width, cam.height, static_cast<std::size_t>(cam.width), PixelType::u8});
}

Pose above(double z, double rz = 0.0) {
  return Pose{rotation_from_theta_u(Eigen::Vector3d(0, 0, rz)), Eigen::Vector3d(0, 0, z)};
}

// Six-DOF quartic-weighted features (weight 1e-8 on the border) for a method.
ServoConfig quartic6(const Intrinsics& cam, Method method) {
  ServoConfig cfg;
  cfg.method = method;
  cfg.features.set = FeatureSet::dof6;
  cfg.weight = Weight{WeightKind::quartic, 1.0, weight_a_for_border(WeightKind::quartic, 1.0, 1e-8, cam.r_border())};
  cfg.control.max_linear = cfg.control.max_angular = INFINITY;  // the law's own twist, not the limits
  return cfg;
}

int first_below(const std::vector<double>& e, double thr) {
  for (std::size_t i = 0; i < e.size(); ++i)
    if (e[i] < thr) return static_cast<int>(i);
  return -1;
}

}  // namespace

// With the current L and the true plane, e_{k+1} = (1 - lambda dt) e_k to first order:
// ln||e|| is a straight line of slope ln(1 - lambda dt) ~ -lambda dt per iteration.
TEST(Servo, CurrentLWithTruePlaneDecreasesExponentially) {
  const Intrinsics cam = intrinsics_from_fovy(320, 240, 50.0);
  ServoConfig cfg;
  cfg.method = Method::moments;
  cfg.control.max_linear = cfg.control.max_angular = INFINITY;  // the law's own twist, not the limits
  cfg.weight = Weight{WeightKind::quartic, 1.0, weight_a_for_border(WeightKind::quartic, 1.0, 1e-8, cam.r_border())};
  cfg.features.set = FeatureSet::dof6;
  cfg.control.gain = 1.5;  // thesis 4.5.1
  cfg.control.lhat = LhatMode::current;
  cfg.z_star = 1.2;
  const Pose desired = above(1.2);
  const ServoModel model = model_for(cam, cfg, desired, test::structured_texture());
  // A third of the displacement of thesis 4.5.1 ([5cm, 12.5cm, 10cm], [5, 5, 25] deg):
  // the weighted features observe translations weakly (L*(xn, vx) = -0.16 here, not -1),
  // so the full displacement starts with a twist of metres per second and leaves the
  // linear regime in the first steps; the exponential law is a statement about it.
  const Trace run = simulate(model, desired, start_from(desired, disp(0.05, 0.125, 0.10, 5, 5, 25) / 3.0),
                           test::structured_texture(), 200, true);
  // Least-squares slope of ln||e|| over the iterations where ||e|| > 1e-9.
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int n = 0;
  for (std::size_t k = 0; k < run.err.size() && run.err[k] > 1e-9; ++k, ++n) {
    const double y = std::log(run.err[k]);
    sx += k;
    sy += y;
    sxx += double(k) * k;
    sxy += k * y;
  }
  ASSERT_GT(n, 40);
  const double slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
  const double expected = std::log(1.0 - cfg.control.gain * kDt);
  double worst_dev = 0;  // largest deviation of ln||e|| from the fitted line
  for (int k = 0; k < n; ++k)
    worst_dev = std::max(worst_dev, std::fabs(std::log(run.err[k]) - (sy / n + slope * (k - sx / n))));
  std::printf("[ loop ] 6 DOF quartic, current L, true plane: slope %.5f per iteration, expected %.5f "
              "(-lambda dt = %.3f), %d iterations to 1e-9, worst deviation from the line %.3f, final pose "
              "error %.2e m %.2e rad\n",
              slope, expected, -cfg.control.gain * kDt, n, worst_dev, run.t_err, run.r_err);
  EXPECT_NEAR(slope, expected, 0.02 * std::fabs(expected));  // 2% of the slope
  EXPECT_LT(worst_dev, 0.1);                                 // straight within a factor e^0.1
  EXPECT_LT(run.t_err, 1e-5);  // ||e|| 1e-9 with cond(L) ~ 1e3
}

// Thesis 3.4.2: plain photometric moments, a target on black, desired pose 1.25 m above,
// c*Mc = [-30cm, 30cm, -60cm, 15, 10, 25 deg], lambda = 2, L at the desired pose with Z*.
TEST(Servo, Thesis342PlainMomentsDesiredLConverges) {
  const Intrinsics cam = intrinsics_from_fovy(320, 240, 60.0);
  ServoConfig cfg;
  cfg.weight = Weight{};
  cfg.features.set = FeatureSet::dof6;
  cfg.control.gain = 2.0;
  cfg.control.lhat = LhatMode::desired;
  cfg.z_star = 1.25;
  const Pose desired = above(1.25);
  const test::Texture tex = test::target_on_black(0.35);
  const ServoModel model = model_for(cam, cfg, desired, tex);
  const Trace run = simulate(model, desired, start_from(desired, disp(-0.30, 0.30, -0.60, 15, 10, 25)), tex, 400, false);
  std::printf("[ loop ] thesis 3.4.2 (6 DOF, plain, desired L, Z*): ||e|| %.2e -> %.2e, below 1e-10 at "
              "iteration %d, final pose error %.2e m %.2e rad\n",
              run.err.front(), run.err.back(), first_below(run.err, 1e-10), run.t_err, run.r_err);
  EXPECT_GE(first_below(run.err, 1e-10), 0);
  EXPECT_LT(run.t_err, 1e-6);
  EXPECT_LT(run.r_err, 1e-6);
}

// Thesis 4.4.1: 4 DOF, weighted moments on a texture that overflows the view, desired
// 1.0 m above, t = [4cm, 3cm, 20cm], Rz = 25 deg; L at the desired pose with Z*.
// Thesis 4.5.1: 6 DOF, quartic-weighted moments, desired pose 1.2 m above, displacement
// [5cm, 12.5cm, 10cm], [5, 5, 25] deg, desired L with Z*. Reported for fractions of the
// displacement; asserted where it converges on this synthetic texture (see docs/method.md
// for why the full displacement does not).
TEST(Servo, Thesis451WeightedSixDofDesiredL) {
  const Intrinsics cam = intrinsics_from_fovy(320, 240, 50.0);
  ServoConfig cfg;
  cfg.weight = Weight{WeightKind::quartic, 1.0, weight_a_for_border(WeightKind::quartic, 1.0, 1e-8, cam.r_border())};
  cfg.features.set = FeatureSet::dof6;
  cfg.control.gain = 1.5;
  cfg.control.lhat = LhatMode::desired;
  cfg.z_star = 1.2;
  const Pose desired = above(1.2);
  const ServoModel model = model_for(cam, cfg, desired, test::structured_texture());
  for (double fraction : {1.0 / 3, 2.0 / 3, 1.0}) {
    const Trace run = simulate(model, desired, start_from(desired, disp(0.05, 0.125, 0.10, 5, 5, 25) * fraction),
                               test::structured_texture(), 400, false);
    std::printf("[ loop ] thesis 4.5.1 x %.2f (6 DOF, quartic, desired L, Z*): ||e|| %.2e -> %.2e, below 1e-10 at "
                "iteration %d, final pose error %.2e m %.2e rad, cond(L*) %.3g\n",
                fraction, run.err.front(), run.err.back(), first_below(run.err, 1e-10), run.t_err, run.r_err,
                condition_number(model.L_star, 6));
    if (fraction < 0.5) {
      EXPECT_GE(first_below(run.err, 1e-10), 0);
      EXPECT_LT(run.t_err, 1e-6);
    }
  }
}

TEST(Servo, Thesis441WeightedFourDofDesiredLConverges) {
  const Intrinsics cam = intrinsics_from_fovy(320, 240, 50.0);
  for (WeightKind kind : {WeightKind::gauss, WeightKind::quartic}) {
    ServoConfig cfg;
    cfg.weight = Weight{kind, 1.0, weight_a_for_border(kind, 1.0, 1e-8, cam.r_border())};
    cfg.features.set = FeatureSet::dof4;
    cfg.control.gain = 2.0;
    cfg.control.lhat = LhatMode::desired;
    cfg.z_star = 1.0;
    const Pose desired = above(1.0);
    const ServoModel model = model_for(cam, cfg, desired, test::structured_texture());
    const Trace run = simulate(model, desired, start_from(desired, disp(0.04, 0.03, 0.20, 0, 0, 25)),
                             test::structured_texture(), 300, false);
    std::printf("[ loop ] thesis 4.4.1 (4 DOF, %s, desired L, Z*): ||e|| %.2e -> %.2e, below 1e-10 at "
                "iteration %d, final pose error %.2e m %.2e rad\n",
                weight_name(kind), run.err.front(), run.err.back(), first_below(run.err, 1e-10), run.t_err,
                run.r_err);
    EXPECT_GE(first_below(run.err, 1e-10), 0) << weight_name(kind);
    EXPECT_LT(run.t_err, 1e-6) << weight_name(kind);
  }
}

// The luminance law over the task's DOF: a 4-DOF task (vx, vy, vz, wz) never rotates the
// camera about x or y (the 6-DOF law would: wx and wy trade with vy and vx on a plane),
// and it converges from a planar displacement.
TEST(Servo, FourDofLuminanceControlsOnlyTheFourDof) {
  const Intrinsics cam = intrinsics_from_fovy(160, 120, 50.0);
  for (LuminanceLaw law : {LuminanceLaw::gauss_newton, LuminanceLaw::levenberg_marquardt}) {
    ServoConfig cfg;
    cfg.method = Method::luminance;
    cfg.luminance.law = law;
    cfg.luminance_gain = 2.0;
    cfg.features.set = FeatureSet::dof4;
    cfg.z_star = 1.0;
    const Pose desired = above(1.0, 10 * kDeg);
    const test::Texture tex = test::blob_texture();
    const ServoModel model = model_for(cam, cfg, desired, tex);
    const Trace run = simulate(model, desired, start_from(desired, disp(0.02, -0.015, 0.04, 0, 0, 4)), tex, 150, false);
    // the optical axis never tilts: R stays a rotation about z
    const Eigen::Vector3d axis = run.final.R.row(2).transpose();
    std::printf("[ loop ] 4-DOF luminance (%s): final pose error %.2e m %.2e rad, optical-axis tilt %.1e\n",
                law == LuminanceLaw::gauss_newton ? "GN" : "LM", run.t_err, run.r_err, (axis - Eigen::Vector3d::UnitZ()).norm());
    EXPECT_LT((axis - Eigen::Vector3d::UnitZ()).norm(), 1e-12);
    EXPECT_LT(run.t_err, 1e-4);
    EXPECT_LT(run.r_err, 1e-3);
  }
}

// Hybrid: weighted moments bring the camera close, luminance finishes the alignment.
// Compared on 8-bit images (quantization is what limits the moments' final accuracy).
TEST(Servo, HybridEndsCloserThanWeightedMomentsAlone) {
  const Intrinsics cam = intrinsics_from_fovy(320, 240, 50.0);
  ServoConfig cfg;
  cfg.weight = Weight{WeightKind::quartic, 1.0, weight_a_for_border(WeightKind::quartic, 1.0, 1e-8, cam.r_border())};
  cfg.features.set = FeatureSet::dof6;
  cfg.control.gain = 1.5;
  cfg.control.lhat = LhatMode::desired;
  cfg.z_star = 1.2;
  cfg.luminance.law = LuminanceLaw::gauss_newton;
  cfg.luminance_gain = 2.0;
  cfg.hybrid.to_luminance = 1e-2;
  cfg.hybrid.to_moments = 5e-2;
  const Pose desired = above(1.2);
  const test::Texture tex = test::structured_texture();
  const Pose start = start_from(desired, disp(0.05, 0.125, 0.10, 5, 5, 25) / 3.0);
  cfg.method = Method::moments;
  const Trace wpm = simulate(model_for(cam, cfg, desired, tex, true), desired, start, tex, 350, false, true);
  cfg.method = Method::hybrid;
  const Trace hyb = simulate(model_for(cam, cfg, desired, tex, true), desired, start, tex, 350, false, true);
  int switches = 0;
  for (std::size_t k = 1; k < hyb.modes.size(); ++k) switches += hyb.modes[k] != hyb.modes[k - 1];
  std::printf("[ loop ] 8-bit images, 6 DOF: weighted moments final pose error %.2e m %.2e rad; hybrid %.2e m "
              "%.2e rad (%d mode switches, luminance from iteration %d)\n",
              wpm.t_err, wpm.r_err, hyb.t_err, hyb.r_err, switches,
              [&] {
                for (std::size_t k = 0; k < hyb.modes.size(); ++k)
                  if (hyb.modes[k] == ServoMode::luminance) return static_cast<int>(k);
                return -1;
              }());
  EXPECT_LT(hyb.t_err * 10, wpm.t_err);
}

// Thesis 2.5.2 (Experiment I): a symmetric rectangle, desired pose 1.2 m above, start at
// cMo = [20cm, -20cm, 280cm, -20, 20, 20 deg], desired L with Z*, for rs1, rs2, rs3 with
// the default shift angles (0, 90) and with the angles of the joint criterion (2.128)
// chosen on the desired image. Reported as found for all three; asserted where it
// reproduces the thesis: rs1 diverges with the default angles and converges tuned.
#include "tune.hpp"

TEST(Servo, Thesis252DefaultAgainstTunedShiftAngles) {
  const Intrinsics cam = intrinsics_from_fovy(320, 240, 50.0);
  const test::Texture rect = [](double X, double Y) {  // 0.4 x 0.2 m, 5 mm soft edges
    auto edge = [](double d) { return 1.0 / (1.0 + std::exp(d / 0.0015)); };
    return edge(std::fabs(X) - 0.2) * edge(std::fabs(Y) - 0.1);
  };
  const Pose desired = above(1.2);
  Vector6d start_v;
  start_v << 0.20, -0.20, 2.80, -20 * kDeg, 20 * kDeg, 20 * kDeg;
  const Pose start = pose_from_vector(start_v);
  for (int rs : {1, 2, 3}) {
    ServoConfig cfg;
    cfg.weight = Weight{};
    cfg.features.set = FeatureSet::dof6;
    cfg.features.rs = rs;
    cfg.control.max_linear = cfg.control.max_angular = INFINITY;  // the law's own twist, not the limits

    cfg.control.gain = 2.0;
    cfg.control.lhat = LhatMode::desired;
    cfg.z_star = 1.2;
    const ServoModel def = model_for(cam, cfg, desired, rect);
    MomentFeatureData d = make_moment_feature_data(def.moments);
    const test::Rendered dimg = test::render_plane(cam, desired, rect);
    compute_moments(def.moments.moments, d.moments, dimg.view());
    evaluate_interaction(def.moments.interaction, d.moments.m.data(), Plane::parallel(1.2), d.Lm.data());
    const TuneResult t = tune_shift_angles(def.moments.features, d.moments.m.data(), d.Lm.data(), 120);
    cfg.features.d1 = t.d1_joint * t.step_deg * kDeg;
    cfg.features.d2 = t.d2_joint * t.step_deg * kDeg;
    const ServoModel tuned = model_for(cam, cfg, desired, rect);
    const Trace a = simulate(def, desired, start, rect, 250, false);
    const Trace b = simulate(tuned, desired, start, rect, 250, false);
    std::printf("[ loop ] thesis 2.5.2 rs%d: default (0, 90) cond %.3g -> ||e|| %.2e, pose error %.2e m; tuned (%g, %g) "
                "cond %.3g -> ||e|| %.2e, pose error %.2e m\n",
                rs, t.condition_default, a.err.back(), a.t_err, t.d1_joint * t.step_deg, t.d2_joint * t.step_deg,
                t.condition_joint, b.err.back(), b.t_err);
    if (rs == 1) {
      EXPECT_FALSE(a.t_err < 1e-3) << "rs1 with the default angles converged here";
      EXPECT_LT(b.t_err, 1e-6) << "rs1 with tuned angles";
    }
  }
}

TEST(Servo, BadImagesGiveAZeroTwistAndAStatus) {
  const Intrinsics cam = intrinsics_from_fovy(64, 48, 50.0);
  for (Method method : {Method::moments, Method::luminance, Method::hybrid}) {
    ServoConfig cfg;
    cfg.method = method;
    cfg.weight = Weight{WeightKind::quartic, 1.0, weight_a_for_border(WeightKind::quartic, 1.0, 1e-8, cam.r_border())};
    const ServoModel model = model_for(cam, cfg, above(1.0), test::blob_texture());
    ServoData data = make_servo_data(model);
    std::vector<std::uint8_t> black(64 * 48, 0), small(10 * 10, 100);
    const StepResult a = servo_step(model, data, ImageView{black.data(), 64, 48, 64, PixelType::u8}, nullptr);
    EXPECT_EQ(a.status, StepStatus::non_finite) << method_name(method);
    EXPECT_EQ(a.twist.norm(), 0.0);
    const StepResult b = servo_step(model, data, ImageView{small.data(), 10, 10, 10, PixelType::u8}, nullptr);
    EXPECT_EQ(b.status, StepStatus::size_mismatch);
    EXPECT_EQ(b.twist.norm(), 0.0);
    const StepResult c = servo_step(model, data, ImageView{nullptr, 64, 48, 64, PixelType::u8}, nullptr);
    EXPECT_EQ(c.status, StepStatus::bad_image);
    EXPECT_EQ(c.twist.norm(), 0.0);
  }
  std::vector<std::uint8_t> black(64 * 48, 0);
  EXPECT_THROW(make_servo_model(cam, ServoConfig{}, ImageView{black.data(), 64, 48, 64, PixelType::u8}),
               std::invalid_argument);
}

// The law's way down when the matrix it should solve is ill-conditioned: each branch with
// the fault it exists for. The limits are placed between measured condition numbers, so
// every branch is reached whatever the texture's exact figures.
TEST(Servo, IllConditioningHasAWayDownAndABoundedHold) {
  const Intrinsics cam = intrinsics_from_fovy(64, 48, 50.0);
  ServoConfig cfg = quartic6(cam, Method::moments);
  cfg.control.lhat = LhatMode::current;
  cfg.control.max_damped_frames = 5;
  cfg.z_star = 1.0;
  const Pose desired = above(1.0);
  const test::Texture tex = test::blob_texture();
  ServoModel model = model_for(cam, cfg, desired, tex);
  const double cond_star = condition_number(model.L_star, 6);
  // the first of a few starts whose current L is worse conditioned than L*
  test::Rendered img;
  double cond_cur = 0;
  ServoData data = make_servo_data(model);
  for (int k = 0; k < 40 && !(cond_cur > 1.5 * cond_star); ++k) {
    const double s = 1 + k % 4, r = 1 + k / 4;
    img = test::render_plane(cam, start_from(desired, disp(0.02 * s, -0.015 * s, 0.05 * s, 2 * r, -1.5 * r, 5 * r)), tex);
    data = make_servo_data(model);
    const StepResult plain = servo_step(model, data, img.view(), nullptr);
    ASSERT_EQ(plain.status, StepStatus::ok);
    cond_cur = plain.condition;
  }
  ASSERT_GT(cond_cur, 1.5 * cond_star) << "no start whose L is worse than L* (cond " << cond_star << ")";

  // 1. cond(L) above the limit, L* below: L* is solved, the twist applied.
  model.config.control.max_condition = std::sqrt(cond_cur * cond_star);
  data = make_servo_data(model);
  const StepResult fb = servo_step(model, data, img.view(), nullptr);
  EXPECT_EQ(fb.status, StepStatus::fallback_desired);
  EXPECT_NEAR(fb.condition, cond_star, 1e-9 * cond_star);
  // independent: v = -lambda L*^-1 e with a full-pivot LU of L*
  const Eigen::Matrix<double, 6, 6> Ls = model.L_star;
  const Vector6d expect = -cfg.control.gain * Ls.fullPivLu().solve(Vector6d(fb.e));
  EXPECT_LT((fb.twist - expect).norm(), 1e-9 * expect.norm());

  // 2. Neither conditioned: damped least squares for max_damped_frames frames, moving and
  //    with every direction's gain bounded by max_condition / (2 smax), then the final hold.
  model.config.control.max_condition = 0.5 * cond_star;
  data = make_servo_data(model);
  const Eigen::JacobiSVD<Eigen::Matrix<double, 6, 6>> svd(Ls);
  const double bound = model.config.control.max_condition / (2 * svd.singularValues()[0]);
  for (int k = 0; k < 5; ++k) {
    const StepResult d = servo_step(model, data, img.view(), nullptr);
    EXPECT_EQ(d.status, StepStatus::damped) << k;
    EXPECT_GT(d.twist.norm(), 0.0);
    EXPECT_LE(d.twist.norm(), cfg.control.gain * bound * d.e.norm() * (1 + 1e-9));
  }
  for (int k = 0; k < 3; ++k) {
    const StepResult h = servo_step(model, data, img.view(), nullptr);
    EXPECT_EQ(h.status, StepStatus::ill_conditioned) << k;
    EXPECT_EQ(h.twist.norm(), 0.0);
    EXPECT_GT(h.condition, 0.0);  // the reason keeps being measured and reported
  }
  // 3. A conditioned frame ends the hold (the way out: the robot moved, or new limits).
  model.config.control.max_condition = 2 * cond_cur;
  const StepResult back = servo_step(model, data, img.view(), nullptr);
  EXPECT_EQ(back.status, StepStatus::ok);
  EXPECT_GT(back.twist.norm(), 0.0);
  EXPECT_EQ(data.damped_frames, 0);

  // 4. An ill-conditioned L* is refused at teach time: it would leave no way down.
  ServoConfig strict = cfg;
  strict.control.max_condition = 0.5 * cond_star;
  EXPECT_THROW(model_for(cam, strict, desired, tex), std::invalid_argument);
}

// The hybrid's luminance phase on an ill-conditioned H: damped, and the moments take over.
TEST(Servo, IllConditionedLuminanceHandsBackToMoments) {
  const Intrinsics cam = intrinsics_from_fovy(64, 48, 50.0);
  ServoConfig cfg = quartic6(cam, Method::hybrid);
  cfg.hybrid.to_luminance = 1e9;  // straight to the luminance
  cfg.hybrid.to_moments = 2e9;
  const Pose desired = above(1.0);
  const test::Texture tex = test::blob_texture();
  ServoModel model = model_for(cam, cfg, desired, tex);
  const test::Rendered img = test::render_plane(cam, start_from(desired, disp(0.01, 0, 0, 0, 0, 2)), tex);
  ServoData data = make_servo_data(model);
  data.mode = ServoMode::luminance;
  const StepResult a = servo_step(model, data, img.view(), nullptr);
  ASSERT_EQ(a.mode, ServoMode::luminance);
  ASSERT_EQ(a.status, StepStatus::ok);
  model.config.control.max_condition = 0.5 * a.condition;  // H now counts as ill-conditioned
  const StepResult b = servo_step(model, data, img.view(), nullptr);
  EXPECT_EQ(b.mode, ServoMode::luminance);
  EXPECT_EQ(b.status, StepStatus::damped);
  EXPECT_GT(b.twist.norm(), 0.0);
  EXPECT_LT(b.twist.norm(), a.twist.norm());  // damping shortens the step
  EXPECT_EQ(data.mode, ServoMode::moments);   // the next frame is the moments'
}

// The plane the current L needs, estimated from the image alone (plane_estimate.hpp),
// against the renderer's ground truth: a camera moved on a known, varied path in front of
// a plane tilted by ~20 deg. The estimate starts at the prior (parallel at Z*) and must
// find the tilt and the depth.
TEST(Servo, PlaneEstimateFindsTheTrueTiltedPlane) {
  const Intrinsics cam = intrinsics_from_fovy(160, 120, 50.0);
  ServoConfig cfg = quartic6(cam, Method::moments);
  cfg.z_star = 1.0;
  cfg.plane_estimator.enabled = true;
  const test::Texture tex = test::structured_texture();
  const ServoModel model = model_for(cam, cfg, above(1.0), tex);
  ServoData data = make_servo_data(model);
  Pose pose{rotation_from_theta_u(Eigen::Vector3d(0.3, -0.2, 0.1)), Eigen::Vector3d(0.05, -0.03, 1.3)};
  std::vector<double> err_c, err_ab;
  double c_prior_err = 0;
  for (int k = 0; k < 80; ++k) {
    const test::Rendered img = test::render_plane(cam, pose, tex);
    data.dt = kDt;
    const StepResult r = servo_step(model, data, img.view(), nullptr);
    ASSERT_EQ(r.status, StepStatus::ok);
    const Plane truth = plane_from_pose(pose);
    if (k == 0) c_prior_err = std::fabs(r.plane_estimate.C - truth.C) / truth.C;
    EXPECT_EQ(r.plane.C, r.plane_estimate.C);  // no plane given: L used the estimate
    if (k >= 20) {
      err_c.push_back(std::fabs(r.plane_estimate.C - truth.C) / truth.C);
      err_ab.push_back(std::hypot(r.plane_estimate.A - truth.A, r.plane_estimate.B - truth.B) / truth.C);
    }
    Vector6d v;  // the motion actually applied (not the law's): the caller reports it
    v << 0.08 * std::sin(0.21 * k), 0.08 * std::cos(0.17 * k), 0.05 * std::sin(0.11 * k), 0.1 * std::cos(0.13 * k),
        0.1 * std::sin(0.19 * k), 0.05 * std::cos(0.07 * k);
    data.plane_est.twist_prev = v;
    pose = move_camera(pose, v, kDt);
  }
  std::sort(err_c.begin(), err_c.end());
  std::sort(err_ab.begin(), err_ab.end());
  const double tilt = std::acos(plane_from_pose(pose).C / std::sqrt(std::pow(plane_from_pose(pose).A, 2) +
                                                                       std::pow(plane_from_pose(pose).B, 2) +
                                                                       std::pow(plane_from_pose(pose).C, 2)));
  std::printf("[ plane ] prior's depth error %.1f %%; frames 20-79: depth error median %.2f %% max %.2f %%, "
              "(A, B) error / C median %.3f max %.3f (true tilt at the end %.1f deg)\n",
              100 * c_prior_err, 100 * err_c[err_c.size() / 2], 100 * err_c.back(), err_ab[err_ab.size() / 2],
              err_ab.back(), tilt * 180 / M_PI);
  EXPECT_GT(c_prior_err, 0.15);  // the prior is wrong enough for the check to mean something
  // measured: depth 1.4 % (the prior: 30 %); the tilt (|(A, B)| / C = 0.42 here) is seen
  // only through second-order terms: its error 0.23, about half the tilt
  EXPECT_LT(err_c[err_c.size() / 2], 0.03);
  EXPECT_LT(err_ab[err_ab.size() / 2], 0.35);
}

// The closed loop with the estimated plane instead of the true one (thesis 4.5.1's law:
// current L, lambda 1.5) still decreases exponentially to the goal.
TEST(Servo, CurrentLWithEstimatedPlaneConverges) {
  const Intrinsics cam = intrinsics_from_fovy(320, 240, 50.0);
  ServoConfig cfg = quartic6(cam, Method::moments);
  cfg.control.gain = 1.5;
  cfg.control.lhat = LhatMode::current;
  cfg.z_star = 1.2;
  cfg.plane_estimator.enabled = true;
  const Pose desired = above(1.2);
  const test::Texture tex = test::structured_texture();
  const ServoModel model = model_for(cam, cfg, desired, tex);
  ServoData data = make_servo_data(model);
  Pose pose = start_from(desired, disp(0.05, 0.125, 0.10, 5, 5, 25) / 3.0);
  std::vector<double> err;
  double worst_plane = 0;
  for (int k = 0; k < 200; ++k) {
    const test::Rendered img = test::render_plane(cam, pose, tex);
    data.dt = kDt;
    const StepResult r = servo_step(model, data, img.view(), nullptr);
    ASSERT_EQ(r.status, StepStatus::ok) << k;
    err.push_back(r.error_norm);
    const Plane truth = plane_from_pose(pose);
    worst_plane = std::max(worst_plane, std::fabs(r.plane.C - truth.C) / truth.C);
    pose = move_camera(pose, r.twist, kDt);
  }
  const double t_err = (pose.inverse().t - desired.inverse().t).norm();
  // the rate of ln||e|| over the second half (the first mixes in the estimate's transient)
  const double slope = (std::log(err.back()) - std::log(err[100])) / (err.size() - 1 - 100);
  const double expected = std::log(1.0 - cfg.control.gain * kDt);
  std::printf("[ loop ] current L, estimated plane: ||e|| %.2e -> %.2e, slope %.5f per iteration (expected %.5f), "
              "worst depth error of the estimate %.1f %%, final pose error %.2e m\n",
              err.front(), err.back(), slope, expected, 100 * worst_plane, t_err);
  EXPECT_NEAR(slope, expected, 0.05 * std::fabs(expected));
  EXPECT_LT(err.back(), 1e-5 * err.front());
  EXPECT_LT(t_err, 1e-5);
}
