#include "patch_probe.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include "control.hpp"
#include "interaction.hpp"
#include "poses.hpp"
#include "servo.hpp"
#include "weights.hpp"

namespace phomo::test {

Rendered render_scene(const PatchScene& sc, const Pose& cMo) { return render_plane(sc.cam, cMo, sc.tex, sc.samples); }

HomographyModel patch_scene_model(const PatchScene& sc, const Rendered& desired) {
  HomographyParams p;
  p.finest_width = 0;  // the camera's full resolution as the finest level
  return make_homography_model(sc.cam, p, desired.view(), sc.z);
}

PatchSums patch_sums_at(const PatchScene& sc, const HomographyModel& m, const Pose& cMo, const double photo[4],
                        double gain, double bias, bool clamp) {
  Rendered img = render_scene(sc, cMo);
  for (double& p : img.pixels) p = clamp ? std::clamp(gain * p + bias, 0.0, 1.0) : gain * p + bias;
  HomographyData d = make_homography_data(m);
  if (prepare_homography_frame(m, d, img.view()) != MomentStatus::ok)
    throw std::runtime_error("patch_sums_at: the frame could not be prepared");
  return patch_sums(m, d, 0, homography_of(truth(cMo, sc.desired), sc.z), photo);
}

void thesis_features_on_patch(const PatchScene& sc, const HomographyModel& m, const Pose& cMo, const FeatureParams& fp,
                              FeatureVector* s, FeatureMatrix* L) {
  const Rendered img = render_scene(sc, cMo);
  HomographyData d = make_homography_data(m);
  if (prepare_homography_frame(m, d, img.view()) != MomentStatus::ok)
    throw std::runtime_error("thesis_features_on_patch: the frame could not be prepared");
  const HomographyLevel& lv = m.levels[0];
  const std::vector<double>& I = d.current[0];
  const int W = lv.camera.width, H = lv.camera.height;
  const Eigen::Matrix3d G = homography_of(truth(cMo, sc.desired), sc.z);
  double mo[moment_count(4)] = {};
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const Eigen::Vector3d p = G * Eigen::Vector3d(lv.x[u], lv.y[v], 1.0);
      const double x = p.x() / p.z(), y = p.y() / p.z();
      const double uc = lv.camera.u_of_x(x), vc = lv.camera.v_of_y(y);
      double In = lv.desired[static_cast<std::size_t>(v) * W + u];
      if (uc >= 0 && uc <= W - 1 && vc >= 0 && vc <= H - 1) {
        const int u0 = std::min(static_cast<int>(uc), W - 2), v0 = std::min(static_cast<int>(vc), H - 2);
        const double a = uc - u0, b = vc - v0;
        auto at = [&](int uu, int vv) { return I[static_cast<std::size_t>(vv) * W + uu]; };
        In = (1 - a) * (1 - b) * at(u0, v0) + a * (1 - b) * at(u0 + 1, v0) + (1 - a) * b * at(u0, v0 + 1) + a * b * at(u0 + 1, v0 + 1);
      }
      const double j = In * G.determinant() / (p.z() * p.z() * p.z()) * lv.camera.pixel_area();
      double xp[5] = {1, x, x * x, x * x * x, x * x * x * x}, yq[5] = {1, y, y * y, y * y * y, y * y * y * y};
      for (int i = 0; i < moment_count(4); ++i) {
        int pp, qq;
        moment_pq(i, &pp, &qq);
        mo[i] += xp[pp] * yq[qq] * j;
      }
    }
  static const InteractionModel im = make_interaction_model(Weight{}, 4);
  double Lm[moment_count(3) * 6];
  evaluate_interaction(im, mo, plane_of(truth(cMo, sc.desired), sc.z), Lm);
  compute_features_and_interaction(fp, mo, Lm, s, L);
}

ZeroSearch search_wrong_zeros(const PatchScene& sc, int runs, unsigned seed, int steps) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(-1, 1);
  const Rendered des = render_scene(sc, sc.desired);
  const HomographyModel m = patch_scene_model(sc, des);
  PatchModel pm = make_patch_model(sc.z, 0);
  const double unit[4] = {1, 0, 0, 0};
  FeatureVector s_star;
  FeatureMatrix L_star;
  {
    const PatchSums s0 = patch_sums_at(sc, m, sc.desired, unit);
    pm.params.a_star = s0.m[0];
    patch_features(pm, s0, Plane::parallel(sc.z), &s_star, &L_star);
    pm.params.alpha_ref = s_star[5];
  }
  // the whole image's moments, for comparison
  ServoConfig wc;
  wc.method = Method::moments;
  wc.weight.kind = WeightKind::quartic;
  wc.weight.a = weight_a_for_border(WeightKind::quartic, 1.0, 0.01, sc.cam.r_border());
  wc.features.set = FeatureSet::dof6;
  wc.control.lhat = LhatMode::current;
  wc.control.gain = 0.5;
  wc.control.max_linear = wc.control.max_angular = INFINITY;
  wc.z_star = sc.z;
  const ServoModel whole = make_servo_model(sc.cam, wc, des.view());
  FeatureParams tp;  // the thesis's set on the patch: rs3 at 0 and 90 deg
  tp.z_star = sc.z;
  tp.a_star = pm.params.a_star;
  FeatureVector ts_star;
  {
    FeatureMatrix unused;
    thesis_features_on_patch(sc, m, sc.desired, tp, &ts_star, &unused);
    tp.alpha_ref = ts_star[5];
  }
  ZeroSearch out;
  out.runs = runs;
  const FeatureParams f6;
  auto at_goal = [&](const Pose& p) {
    const Pose end = sc.desired * p.inverse();
    return end.t.norm() < 1e-4 && angle_of(end.R) < 0.01 * kDeg;
  };
  for (int run = 0; run < runs; ++run) {
    const Vector6d d = disp(0.05 * U(rng), 0.125 * U(rng), 0.10 * U(rng), 5 * U(rng), 5 * U(rng), 25 * U(rng));
    Pose pose = start_from(sc.desired, d), wpose = pose, tpose = pose;
    double te = INFINITY, e_norm = INFINITY, we = INFINITY;
    ServoData wd = make_servo_data(whole);
    for (int it = 0; it < steps; ++it) {
      const Plane pl = plane_of(truth(pose, sc.desired), sc.z);
      FeatureVector s, e;
      FeatureMatrix L;
      patch_features(pm, patch_sums_at(sc, m, pose, unit), pl, &s, &L);
      feature_error(f6, s, s_star, &e);
      e_norm = e.norm();
      out.max_cond = std::max(out.max_cond, lhat_condition(f6, L));
      const Eigen::Matrix<double, 6, 6> Lsq = L;
      const Vector6d v = -0.5 * Lsq.fullPivLu().solve(e);
      pose = move_camera(pose, v, 1.0);
      // the whole image's moments from the same start
      const Rendered img = render_scene(sc, wpose);
      const Plane wpl = plane_of(truth(wpose, sc.desired), sc.z);
      const StepResult wr = servo_step(whole, wd, img.view(), &wpl);
      we = wr.error_norm;
      wpose = move_camera(wpose, wr.twist, 1.0);
      // the thesis's features on the patch from the same start
      FeatureVector ts, te6;
      FeatureMatrix tL;
      thesis_features_on_patch(sc, m, tpose, tp, &ts, &tL);
      feature_error(tp, ts, ts_star, &te6);
      te = te6.norm();
      const Eigen::Matrix<double, 6, 6> tLsq = tL;
      const Vector6d tv = -0.5 * tLsq.fullPivLu().solve(te6);
      if (tv.allFinite()) tpose = move_camera(tpose, tv, 1.0);
    }
    const bool thome = at_goal(tpose), home = at_goal(pose), whome = at_goal(wpose);
    out.thesis_goal += thome;
    out.thesis_wrong += !thome && te < 1e-4;
    out.goal += home;
    out.wrong += !home && e_norm < 1e-6;
    out.stalled += !home && !(e_norm < 1e-6);
    out.whole_goal += whome;
    out.whole_wrong += !whome && we < 1e-4;
    const Pose end = sc.desired * pose.inverse();
    out.patch_runs.push_back(ZeroRun{d, end.t.norm(), angle_of(end.R) / kDeg, e_norm, home});
  }
  return out;
}

}  // namespace phomo::test
