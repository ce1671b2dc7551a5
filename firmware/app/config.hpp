// phomo-ctl's configuration: YAML read with cv::FileStorage (the "%YAML:1.0" line that
// OpenCV wants is added when a file lacks it). Every key is checked: unknown keys, wrong
// types, out-of-range values and missing files are errors naming the key, raised before
// anything moves. An embedded default matches the simulator's default scene.
#pragma once

#include <cstdint>

#include <array>
#include <string>

#include "camera.hpp"
#include "servo.hpp"

namespace phomo {

struct ControllerConfig {
  std::string source = "<default>";
  std::string text;          // the file's text as read ("" for the embedded default)
  bool zstar_given = false;  // the file set control.zstar (the goal depth; else the default's 1.2 m)
  std::string camera_file;   // "" : the taught directory's camera.yml
  std::string desired_dir;   // taught directory: desired.png (+ camera.yml)
  ServoConfig servo;
  double border = 1e-2;      // weight on the image border, picks a when a = 0
  bool auto_shift = false;   // shift angles from phomo-tune's conditioning criterion
  // converged: the active mode's error below these for `converged_frames` frames
  double converged_error = 1e-6, converged_ssd = 0.05;
  // homography: the estimated displacement from the goal (camera centre, rotation angle)
  double converged_pose_m = 2e-5, converged_pose_deg = 0.002;
  int converged_frames = 10;
  double deadline_ms = 25.0, watchdog_ms = 200.0;
  // A frame that arrives more than this later than the stream's frames do (its delay, arrival
  // against its own stamp, over the least delay seen) is old: refused with a zero twist.
  double max_age_ms = 100.0;
  // The camera served: its id (image metadata "source", as phomo-camera and phomo-sim print it);
  // 0: the first one heard (again after it was silent for a second).
  std::uint64_t image_source = 0;
  int max_misses = 3;        // deadline misses in a row before holding
  std::string lcm_url = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304";
  std::string image_channel = "PHOMO_IMAGE", twist_channel = "PHOMO_TWIST", status_channel = "PHOMO_STATUS";
  bool mlockall = true;
  int rt_priority = 0;       // SCHED_FIFO priority, 0: normal scheduling
  int cpu = -1;              // pin to this CPU, -1: any
  int teach_frames = 10;
  // Acceleration limits on the published twist (m/s^2, rad/s^2; always applied): each frame's
  // change from the last twist is scaled down whole. A fault's zero twist is not limited
  // (a safe stop is the driver's deceleration profile).
  double max_linear_accel = 2.0, max_angular_accel = 5.0;  // m/s^2, rad/s^2: always applied
  // The flange twist for a driver that commands its end effector: with robot.hand_eye
  // (eMc, the camera in the flange frame: tx ty tz, theta-u) and lcm.flange_twist set, each
  // twist is also published on that channel mapped to the flange (frame_id "flange").
  bool has_hand_eye = false;
  std::array<double, 6> hand_eye{};
  std::string flange_twist_channel;
};

// path empty: the embedded default. Throws std::runtime_error("FILE: key: problem").
ControllerConfig load_config(const std::string& path);
const char* default_config_yaml();

// The goal depth recorded with a taught image: DIR/goal.yml ("zstar: M", written by --teach).
// The camera's distance to the target plane at the taught pose is the one number no image
// gives; a wrong one scales the default's approach (twice the depth, twice the speed).
constexpr const char* kGoalFile = "goal.yml";
std::string goal_file_text(double z_star);
// c.servo.z_star from c.desired_dir's goal.yml. Throws (with the reason and what to do) when
// the directory has none and the configuration does not set control.zstar, or when the two
// disagree. A directory without goal.yml (taught before it existed, or by hand) is served on
// the configuration's depth.
void apply_goal_depth(ControllerConfig& c);
// The settings that decide the law and the safety (method, features, weight, gains,
// limits, hybrid thresholds, timing, channels) as one JSON object: what a report or a
// monitor shows of a run's configuration.
std::string settings_json(const ControllerConfig& c);

// Whether one step's error is below the configured convergence thresholds (CONVERGED once
// this holds for converged_frames frames in a row; a frame that is not a servo step, a
// fault or a refused alignment, breaks the run): the controller's rule, also what studies
// use to count the runs that would report CONVERGED.
//   luminance: the SSD at full resolution; moments: ||s - s*||.
//   homography: the estimated displacement (|c*t_c| and its angle), on a verified alignment
//   whose views match (HomographyResult::matched: the residual is what noise leaves).
bool step_within_convergence(const ControllerConfig& c, const ServoModel& model, const StepResult& r);
// homography: the estimate puts the camera at the goal (within kMismatchZone times the
// convergence thresholds) on a verified alignment whose views do not match: the alignment
// is wrong (a periodic target a period off) or the scene changed. The controller holds
// (FAULT_GOAL_MISMATCH) rather than servo on it; studies count it. False for other kinds.
constexpr double kMismatchZone = 10.0;
bool step_goal_mismatch(const ControllerConfig& c, const ServoModel& model, const StepResult& r);

// CONVERGED over a run of frames, the controller's rule and the studies' count of it: once
// converged_frames servo steps in a row are within the thresholds (step_within_convergence).
// For kind homography a frame qualifies within kConvergedZone times the thresholds, on a
// verified alignment whose views match, and the mean estimate over the run's last
// converged_frames frames must be within the thresholds themselves: the estimate of a camera
// at rest jitters with the images' noise (sigma 1 on gravel: 10-43 um a frame about a true
// 3-6 um) and 10 frames each under 20 um were never seen; their mean is the pose to judge.
// Allocation-free (a fixed ring of kMaxConvergedFrames).
constexpr double kConvergedZone = 5.0;
constexpr int kMaxConvergedFrames = 100;
class ConvergenceJudge {
 public:
  // one servo step; true when CONVERGED holds after it
  // (never, when the goal is ambiguous: HomographyModel::ambiguous; ambiguous_rest() then tells
  // that the rule would have held)
  bool update(const ControllerConfig& c, const ServoModel& model, const StepResult& r);
  void reset() { n_ = head_ = 0; }  // a frame that is not a servo step (a fault, a refused frame)
  bool ambiguous_rest() const { return ambiguous_rest_; }

 private:
  Vector6d s_[kMaxConvergedFrames];
  int n_ = 0, head_ = 0;
  bool ambiguous_rest_ = false;
};

}  // namespace phomo
