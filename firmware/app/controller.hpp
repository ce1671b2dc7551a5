// The controller's per-frame logic, free of LCM and clocks (times are passed in), so the
// live process, replay and tests run the same code: validate and convert the image,
// servo_step, faults and holds, deadline bookkeeping, convergence, and the twist and
// status messages (preallocated, filled in place).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "acquirer.hpp"
#include "bot_core/image_t.hpp"
#include "config.hpp"
#include "remap.hpp"
#include "phomo/status_t.hpp"
#include "phomo/twist_t.hpp"
#include "servo.hpp"

namespace phomo {

class Controller {
 public:
  // desired: the taught image (any pixel type, already undistorted); throws on an invalid
  // setup. undistort (from undistort_model of a distorted camera): every frame is remapped
  // to the pinhole image before anything else looks at it.
  // acquisition (kind homography): where the search for the taught image runs (acquirer.hpp):
  // beside the frame path on a worker (the live process) or inline (replay, tests); either
  // way the frames meanwhile are answered with a zero twist and MODE_ACQUIRING.
  Controller(const ControllerConfig& config, const Intrinsics& camera, const ImageView& desired,
             const RemapModel& undistort = {}, Acquirer::Run acquisition = Acquirer::Run::inline_search);
  // not copied or moved: the acquisition worker refers to the model
  Controller(const Controller&) = delete;
  Controller& operator=(const Controller&) = delete;

  // A decoded image message that arrived at arrival_us (monotonic clock).
  void on_image(const bot_core::image_t& msg, std::int64_t arrival_us, std::int64_t decoded_us);
  // A message on the image channel that did not decode.
  void on_decode_error(std::int64_t arrival_us);
  // No image for longer than the watchdog.
  void on_watchdog(std::int64_t now_us);
  // Shutting down: the last zero twist.
  void on_shutdown(std::int64_t now_us);
  // The instance id stamped on every twist (the process draws a random one; replay and
  // tests may set their own). Never 0.
  void set_instance(std::int64_t id) { twist.instance = flange_twist.instance = id != 0 ? id : 1; }
  // Just before the twist of the frame that arrived at arrival_us goes out at now_us: a
  // moving twist whose frame has grown older than timing.max_age_ms meanwhile (the process
  // was stopped or starved after the frame's checks) becomes a zero twist with
  // FAULT_OLD_FRAME. Returns true when it did.
  bool expire_if_old(std::int64_t arrival_us, std::int64_t now_us);
  // After the twist of the current frame went out: deadline bookkeeping.
  void published(std::int64_t arrival_us, std::int64_t publish_us);
  // A twist on this controller's own output channel: from another instance, it is a
  // foreign publisher, and every frame is answered with a zero twist and
  // FAULT_FOREIGN_PUBLISHER until none has been seen for kForeignQuietUs.
  void on_output_twist(const phomo::twist_t& t, std::int64_t now_us);
  std::int64_t instance() const { return twist.instance; }
  std::int64_t foreign_twists = 0;

  phomo::twist_t twist{};    // value-initialized: the generated types have no constructors
  phomo::status_t status{};
  phomo::twist_t flange_twist{};  // with robot.hand_eye: the same command for the flange
  const ServoModel& model() const { return model_; }
  // kinds that align: the taught view's self-match, run at construction (homography.hpp); when it
  // makes the goal ambiguous, CONVERGED is never claimed (FAULT_AMBIGUOUS_GOAL at such a rest)
  const HomographyResult& self_match() const { return self_match_; }
  const ControllerConfig& config() const { return config_; }
  std::int64_t allocations = 0;  // set by the process (counted in its per-frame path)
  // false after a frame that gets no twist (stale: FAULT_STALE_FRAME); status is still due
  bool twist_due = true;
  static constexpr std::int64_t kStreamRestartUs = 1000000;
  static constexpr std::int64_t kForeignQuietUs = 1000000;
  // Frames the process skipped because a newer one was waiting (it serves the newest).
  void dropped(std::int64_t n) { status.frames_dropped += n; }
  // kind homography: a search for the taught image is under way (its frames get MODE_ACQUIRING)
  bool acquiring() const { return acquirer_ && !acquirer_->idle(); }
  // replay (inline acquisition): the live run answered the next frame while still searching
  void acquisition_hint(bool still_searching) {
    if (acquirer_) acquirer_->still_searching_hint(still_searching);
  }
  // replay: the live run held this frame for a run of deadline misses (its twist says
  // FAULT_DEADLINE): hold it too, whatever this machine's timing; false: it was on time
  void deadline_hint(bool held) { status.misses_in_row = held ? config_.max_misses : 0; }
  // tests: hold the worker's searches until opened again (acquirer.hpp)
  void acquisition_gate(bool open) {
    if (acquirer_) acquirer_->gate(open);
  }

 private:
  void hold(std::int32_t code);  // the status and state of a fault's hold (no twist filled)
  void fault(std::int32_t code, std::int64_t now_us, std::int64_t image_utime, std::int64_t seq);
  void fill_twist(const Vector6d& v, std::int32_t code, std::int64_t now_us, std::int64_t image_utime, std::int64_t seq);
  // kind homography without a trusted alignment: the search beside the frame path. true when
  // this frame is to be tracked from what a search found; false when it was answered here
  // (MODE_ACQUIRING, or FAULT_NOT_ALIGNED when a search found nothing and starts again on it).
  bool acquired(const ImageView& view, std::int64_t now_us, std::int64_t image_utime, std::int64_t seq);
  void answer_acquiring(std::int64_t now_us, std::int64_t image_utime, std::int64_t seq);

  ControllerConfig config_;
  Intrinsics camera_;
  ServoModel model_;
  ServoData data_;
  std::vector<std::uint8_t> gray8_;    // converted colour images
  std::vector<std::uint16_t> gray16_;  // byte-swapped big-endian 16-bit images
  RemapModel undistort_;               // empty: the camera has no distortion
  RemapData undistorted_;
  ConvergenceJudge judge_;  // CONVERGED over the last frames (config.hpp)
  HomographyResult self_match_;
  bool converged_ = false;
  std::int64_t last_step_utime_ = 0;  // the image time of the last frame servo_step ran on
  std::int64_t last_frame_utime_ = 0;  // the image time of the last valid frame
  std::int64_t next_seq_ = 0;
  Pose eMc_;                   // robot.hand_eye
  double frame_dt_ = 1.0 / 30; // the camera's frame time for the acceleration limit (measured)
  std::int64_t last_foreign_us_ = -1;  // when a foreign twist was last seen (-1: never)
  // One camera: the source served, when it was last heard, when another was last heard
  bool source_locked_ = false;
  std::int64_t last_own_us_ = 0, last_foreign_image_us_ = -1;
  // Fresh frames: the least delay (arrival - image utime, us) seen, when, and this frame's excess
  bool have_latency_ = false;
  double min_latency_ = 0, excess_us_ = 0;
  std::int64_t min_latency_at_ = 0;
  // last: destroyed first, its worker joined while the model it searches with still exists
  std::unique_ptr<Acquirer> acquirer_;
};

// Checks an encoded bot_core.image_t before it is decoded: the generated decoder resizes
// its buffers to the sizes the message states, so a corrupt or hostile size field would
// make it allocate up to 2 GB. Accepts only a known fingerprint, a data size that fits in
// the message and does not exceed max_data bytes, and a metadata count that fits too.
// *nmetadata (when given) receives the message's metadata count.
bool image_message_plausible(const std::uint8_t* buf, int len, std::int64_t max_data, std::int32_t* nmetadata = nullptr);
// The plausibility check, then the generated decoder (any exception it throws is a
// failure too): true when msg holds the decoded image. The generated decoder resizes the
// metadata list to the message's count, freeing entries and constructing new ones when
// the count changes from frame to frame; with `spare` (capacity reserved by the caller)
// entries are parked there and brought back instead, so a changing count allocates
// nothing once each entry's buffers have grown to the largest key and value seen.
bool decode_image_message(const std::uint8_t* buf, int len, std::int64_t max_data, bot_core::image_t* msg,
                          std::vector<bot_core::image_metadata_t>* spare = nullptr);

// The layout of an image message judged on its own fields: bytes per pixel of a known
// format, positive sizes, a row stride and a data size that hold width x height pixels.
// 0 when they do not (*fault says why: pixel_format, size or layout); nothing is allocated.
int image_layout(const bot_core::image_t& msg, std::int32_t* fault);
// A flat, black or saturated image (FAULT_EXPOSURE) or noise (FAULT_NO_STRUCTURE), judged
// on a fixed 1-in-8 grid: nothing to servo or teach on. 0 (FAULT_NONE) when fine.
std::int32_t exposure_fault(const ImageView& v);

// Validates an image message against the camera and views it as gray (converting colour
// and big-endian 16-bit into the given buffers). false: *fault says why.
bool image_view_of(const bot_core::image_t& msg, const Intrinsics& camera, std::vector<std::uint8_t>& gray8,
                   std::vector<std::uint16_t>& gray16, ImageView* view, std::int32_t* fault);

// The twist_t status code of a fault: 100 + status_t::FAULT_*; 1 converged; 0 ok.
constexpr std::int32_t kTwistConverged = 1;
constexpr std::int32_t kTwistDegraded = 2;  // moving on a fallback law; status.fault says which
constexpr std::int32_t twist_fault(std::int32_t fault) { return 100 + fault; }
const char* fault_name(std::int32_t fault);

}  // namespace phomo
