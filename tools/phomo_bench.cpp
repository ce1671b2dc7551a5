// phomo-bench: per-stage timings of the controller's building blocks on synthetic frames,
// with medians, tail percentiles and the ratio to the plain reference loop.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <thread>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "camera_file.hpp"
#include "cli.hpp"
#include "config.hpp"
#include "controller.hpp"
#include "image_stamp.hpp"
#include "interaction.hpp"
#include "moments.hpp"
#include "servo.hpp"

using namespace phomo;

static const char* kUsage = "phomo-bench [--width W --height H] [--frames N] [--json]";

namespace {

struct Result {
  std::string name;
  int width, height, frames;
  double median_us, p99_us, max_us;
};

// A timed case: `frames` calls of f. Cases of one size run in turns of consecutive calls
// (warm caches, as in the controller's steady state), ten turns each, so that load from
// elsewhere on a shared machine falls on every case alike and the ratios between them
// stay meaningful.
struct Case {
  std::string name;
  int frames;
  std::function<double()> f;
  std::vector<double> us;
};

void run_in_turns(std::vector<Case>& cases, double* sink) {
  const int turns = 10;
  for (Case& c : cases) c.us.reserve(c.frames);
  for (int t = 0; t < turns; ++t)
    for (Case& c : cases) {
      const int target = static_cast<int>(static_cast<long>(c.frames) * (t + 1) / turns);
      if (static_cast<int>(c.us.size()) >= target) continue;
      *sink += c.f();  // re-warm after the other cases ran
      while (static_cast<int>(c.us.size()) < target) {
        const auto t0 = std::chrono::steady_clock::now();
        *sink += c.f();
        const auto t1 = std::chrono::steady_clock::now();
        c.us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
      }
    }
}

Result summarize(const Case& c, int w, int h) {
  std::vector<double> us = c.us;
  std::sort(us.begin(), us.end());
  auto pct = [&](double p) {
    const std::size_t k = std::min(us.size() - 1, static_cast<std::size_t>(std::ceil(p * us.size()) - 1));
    return us[k];
  };
  const double median = us.size() % 2 ? us[us.size() / 2]
                                      : 0.5 * (us[us.size() / 2 - 1] + us[us.size() / 2]);
  return Result{c.name, w, h, static_cast<int>(us.size()), median, pct(0.99), us.back()};
}

cv::Mat synthetic_image(int w, int h) {
  cv::Mat img(h, w, CV_8UC1);
  unsigned state = 12345u;
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      state = state * 1664525u + 1013904223u;
      const double s = 128 + 80 * std::sin(0.05 * u) * std::cos(0.07 * v) + ((state >> 24) % 40) - 20;
      img.at<std::uint8_t>(v, u) = static_cast<std::uint8_t>(std::clamp(s, 0.0, 255.0));
    }
  return img;
}

void bench_size(int w, int h, int frames, std::vector<Result>& out, double* sink) {
  const Intrinsics cam = intrinsics_from_fovy(w, h, 45.0);
  const cv::Mat img = synthetic_image(w, h);
  const ImageView view{img.data, img.cols, img.rows, img.step[0], PixelType::u8};
  const int order = 8;
  auto weight_of = [&](WeightKind kind) {
    return Weight{kind, 1.0, weight_a_for_border(kind, 1.0, 1e-8, cam.r_border())};
  };
  // Models and data live for the whole run: built once, as in the controller.
  const MomentModel none = make_moment_model(cam, weight_of(WeightKind::none), order);
  const MomentModel quartic = make_moment_model(cam, weight_of(WeightKind::quartic), order);
  const MomentModel gauss = make_moment_model(cam, weight_of(WeightKind::gauss), order);
  MomentData d_none = make_moment_data(none), d_gauss = make_moment_data(gauss),
             d_quartic = make_moment_data(quartic);
  MomentIntegral integral = make_moment_integral(none);
  const InteractionModel im = make_interaction_model(quartic.weight, order);
  std::vector<double> L(im.l_count() * 6), ref(moment_count(order));
  const Plane plane{0.01, -0.02, 1.0 / 1.8};
  const Roi window{w / 4, h / 4, 3 * w / 4, 3 * h / 4};
  const int few = std::max(3, std::min(frames, 20));

  std::vector<Case> cases;
  cases.push_back({"moments_none_o8", frames, [&] { compute_moments(none, d_none, view); return d_none.m[0]; }, {}});
  cases.push_back({"moments_gauss_o8", frames, [&] { compute_moments(gauss, d_gauss, view); return d_gauss.m[0]; }, {}});
  cases.push_back({"moments_quartic_o8", frames, [&] { compute_moments(quartic, d_quartic, view); return d_quartic.m[0]; }, {}});
  cases.push_back({"interaction_quartic_o3", frames, [&] {
                     evaluate_interaction(im, d_quartic.m.data(), plane, L.data());
                     return L[0];
                   }, {}});
  cases.push_back({"integral_build_o8", few, [&] {
                     build_moment_integral(none, integral, view);
                     return integral.prefix.back();
                   }, {}});
  cases.push_back({"integral_window_o8", frames, [&] {
                     integral_moments(none, integral, window, ref.data());
                     return ref[0];
                   }, {}});
  cases.push_back({"reference_moments_o8", few, [&] {
                     reference_moments(cam, quartic.weight, order, view, Roi{0, 0, w, h}, ref.data());
                     return ref[0];
                   }, {}});
  cases.push_back({"opencv_moments_o3", frames, [&] { return cv::moments(img, false).m00; }, {}});
  // lens undistortion of a frame (the controller's remap, maps from OpenCV's model), and
  // OpenCV's own cv::remap with the same maps for the ratio
  Calibration lens;
  lens.camera = cam;
  lens.distortion = {-0.25, 0.08, 0.001, -0.0005, -0.01};
  const RemapModel undist = undistort_model(lens);
  RemapData d_undist = make_remap_data(undist);
  cv::Mat map1, map2, remapped;
  const cv::Mat K = (cv::Mat_<double>(3, 3) << cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
  cv::initUndistortRectifyMap(K, lens.distortion, cv::Mat(), K, img.size(), CV_16SC2, map1, map2);
  cases.push_back({"undistort", frames, [&] {
                     ImageView o;
                     remap(undist, d_undist, view, &o);
                     return static_cast<double>(o.data[o.stride * (h / 2) + w / 2]);
                   }, {}});
  cases.push_back({"opencv_remap_16sc2", frames, [&] {
                     cv::remap(img, remapped, map1, map2, cv::INTER_LINEAR);
                     return static_cast<double>(remapped.at<std::uint8_t>(h / 2, w / 2));
                   }, {}});
  run_in_turns(cases, sink);

  // Whole controller steps (servo_step): the desired image is the synthetic frame, the
  // current one the same pattern shifted by a few pixels.
  cv::Mat shifted;
  const cv::Mat M = (cv::Mat_<double>(2, 3) << 1, 0, 3.5, 0, 1, -2.0);
  cv::warpAffine(img, shifted, M, img.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  const ImageView cur{shifted.data, shifted.cols, shifted.rows, shifted.step[0], PixelType::u8};
  auto servo_config = [&](Method method, WeightKind kind, FeatureSet set, bool desired_L) {
    ServoConfig c;
    c.method = method;
    c.weight = weight_of(kind);
    c.features.set = set;
    c.control.lhat = LhatMode::current;
    c.luminance.desired_L = desired_L;
    c.z_star = 1.0;
    // the synthetic frame is a timing input, not a task: its 6-DOF L* is ill-conditioned
    // (cond ~ 8e6), which the controller would refuse to teach
    c.control.max_condition = 1e12;
    return c;
  };
  const ServoModel wpm6 = make_servo_model(cam, servo_config(Method::moments, WeightKind::quartic, FeatureSet::dof6, false), view);
  const ServoModel pm4 = make_servo_model(cam, servo_config(Method::moments, WeightKind::none, FeatureSet::dof4, false), view);
  const ServoModel lum = make_servo_model(cam, servo_config(Method::luminance, WeightKind::none, FeatureSet::dof4, false), view);
  const ServoModel lumd = make_servo_model(cam, servo_config(Method::luminance, WeightKind::none, FeatureSet::dof4, true), view);
  ServoConfig est_cfg = servo_config(Method::moments, WeightKind::quartic, FeatureSet::dof6, false);
  est_cfg.plane_estimator.enabled = true;  // L_s at four planes, the estimator's 3 x 3 solve
  const ServoModel wpm6e = make_servo_model(cam, est_cfg, view);
  ServoConfig lvl_cfg = servo_config(Method::luminance, WeightKind::none, FeatureSet::dof4, false);
  lvl_cfg.dof = 6;
  // a coarse pyramid level (8 x 8 blocks, fewer on tiny frames: a level keeps 8 x 8 pixels)
  lvl_cfg.luminance.scale = std::max(1, std::min({8, w / 8, h / 8}));
  const ServoModel lum8 = make_servo_model(cam, lvl_cfg, view);
  ServoData d_wpm6 = make_servo_data(wpm6), d_pm4 = make_servo_data(pm4), d_lum = make_servo_data(lum),
            d_lumd = make_servo_data(lumd), d_wpm6e = make_servo_data(wpm6e), d_lum8 = make_servo_data(lum8);
  d_wpm6e.dt = 0.04;
  // the homography: warm started (each frame from the last alignment) with the default
  // finest level (at most 320 wide) and at most 160 wide, and the acquisition of a first frame
  ServoConfig hom_cfg = servo_config(Method::homography, WeightKind::none, FeatureSet::dof4, false);
  hom_cfg.homography.finest_width = 320;
  const ServoModel hom = make_servo_model(cam, hom_cfg, view);
  hom_cfg.homography.robust = 0;  // the robust weights' cost, in the same run
  const ServoModel hom_plain = make_servo_model(cam, hom_cfg, view);
  hom_cfg.homography.robust = HomographyParams{}.robust;
  hom_cfg.homography.finest_width = 160;
  const ServoModel hom160 = make_servo_model(cam, hom_cfg, view);
  ServoData d_hom = make_servo_data(hom), d_hom160 = make_servo_data(hom160), d_homa = make_servo_data(hom),
            d_hom_plain = make_servo_data(hom_plain);
  std::vector<Case> steps;
  steps.push_back({"frame_homography", frames, [&] { return servo_step(hom, d_hom, cur, nullptr).twist[0]; }, {}});
  steps.push_back({"frame_homography_unweighted", frames, [&] { return servo_step(hom_plain, d_hom_plain, cur, nullptr).twist[0]; }, {}});
  steps.push_back({"frame_homography_finest160", frames, [&] { return servo_step(hom160, d_hom160, cur, nullptr).twist[0]; }, {}});
  // a camera in motion: the pattern shifted by 1 pixel a frame (and turned by 0.1 deg) back and
  // forth over 40 frames, each frame tracked from the last (the motion of the last two
  // continued), as a closed loop sees it; reversals included
  std::vector<cv::Mat> moving;
  for (int k = 0; k < 80; ++k) {
    const int t = k < 40 ? k : 79 - k;
    const double a = 0.1 * M_PI / 180.0 * t, ca = std::cos(a), sa = std::sin(a);
    const double cx = 0.5 * w, cy = 0.5 * h;
    const cv::Mat R = (cv::Mat_<double>(2, 3) << ca, -sa, cx - ca * cx + sa * cy + 3.5 + 1.0 * t, sa, ca,
                       cy - sa * cx - ca * cy - 2.0 + 0.6 * t);
    cv::Mat f;
    cv::warpAffine(img, f, R, img.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
    moving.push_back(f);
  }
  ServoData d_homv = make_servo_data(hom);
  std::size_t next_moving = 0;
  long moving_lost = 0;
  steps.push_back({"frame_homography_moving", frames, [&] {
                     const cv::Mat& f = moving[next_moving++ % moving.size()];
                     const StepResult r = servo_step(hom, d_homv, ImageView{f.data, w, h, f.step[0], PixelType::u8}, nullptr);
                     moving_lost += !r.alignment.ok;
                     return r.twist[0];
                   }, {}});
  long acq_found = 0, acq_runs = 0, acq_nm_found = 0, acq_nm_runs = 0;  // (printed: how many aligned)
  steps.push_back({"frame_homography_acquisition", few, [&] {
                     d_homa.homography.valid = false;
                     const StepResult r = servo_step(hom, d_homa, cur, nullptr);
                     acq_found += r.alignment.ok;
                     ++acq_runs;
                     return r.twist[0];
                   }, {}});
  // the same search without the moment candidates (homography.acquisition_moment_starts 0): what
  // scoring them costs where the grid's candidates fit
  ServoConfig hom_nm_cfg = hom_cfg;
  hom_nm_cfg.homography.finest_width = 320;
  hom_nm_cfg.homography.acquisition_moment_starts = 0;
  const ServoModel hom_nm = make_servo_model(cam, hom_nm_cfg, view);
  ServoData d_homa_nm = make_servo_data(hom_nm);
  steps.push_back({"frame_homography_acquisition_no_moments", few, [&] {
                     d_homa_nm.homography.valid = false;
                     const StepResult r = servo_step(hom_nm, d_homa_nm, cur, nullptr);
                     acq_nm_found += r.alignment.ok;
                     ++acq_nm_runs;
                     return r.twist[0];
                   }, {}});
  // kind patch: the alignment above, then the taught patch's moments, their features and L, and
  // the 6x6 solve (frame_patch); the part beyond the alignment alone (patch_law, on the frame's
  // last alignment), the "per-frame moment law"
  ServoConfig patch_cfg = hom_cfg;
  patch_cfg.homography.finest_width = 320;
  patch_cfg.method = Method::patch;
  patch_cfg.control.lhat = LhatMode::current;
  const ServoModel patch = make_servo_model(cam, patch_cfg, view);
  ServoData d_patch = make_servo_data(patch), d_patch_law = make_servo_data(patch);
  const StepResult patch_r = servo_step(patch, d_patch_law, cur, nullptr);
  steps.push_back({"frame_patch", frames, [&] { return servo_step(patch, d_patch, cur, nullptr).twist[0]; }, {}});
  auto patch_law = [&](int level) {  // on the last alignment: the sums, features, L, the solve
    const PatchSums ps = patch_sums(patch.homography, d_patch_law.homography, level, patch_r.alignment.G,
                                    patch_r.alignment.photo, patch_r.alignment.cut);
    FeatureVector s, e;
    FeatureMatrix L, Lhat;
    patch_features(patch.patch, ps, patch_r.plane, &s, &L);
    const FeatureParams f6;
    feature_error(f6, s, patch.s_star, &e);
    lhat_from(LhatMode::current, L, patch.L_star, &Lhat);
    return control_step(patch_cfg.control, f6, Lhat, e).twist[0];
  };
  steps.push_back({"patch_law", frames, [&] { return patch_law(0); }, {}});
  // homography.patch_level 1: the sums on the level above the finest (a quarter of the samples)
  if (patch.homography.levels.size() > 1) steps.push_back({"patch_law_level1", frames, [&] { return patch_law(1); }, {}});
  steps.push_back({"frame_wpm_6dof", frames, [&] { return servo_step(wpm6, d_wpm6, cur, nullptr).twist[0]; }, {}});
  steps.push_back({"frame_pm_4dof", frames, [&] { return servo_step(pm4, d_pm4, cur, nullptr).twist[0]; }, {}});
  steps.push_back({"frame_luminance", frames, [&] { return servo_step(lum, d_lum, cur, nullptr).twist[0]; }, {}});
  steps.push_back({"frame_luminance_desired", frames, [&] { return servo_step(lumd, d_lumd, cur, nullptr).twist[0]; }, {}});
  steps.push_back({"frame_wpm_6dof_plane_estimate", frames, [&] { return servo_step(wpm6e, d_wpm6e, cur, nullptr).twist[0]; }, {}});
  steps.push_back({"frame_luminance_6dof_level8", frames, [&] { return servo_step(lum8, d_lum8, cur, nullptr).twist[0]; }, {}});
  // The worst frames of the tracked path: a frame that does not verify from the last alignment
  // runs again coarse to fine from the top and is refused (a mirrored view; the view half
  // covered by a grey card), every time from the same trusted start
  cv::Mat mirrored, covered = shifted.clone(), black = cv::Mat::zeros(h, w, CV_8UC1), grating(h, w, CV_8UC1);
  cv::flip(shifted, mirrored, 1);
  covered(cv::Rect(0, 0, w / 2, h)).setTo(128);
  // a periodic view that is not the taught one: a grating of 16-pixel period, turned 30 deg
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u)
      grating.at<std::uint8_t>(v, u) =
          static_cast<std::uint8_t>(128 + 100 * std::sin(2 * M_PI * (0.866 * u + 0.5 * v) / 16.0));
  const ImageView mir{mirrored.data, w, h, mirrored.step[0], PixelType::u8};
  const ImageView cov{covered.data, w, h, covered.step[0], PixelType::u8};
  const ImageView blk{black.data, w, h, black.step[0], PixelType::u8};
  const ImageView per{grating.data, w, h, grating.step[0], PixelType::u8};
  // (whole: both runs, as servo_step does; near: the near start alone, what phomo-ctl's frame
  // path runs before it hands the run from the top to its worker)
  ServoData d_homm = make_servo_data(hom), d_homc = make_servo_data(hom), d_homm_n = make_servo_data(hom),
            d_homc_n = make_servo_data(hom), d_homb_n = make_servo_data(hom), d_homp_n = make_servo_data(hom);
  d_homm_n.homography.stage = d_homc_n.homography.stage = d_homb_n.homography.stage = d_homp_n.homography.stage =
      TrackStage::near;
  auto refused = [&](ServoData& d, const ImageView& v) {
    d.homography.G = Eigen::Matrix3d::Identity();
    d.homography.valid = true;
    return servo_step(hom, d, v, nullptr).twist[0];
  };
  steps.push_back({"frame_homography_refused_mirrored", few, [&] { return refused(d_homm, mir); }, {}});
  steps.push_back({"frame_homography_refused_half_covered", few, [&] { return refused(d_homc, cov); }, {}});
  steps.push_back({"frame_homography_refused_mirrored_near", few, [&] { return refused(d_homm_n, mir); }, {}});
  steps.push_back({"frame_homography_refused_half_covered_near", few, [&] { return refused(d_homc_n, cov); }, {}});
  steps.push_back({"frame_homography_refused_black_near", few, [&] { return refused(d_homb_n, blk); }, {}});
  steps.push_back({"frame_homography_refused_periodic_near", few, [&] { return refused(d_homp_n, per); }, {}});
  // First frames that run past the near search, each a whole first search (the search's costly
  // stages run on one failed search in kFullSearchEvery: here on every run, the worst case): half
  // the taught view out of the frame (shifted by half its width, the rest a plain dark wall: the
  // near search misses it, the widened stage finds it); the mirrored view (on this texture a
  // sinusoid's mirror is near a shift of it: found, above accept_residual); and views of another
  // scene, a periodic grating, a smooth pattern and a black frame, which every stage searches and
  // none may accept.
  // How many of the runs aligned is printed.
  // another scene that is not periodic: products of oblique sinusoids and a chirp, smooth at the
  // coarsest levels, where many places of every grid score alike (the near stage keeps its 128,
  // the half turns score all of them: the slowest first frame measured)
  cv::Mat other(h, w, CV_8UC1);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u)
      other.at<std::uint8_t>(v, u) = static_cast<std::uint8_t>(128 + 60 * std::sin(0.11 * u + 0.03 * v) * std::sin(0.02 * u - 0.09 * v) +
                                                                30 * std::cos(0.013 * u * v / 40.0));
  const ImageView oth{other.data, w, h, other.step[0], PixelType::u8};
  cv::Mat half_view;
  const cv::Mat Mh = (cv::Mat_<double>(2, 3) << 1, 0, 0.55 * w, 0, 1, 0);
  cv::warpAffine(img, half_view, Mh, img.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(20));
  const ImageView hv{half_view.data, w, h, half_view.step[0], PixelType::u8};
  struct FirstFrame {
    const char* name;
    ImageView view;
    ServoData data;
    long found = 0, runs = 0;
  };
  std::vector<FirstFrame> firsts;
  firsts.push_back({"frame_homography_acquisition_half_view", hv, make_servo_data(hom)});
  firsts.push_back({"frame_homography_acquisition_mirrored", mir, make_servo_data(hom)});
  firsts.push_back({"frame_homography_acquisition_periodic", per, make_servo_data(hom)});
  firsts.push_back({"frame_homography_acquisition_other_scene", oth, make_servo_data(hom)});
  firsts.push_back({"frame_homography_acquisition_black", blk, make_servo_data(hom)});
  for (FirstFrame& f : firsts)
    steps.push_back({f.name, few, [&f, &hom] {
                       f.data.homography.valid = false;
                       f.data.homography.failed_searches = 0;
                       const StepResult r = servo_step(hom, f.data, f.view, nullptr);
                       f.found += r.alignment.ok;
                       ++f.runs;
                       return r.twist[0];
                     }, {}});
  // The search's part on the frame path: the levels of the frame it starts on
  HomographyData d_prep = make_homography_data(hom.homography);
  steps.push_back({"frame_homography_levels", frames, [&] {
                     prepare_homography_frame(hom.homography, d_prep, cur);
                     return d_prep.current[0][0];
                   }, {}});
  run_in_turns(steps, sink);
  // (these two keep the count of failed searches from run to run, as a controller does: a search
  // that fails runs its costly stages on one failed search in kFullSearchEvery)
  std::fprintf(stderr, "phomo-bench: %dx%d: frame_homography_acquisition: aligned in %ld of %ld runs\n", w, h, acq_found,
               acq_runs);
  std::fprintf(stderr, "phomo-bench: %dx%d: frame_homography_acquisition_no_moments: aligned in %ld of %ld runs\n", w, h,
               acq_nm_found, acq_nm_runs);
  for (const FirstFrame& f : firsts)
    std::fprintf(stderr, "phomo-bench: %dx%d: %s: aligned in %ld of %ld runs\n", w, h, f.name, f.found, f.runs);
  if (moving_lost > 0)
    std::fprintf(stderr, "phomo-bench: %dx%d: frame_homography_moving: %ld of %zu frames not tracked (their search timed too)\n",
                 w, h, moving_lost, next_moving);
  for (Case& c : steps) cases.push_back(std::move(c));

  // Whole controller frames (phomo-ctl's per-frame logic on a decoded message: the checks, the
  // step, the twist) with the default configuration and the search on its worker beside the
  // frame path, as the live process runs it: a frame answered while a search runs (the search
  // held at its gate, so that every timed frame is one), and a tracked frame.
  std::vector<std::uint8_t> taught_px(img.data, img.data + static_cast<std::size_t>(w) * h),
      cur_px(shifted.data, shifted.data + static_cast<std::size_t>(w) * h);
  ControllerConfig ctl_cfg = load_config("");
  ctl_cfg.servo.homography.finest_width = 320;
  std::int64_t utime = 1;
  bot_core::image_t msg = gray8_message(w, h, cur_px, utime);
  std::vector<Case> ctl_cases;
  try {
    const ImageView taught{taught_px.data(), w, h, static_cast<std::size_t>(w), PixelType::u8};
    auto searching = std::make_unique<Controller>(ctl_cfg, cam, taught, RemapModel{}, Acquirer::Run::beside);
    auto tracking = std::make_unique<Controller>(ctl_cfg, cam, taught, RemapModel{}, Acquirer::Run::beside);
    searching->acquisition_gate(false);
    auto frame = [&](Controller& c) {
      msg.utime = utime += 33333;
      c.on_image(msg, msg.utime, msg.utime);
      return c.twist.linear[0] + c.status.mode;
    };
    frame(*searching);  // starts the search that never ends while timed
    // the tracking controller's first search, waited for (an event: its mode changes)
    for (int k = 0; k < 100000 && (frame(*tracking), tracking->status.mode == phomo::status_t::MODE_ACQUIRING); ++k)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    ctl_cases.push_back({"ctl_frame_while_searching", frames, [&] { return frame(*searching); }, {}});
    ctl_cases.push_back({"ctl_frame_tracked", frames, [&] { return frame(*tracking); }, {}});
    run_in_turns(ctl_cases, sink);
    if (searching->status.mode != phomo::status_t::MODE_ACQUIRING || tracking->status.mode == phomo::status_t::MODE_ACQUIRING)
      std::fprintf(stderr, "phomo-bench: %dx%d: the controller cases did not run as meant (modes %d, %d)\n", w, h,
                   searching->status.mode, tracking->status.mode);
    searching->acquisition_gate(true);  // its search ends, and the worker is joined
  } catch (const std::exception& e) {
    std::fprintf(stderr, "phomo-bench: %dx%d: no controller cases (%s)\n", w, h, e.what());
  }
  for (Case& c : ctl_cases) cases.push_back(std::move(c));
  for (const Case& c : cases) out.push_back(summarize(c, w, h));
}

}  // namespace

int main(int argc, char** argv) {
  return cli::run("phomo-bench", kUsage, [&]() {
    cli::Parser p("phomo-bench", kUsage,
                  "Per-stage and whole-step timings of the core (median, p99, max in microseconds, and the ratio to\n"
                  "the plain loop), measured here and printed; nothing is asserted. Default: 320x240, 640x480, 1280x960.");
    int width = 0, height = 0, frames = 200;
    bool json = false;
    p.option("--width", width, "image width (pixels; with --height: that one size only; 0: the three default sizes)");
    p.option("--height", height, "image height (pixels)");
    p.option("--frames", frames, "timed repetitions of each case");
    p.flag("--json", json, "print JSON rows (name, size, frames, median_us, p99_us, max_us) instead of a table");
    if (!p.parse(argc, argv)) return 0;
    if ((width > 0) != (height > 0)) throw cli::UsageError("give both --width and --height");
    if (width < 0 || height < 0 || width > 8192 || height > 8192)
      throw cli::UsageError("--width/--height must be in [1, 8192]");
    if (frames < 1) throw cli::UsageError("--frames must be positive");
    std::vector<std::pair<int, int>> sizes = {{320, 240}, {640, 480}, {1280, 960}};
    if (width > 0) sizes = {{width, height}};
    std::vector<Result> results;
    double sink = 0;
    for (auto [w, h] : sizes) bench_size(w, h, frames, results, &sink);

    // Ratio of each kernel to the plain double loop at the same size.
    auto reference = [&](const Result& r) {
      for (const Result& x : results)
        if (x.name == "reference_moments_o8" && x.width == r.width && x.height == r.height)
          return x.median_us;
      return 0.0;
    };
    if (json) {
      nlohmann::ordered_json out;
      out["results"] = nlohmann::ordered_json::array();
      for (const Result& r : results) {
        nlohmann::ordered_json j;
        j["name"] = r.name;
        j["width"] = r.width;
        j["height"] = r.height;
        j["frames"] = r.frames;
        j["median_us"] = r.median_us;
        j["p99_us"] = r.p99_us;
        j["max_us"] = r.max_us;
        j["speedup_vs_reference"] = reference(r) / r.median_us;
        out["results"].push_back(j);
      }
      out["checksum"] = sink;  // keeps the timed work observable
      std::printf("%s\n", out.dump(2).c_str());
    } else {
      std::printf("%-24s %9s %7s %11s %11s %11s %9s\n", "name", "size", "frames", "median_us",
                  "p99_us", "max_us", "speedup");
      for (const Result& r : results)
        std::printf("%-24s %4dx%-4d %7d %11.2f %11.2f %11.2f %8.1fx\n", r.name.c_str(), r.width,
                    r.height, r.frames, r.median_us, r.p99_us, r.max_us, reference(r) / r.median_us);
    }
    return 0;
  });
}
