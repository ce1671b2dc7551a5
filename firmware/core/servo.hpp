// One controller step for every method: (model, data, image[, plane]) -> twist + status.
// The model holds everything static (moment/feature/luminance models, the desired
// features s*, L* and image, gains); the data every per-frame buffer. servo_step()
// allocates nothing, reads no clock and logs nothing.
#pragma once

#include "control.hpp"
#include "homography.hpp"
#include "luminance.hpp"
#include "moment_features.hpp"
#include "patch.hpp"

namespace phomo {

enum class Method { moments = 0, luminance = 1, hybrid = 2, homography = 3, patch = 4 };
// The methods that align the taught image by the plane's homography every frame (their
// acquisition, verification and verdicts are the alignment's).
inline bool uses_alignment(Method m) { return m == Method::homography || m == Method::patch; }
const char* method_name(Method m);
bool parse_method(const std::string& s, Method* out);

// Hybrid (thesis 5.2): servo on moments, hand over to luminance when the moment error
// norm falls below `to_luminance`, and back when it rises above `to_moments` (hysteresis:
// to_moments > to_luminance) or when the luminance SSD grows past `ssd_growth` times the
// SSD at the hand-over.
struct HybridParams {
  double to_luminance = 1e-3;
  double to_moments = 5e-3;
  double ssd_growth = 4.0;
};

struct ServoConfig {
  Method method = Method::moments;
  Weight weight;
  FeatureParams features;   // a_star is filled from the desired image
  ControlParams control;
  LuminanceParams luminance;
  double luminance_gain = 1.0;  // lambda of the luminance law (hybrid and luminance)
  // Coarse to fine: a luminance level coarser than the image (luminance.scale > 1) hands
  // over to full resolution once its Gauss-Newton step |v| / gain (m and rad together)
  // falls below this; 0: the coarse level to the end.
  double luminance_refine = 2e-3;
  // > 0: the luminance level as a width in pixels (scale = image width / this, at least 1),
  // so that one configuration means the same blur at every resolution; 0: luminance.scale.
  int luminance_level_width = 0;
  HybridParams hybrid;
  double z_star = 1.0;      // depth of the desired pose (parallel plane) for L* and Zhat
  // The DOF the task drives: 6, or 4 (vx, vy, vz, wz: the optical axis keeps its
  // direction); 0: those of the feature set. A 6-DOF task with 4-DOF features is
  // partitioned: the moments drive vx, vy, vz, wz (the tilt is taken up by translation),
  // the luminance phase of the hybrid all six.
  int dof = 0;
  // The plane of the current L: estimated online from the features' motion under the
  // commanded twist (plane_estimate.hpp) instead of the parallel plane at Z*.
  PlaneEstimatorParams plane_estimator;
  // Method::homography: the taught image aligned to the current one by the plane's
  // homography (homography.hpp), decomposed into the displacement cMc*, and the
  // position-based law on s = (c*t_c / Z*, theta-u of c*R_c), s* = 0:
  //   v = -gain c*R_c^T c*t_c,  w = -gain theta-u(c*R_c)
  // (the camera centre on the straight line to the goal, the rotation decreasing about a
  // fixed axis, both exponentially), control.max_linear / max_angular applied.
  HomographyParams homography;
  // Method::patch: the photometric moments of the taught patch carried into the frame by that
  // alignment (patch.hpp), s = (xn, yn, an, tx, ty, alpha), their exact L for the alignment's
  // plane, and the moment law v = -gain Lhat^-1 (s - s*) over six DOF (control.lhat). The
  // homography level the sums are taken on (0: the finest used).
  int patch_level = 0;
};

// Twist columns of the task (see ServoConfig::dof).
int task_columns(const ServoConfig& c, std::array<int, 6>* cols);

struct ServoModel {
  ServoConfig config;
  MomentFeatureModel moments;
  LuminanceModel luminance;
  LuminanceModel luminance_fine;  // full resolution, when the luminance level is coarser
  HomographyModel homography;     // Method::homography and Method::patch
  PatchModel patch;               // Method::patch
  bool has_fine_level() const { return !luminance_fine.desired.empty(); }
  FeatureVector s_star = FeatureVector::Zero();
  FeatureMatrix L_star = FeatureMatrix::Zero();
};

enum class ServoMode { moments = 0, luminance = 1 };

struct ServoData {
  MomentFeatureData moments;
  LuminanceData luminance;
  LuminanceData luminance_fine;
  int level = 0;                        // luminance: 0 the configured level, 1 full resolution
  ServoMode mode = ServoMode::moments;  // hybrid state
  double ssd_at_switch = 0;
  int damped_frames = 0;  // damped steps in a row
  PlaneEstimator plane_est;
  HomographyData homography;
  // Seconds since the previous frame, set by the caller before each step (the core reads
  // no clock); 0: the plane estimate is not updated this frame.
  double dt = 0;
};

// What the law did this frame. Ill-conditioning has a defined way down, never a dead end:
//   ok               the configured Lhat (or the luminance H) solved as is
//   fallback_desired cond(Lhat) above max_condition: L* (conditioned at teach time) solved
//                    instead, the twist applied (current and mean L only)
//   damped           no conditioned matrix: damped least squares (gain of every direction
//                    bounded), the twist applied, for at most max_damped_frames in a row
//   ill_conditioned  damped for longer than that: the final hold (zero twist) until a
//                    conditioned frame; the hybrid also hands back to moments
// The other statuses are bad input: the twist is zero.
//   not_aligned      (homography) the taught image was not found in this frame (overlap or
//                    residual out of bounds): zero twist, the next frame searches afresh
enum class StepStatus { ok = 0, bad_image, size_mismatch, non_finite, ill_conditioned, fallback_desired, damped, not_aligned };
const char* step_status_name(StepStatus s);

struct StepResult {
  Vector6d twist = Vector6d::Zero();
  StepStatus status = StepStatus::ok;
  ServoMode mode = ServoMode::moments;
  int level = 0;           // the luminance level that ran (0: configured, 1: full resolution)
  FeatureVector s = FeatureVector::Zero();
  FeatureVector e = FeatureVector::Zero();
  FeatureMatrix L = FeatureMatrix::Zero();
  double error_norm = 0;   // ||s - s*||
  double condition = 0;    // of the matrix solved this step
  double ssd = -1;         // luminance SSD (0-255 scale) when the luminance ran, else -1
  bool saturated = false;
  Plane plane;             // the plane the current L used (given, estimated, or Z*)
  Plane plane_estimate;    // the online estimate (the prior when the estimator is off)
  HomographyResult alignment;  // Method::homography and Method::patch
  // The alignment's estimate of the displacement (c*t_c / Z*, theta-u of c*R_c), the verdict's
  // check when the law drives other features (Method::patch); zero otherwise.
  Vector6d estimate = Vector6d::Zero();
  PatchSums patch;             // Method::patch: the sums the features came from
};

// Builds every static part, including s*, L* and a* from the desired image at Z*.
ServoModel make_servo_model(const Intrinsics& camera, const ServoConfig& config, const ImageView& desired);
ServoData make_servo_data(const ServoModel& model);

// One step. `plane` is the depth model for the current L (the true plane in simulation,
// for validation); nullptr uses the online estimate when config.plane_estimator.enabled,
// else the parallel plane at Z*.
StepResult servo_step(const ServoModel& model, ServoData& data, const ImageView& image, const Plane* plane);

}  // namespace phomo
