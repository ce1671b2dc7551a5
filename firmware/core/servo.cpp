#include "servo.hpp"

#include <algorithm>
#include <cmath>

namespace phomo {

const char* method_name(Method m) {
  switch (m) {
    case Method::moments: return "moments";
    case Method::luminance: return "luminance";
    case Method::hybrid: return "hybrid";
    case Method::homography: return "homography";
    case Method::patch: return "patch";
  }
  return "?";
}

bool parse_method(const std::string& s, Method* out) {
  if (s == "moments") *out = Method::moments;
  else if (s == "luminance") *out = Method::luminance;
  else if (s == "hybrid") *out = Method::hybrid;
  else if (s == "homography") *out = Method::homography;
  else if (s == "patch") *out = Method::patch;
  else return false;
  return true;
}

const char* step_status_name(StepStatus s) {
  switch (s) {
    case StepStatus::ok: return "ok";
    case StepStatus::bad_image: return "bad_image";
    case StepStatus::size_mismatch: return "size_mismatch";
    case StepStatus::non_finite: return "non_finite";
    case StepStatus::ill_conditioned: return "ill_conditioned";
    case StepStatus::fallback_desired: return "fallback_desired";
    case StepStatus::damped: return "damped";
    case StepStatus::not_aligned: return "not_aligned";
  }
  return "?";
}

int task_columns(const ServoConfig& c, std::array<int, 6>* cols) {
  // the homography drives the pose itself, whatever the moment features: six DOF, or the
  // 4-DOF task
  if (uses_alignment(c.method)) {
    *cols = c.dof == 4 ? std::array<int, 6>{kVx, kVy, kVz, kWz, -1, -1} : std::array<int, 6>{kVx, kVy, kVz, kWx, kWy, kWz};
    return c.dof == 4 ? 4 : 6;
  }
  const int n = feature_columns(c.features, cols);
  // the moments alone drive what their features control: a partitioned task needs the
  // hybrid's luminance phase for the other DOF
  if (c.dof == 0 || c.dof == n || c.method == Method::moments) return n;
  if (c.dof == 6) {
    *cols = {kVx, kVy, kVz, kWx, kWy, kWz};
    return 6;
  }
  *cols = {kVx, kVy, kVz, kWz, -1, -1};
  return 4;
}

ServoModel make_servo_model(const Intrinsics& camera, const ServoConfig& config, const ImageView& desired) {
  if (config.dof != 0 && config.dof != 4 && config.dof != 6) throw std::invalid_argument("dof must be 4 or 6");
  if (config.dof == 4 && config.features.set == FeatureSet::dof6 && !uses_alignment(config.method))
    throw std::invalid_argument("a 4-DOF task cannot use the 6-DOF features");
  ServoModel m;
  m.config = config;
  if (config.luminance_level_width > 0)
    m.config.luminance.scale = std::max(1, camera.width / config.luminance_level_width);
  FeatureParams fp = config.features;
  fp.z_star = config.z_star;
  fp.a_star = 1.0;  // replaced below by the desired image's m00
  m.moments = make_moment_feature_model(camera, config.weight, fp);
  MomentFeatureData d = make_moment_feature_data(m.moments);
  const Plane p_star = Plane::parallel(config.z_star);
  if (compute_moments(m.moments.moments, d.moments, desired) != MomentStatus::ok)
    throw std::invalid_argument("desired image does not match the camera");
  if (!(d.moments.m[0] > 0)) throw std::invalid_argument("desired image is black: m00 = 0");
  m.moments.features.a_star = d.moments.m[0];
  moment_features(m.moments, d, desired, p_star, &m.s_star, &m.L_star);
  // alpha's branch from now on: the one nearest alpha* (continuous features)
  m.moments.features.alpha_ref = m.s_star[alpha_index(m.moments.features)];
  // L* is the law's way out of an ill-conditioned current L: it must be conditioned itself
  const bool uses_moments = config.method == Method::moments || config.method == Method::hybrid;
  const bool uses_luminance = config.method == Method::luminance || config.method == Method::hybrid;
  if (uses_moments) {
    const double cs = lhat_condition(m.moments.features, m.L_star);
    if (!(cs <= config.control.max_condition))
      throw std::invalid_argument("the desired image's interaction matrix is ill-conditioned (cond " + std::to_string(cs) +
                                  " above control.max_condition): teach another view, or other shift angles");
  }
  if (uses_alignment(config.method))
    m.homography = make_homography_model(camera, config.homography, desired, config.z_star);
  if (config.method == Method::patch) {
    if (config.patch_level < 0 || config.patch_level >= static_cast<int>(m.homography.levels.size()))
      throw std::invalid_argument("patch_level " + std::to_string(config.patch_level) + " is not a homography level (0 to " +
                                  std::to_string(m.homography.levels.size() - 1) +
                                  "): set homography.patch_level within them (0 for a camera at most coarsest_width wide)");
    // s* and L*: the taught image's own sums (G = I, no light change, every sample seen)
    m.patch = make_patch_model(config.z_star, config.patch_level);
    HomographyData self = make_homography_data(m.homography);
    if (prepare_homography_frame(m.homography, self, desired) != MomentStatus::ok)
      throw std::invalid_argument("desired image does not match the camera");
    const double unit[4] = {1, 0, 0, 0};
    const PatchSums ps = patch_sums(m.homography, self, config.patch_level, Eigen::Matrix3d::Identity(), unit);
    if (!ps.ok) throw std::invalid_argument("desired image is black: the patch's m00 = 0");
    m.patch.params.a_star = ps.m[0];
    patch_features(m.patch, ps, p_star, &m.s_star, &m.L_star);
    m.patch.params.alpha_ref = m.s_star[5];
    FeatureParams f;
    if (config.dof == 4) {
      f.set = FeatureSet::dof4;
      patch_rows_4dof(&m.s_star, &m.L_star);
    }
    const double cs = lhat_condition(f, m.L_star);
    if (!(cs <= config.control.max_condition))
      throw std::invalid_argument("the taught patch's interaction matrix is ill-conditioned (cond " + std::to_string(cs) +
                                  " above control.max_condition)");
  }
  if (uses_luminance) m.luminance = make_luminance_model(camera, m.config.luminance, desired, p_star);
  if (uses_luminance && m.config.luminance.scale > 1 && config.luminance_refine > 0) {
    LuminanceParams fine = m.config.luminance;
    fine.scale = 1;
    m.luminance_fine = make_luminance_model(camera, fine, desired, p_star);
  }
  return m;
}

ServoData make_servo_data(const ServoModel& model) {
  ServoData d;
  d.moments = make_moment_feature_data(model.moments);
  if (model.config.method == Method::luminance || model.config.method == Method::hybrid)
    d.luminance = make_luminance_data(model.luminance);
  if (uses_alignment(model.config.method)) d.homography = make_homography_data(model.homography);
  if (model.has_fine_level()) d.luminance_fine = make_luminance_data(model.luminance_fine);
  reset_plane_estimator(&d.plane_est, Plane::parallel(model.config.z_star));
  return d;
}

namespace {
StepStatus status_of(MomentStatus s) {
  return s == MomentStatus::size_mismatch ? StepStatus::size_mismatch : StepStatus::bad_image;
}
// The moment law on r's L and e: v = -gain Lhat^-1 e with the configured Lhat, L* when that is
// damped (the way down), the status set (fallback_desired, damped, non_finite: zero twist).
void moment_law(const ControlParams& control, const FeatureParams& f, const FeatureMatrix& L_star, StepResult* r) {
  FeatureMatrix Lhat;
  lhat_from(control.lhat, r->L, L_star, &Lhat);
  ControlResult cr = control_step(control, f, Lhat, r->e);
  if (cr.damped && control.lhat != LhatMode::desired) {  // the way down: L*
    const ControlResult cs = control_step(control, f, L_star, r->e);
    if (!cs.damped) r->status = StepStatus::fallback_desired;
    cr = cs;
  }
  r->twist = cr.twist;
  r->condition = cr.condition;
  r->saturated = cr.saturated;
  if (!cr.finite) {
    r->status = StepStatus::non_finite;
    r->twist.setZero();
  } else if (cr.damped) {
    r->status = StepStatus::damped;
  }
}

// A bounded run of damped steps, then the final hold with its reason.
void bound_damped_run(const ControlParams& control, int* damped_frames, StepResult* r) {
  *damped_frames = r->status == StepStatus::damped ? *damped_frames + 1 : 0;
  if (*damped_frames > control.max_damped_frames) {
    r->status = StepStatus::ill_conditioned;
    r->twist.setZero();
  }
}

// The alignment of the frame (homography and patch): false, with the status set, when there is
// none to act on; else cMc* decomposed and the estimate (c*t_c / Z*, theta-u) filled.
bool align_step(const ServoModel& model, ServoData& data, const ImageView& image, StepResult* r, Pose* cMcs) {
  const ServoConfig& c = model.config;
  r->plane = r->plane_estimate = Plane::parallel(c.z_star);
  const MomentStatus ms = align_homography(model.homography, data.homography, image, &r->alignment);
  if (ms != MomentStatus::ok) {
    r->status = status_of(ms);
    return false;
  }
  r->ssd = r->alignment.ok ? r->alignment.residual * r->alignment.residual : -1;
  if (!r->alignment.ok) {
    r->status = StepStatus::not_aligned;
    r->error_norm = INFINITY;
    return false;
  }
  *cMcs = decompose_homography(r->alignment.G, c.z_star);
  const Pose csMc = cMcs->inverse();
  r->estimate.head<3>() = csMc.t / c.z_star;
  r->estimate.tail<3>() = theta_u_from_rotation(csMc.R);
  if (!r->estimate.allFinite()) {
    r->status = StepStatus::non_finite;
    r->estimate.setZero();
    data.homography.valid = false;
    return false;
  }
  return true;
}

// Method::homography: align, decompose, the position-based law (servo.hpp).
StepResult homography_step(const ServoModel& model, ServoData& data, const ImageView& image) {
  StepResult r;
  const ServoConfig& c = model.config;
  Pose cMcs;
  if (!align_step(model, data, image, &r, &cMcs)) return r;
  const Pose csMc = cMcs.inverse();
  const Eigen::Vector3d tu = r.estimate.tail<3>();
  r.s = r.estimate;
  r.e = r.s;  // s* = 0
  r.error_norm = r.e.norm();
  // L: d(c*t_c / Z*)/dt = c*R_c v / Z*; d(theta u)/dt = L_tu w
  r.L.setZero();
  r.L.block<3, 3>(0, 0) = csMc.R / c.z_star;
  const double th = tu.norm();
  Eigen::Matrix3d Lw = Eigen::Matrix3d::Identity();
  if (th > 1e-12) {
    const Eigen::Vector3d u = tu / th;
    Eigen::Matrix3d ux;
    ux << 0, -u.z(), u.y(), u.z(), 0, -u.x(), -u.y(), u.x(), 0;
    const double sinc = std::sin(th) / th, sinc2 = std::sin(th / 2) / (th / 2);
    Lw += -0.5 * th * ux + (1.0 - sinc / (sinc2 * sinc2)) * ux * ux;
  }
  r.L.block<3, 3>(3, 3) = Lw;
  r.condition = 1.0;  // the law inverts no matrix (R is orthonormal, L_tu u = u)
  if (c.dof == 4) {
    // The optical axis keeps its direction: a tilt cannot be commanded, and a lateral
    // shift and the tilt that hides it are told apart only weakly (docs/method.md), so
    // the split of G into R and t is not used. The law brings back the plane's point
    // seen at the taught image centre, X = cMc* (0, 0, Z*) = Z* G e3 / lambda, to
    // (0, 0, Z*), and turns about the axis by the angle phi of R about z.
    const Eigen::Vector3d t4 = cMcs.t + c.z_star * (cMcs.R.col(2) - Eigen::Vector3d::UnitZ());
    const double phi = std::atan2(cMcs.R(1, 0) - cMcs.R(0, 1), cMcs.R(0, 0) + cMcs.R(1, 1));
    r.s.setZero();
    r.s.head<3>() = -t4 / c.z_star;
    r.s[5] = -phi;
    r.e = r.s;
    r.error_norm = r.e.norm();
    // the point moves as dX/dt = -v - w x X: v = gain t4 - w x X makes X - (0, 0, Z*) decay
    // as exp(-gain t) on a straight line while the camera turns
    r.twist.setZero();
    r.twist[kWz] = c.control.gain * phi;
    const Eigen::Vector3d X = t4 + c.z_star * Eigen::Vector3d::UnitZ();
    r.twist.head<3>() = c.control.gain * t4 - r.twist.tail<3>().cross(X);
  } else {
    r.twist.head<3>() = -c.control.gain * (csMc.R.transpose() * csMc.t);
    r.twist.tail<3>() = -c.control.gain * tu;
  }
  r.saturated = saturate(&r.twist, c.control.max_linear, c.control.max_angular);
  if (!r.twist.allFinite()) {
    r.twist.setZero();
    r.status = StepStatus::non_finite;
  }
  return r;
}


// The turn about the optical axis of an alignment G (taught to current): the angle of the polar
// rotation of its upper 2 x 2, the image's rotation in the normalized coordinates alpha is in.
double alignment_turn(const Eigen::Matrix3d& G) { return std::atan2(G(1, 0) - G(0, 1), G(0, 0) + G(1, 1)); }

// Method::patch: align, the taught patch's moments in the frame, the moment law (servo.hpp).
StepResult patch_step(const ServoModel& model, ServoData& data, const ImageView& image) {
  StepResult r;
  const ServoConfig& c = model.config;
  Pose cMcs;
  if (!align_step(model, data, image, &r, &cMcs)) return r;
  r.plane = r.plane_estimate = plane_of(cMcs, c.z_star);
  r.patch = patch_sums(model.homography, data.homography, model.patch.level, r.alignment.G, r.alignment.photo,
                       r.alignment.cut);
  if (!r.patch.ok) {  // part of the patch behind the camera, or no light in it
    r.status = StepStatus::not_aligned;
    r.error_norm = INFINITY;
    data.homography.valid = false;
    return r;
  }
  patch_features(model.patch, r.patch, r.plane, &r.s, &r.L);
  // six features, alpha last; the 4-DOF task (vx vy vz wz) on xn, yn, an, alpha
  FeatureParams f;
  if (c.dof == 4) {
    f.set = FeatureSet::dof4;
    patch_rows_4dof(&r.s, &r.L);  // s* and L* are in these rows already
  }
  const FeatureMatrix& L_star = model.L_star;
  feature_error(f, r.s, model.s_star, &r.e);
  // alpha is an orientation modulo a half turn and its error is wrapped to +-90 deg: a view
  // turned farther reads the other way, and the law turned the camera to the half turn, where
  // every feature is at its target again (the thesis's 3.4.1 large motions: 2 of 4 runs on the
  // astronaut ended 179.9 deg off). The alignment's own turn about the optical axis (G's polar
  // rotation) picks the branch: the error is the moments' within a quarter turn of it.
  const int ia = alpha_index(f);
  if (std::isfinite(r.e[ia])) r.e[ia] += M_PI * std::round((alignment_turn(r.alignment.G) - r.e[ia]) / M_PI);
  r.error_norm = r.e.norm();
  if (!r.e.allFinite()) {
    r.status = StepStatus::non_finite;
    r.e.setZero();
    return r;
  }
  moment_law(c.control, f, L_star, &r);
  bound_damped_run(c.control, &data.damped_frames, &r);
  return r;
}

}  // namespace

StepResult servo_step(const ServoModel& model, ServoData& data, const ImageView& image, const Plane* plane) {
  if (uses_alignment(model.config.method)) {
    StepResult r = model.config.method == Method::patch ? patch_step(model, data, image) : homography_step(model, data, image);
    data.plane_est.twist_prev = r.twist;
    return r;
  }
  StepResult r;
  const ServoConfig& c = model.config;
  const Plane prior = Plane::parallel(c.z_star);
  Plane pl = plane ? *plane : prior;
  // Moment features run for every method: they drive moments and hybrid, and report
  // ||s - s*|| for luminance too (0.13 ms at 640x480).
  if (c.plane_estimator.enabled) {
    PlaneBasis basis;
    const MomentStatus ms = moment_features_basis(model.moments, data.moments, image, &r.s, &basis);
    if (ms != MomentStatus::ok) {
      data.plane_est.have_prev = false;
      r.status = status_of(ms);
      return r;
    }
    r.plane_estimate = update_plane_estimator(c.plane_estimator, model.moments.features, prior, r.s, basis, data.dt,
                                              &data.plane_est);
    if (!plane) pl = r.plane_estimate;
    r.L = interaction_at(basis, pl);
  } else {
    r.plane_estimate = prior;
    const MomentStatus ms = moment_features(model.moments, data.moments, image, pl, &r.s, &r.L);
    if (ms != MomentStatus::ok) {
      r.status = status_of(ms);
      return r;
    }
  }
  r.plane = pl;
  feature_error(model.moments.features, r.s, model.s_star, &r.e);
  r.error_norm = r.e.norm();
  if (!std::isfinite(r.error_norm)) {  // black image (m00 = 0) or worse
    r.status = StepStatus::non_finite;
    r.e.setZero();
    data.plane_est.have_prev = false;
    return r;
  }

  ServoMode mode = ServoMode::moments;
  if (c.method == Method::luminance) mode = ServoMode::luminance;
  if (c.method == Method::hybrid) {
    if (data.mode == ServoMode::moments && r.error_norm < c.hybrid.to_luminance) data.mode = ServoMode::luminance;
    else if (data.mode == ServoMode::luminance && r.error_norm > c.hybrid.to_moments) data.mode = ServoMode::moments;
    mode = data.mode;
  }

  if (mode == ServoMode::moments) {
    moment_law(c.control, model.moments.features, model.L_star, &r);
  } else {
    LuminanceResult lr;
    const bool fine = data.level == 1 && model.has_fine_level();
    const LuminanceModel& lm = fine ? model.luminance_fine : model.luminance;
    const MomentStatus ls = luminance_terms(lm, fine ? data.luminance_fine : data.luminance, image, pl, &lr);
    r.level = fine ? 1 : 0;
    if (ls != MomentStatus::ok) {
      r.status = status_of(ls);
      return r;
    }
    r.ssd = lr.ssd;
    if (c.method == Method::hybrid) {
      if (data.ssd_at_switch <= 0) data.ssd_at_switch = lr.ssd;
      if (lr.ssd > c.hybrid.ssd_growth * data.ssd_at_switch && lr.ssd > 1e-12) {
        data.mode = ServoMode::moments;  // luminance diverging: back to moments next frame
        data.ssd_at_switch = 0;
      }
    }
    std::array<int, 6> cols;
    const int n = task_columns(c, &cols);  // the task's DOF (4: vx, vy, vz, wz)
    r.twist = luminance_twist(lm, lr, c.luminance_gain, cols, n, &r.condition, c.control.max_condition);
    if (!fine && model.has_fine_level() && r.twist.norm() < c.luminance_refine * c.luminance_gain) {
      data.level = 1;  // the coarse level has settled: full resolution from the next frame
      data.ssd_at_switch = 0;
    }
    r.saturated = saturate(&r.twist, c.control.max_linear, c.control.max_angular);
    if (!r.twist.allFinite()) {
      r.twist.setZero();
      r.status = StepStatus::non_finite;
    } else if (!(r.condition <= c.control.max_condition)) {
      r.status = StepStatus::damped;
      if (c.method == Method::hybrid) data.mode = ServoMode::moments;  // the moments' turn next frame
    }
  }
  bound_damped_run(c.control, &data.damped_frames, &r);
  if (data.mode == ServoMode::moments) {
    data.ssd_at_switch = 0;
    if (c.method == Method::hybrid) data.level = 0;  // a new luminance phase starts coarse
  }
  data.plane_est.twist_prev = r.twist;  // what the next frame's change answers (the caller
                                        // overwrites it when it publishes something else)
  r.mode = mode;
  return r;
}

}  // namespace phomo
