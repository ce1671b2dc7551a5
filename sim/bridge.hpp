// The simulator's LCM bridge: publishes PHOMO_IMAGE (bot_core.image_t, GRAY) and
// PHOMO_POSE (ground truth), receives PHOMO_TWIST.
#pragma once

#include <lcm/lcm-cpp.hpp>
#include <chrono>
#include <optional>
#include <string>

#include "bot_core/image_t.hpp"
#include "phomo/pose_t.hpp"
#include "phomo/twist_t.hpp"
#include "pose.hpp"

namespace phomo::sim {

constexpr const char* kDefaultLcmUrl = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304";

struct Channels {
  std::string image = "PHOMO_IMAGE", twist = "PHOMO_TWIST", pose = "PHOMO_POSE";
};

class Bridge {
 public:
  Bridge(const std::string& url, const Channels& channels, int width, int height);
  // virtual_clock: utime is simulated time (lockstep), not a clock's
  void publish(const unsigned char* gray, int stride, std::int64_t utime, std::int64_t seq, const Pose& cMo,
               const Vector6d& applied, const Pose& desired, bool virtual_clock = false);
  // Waits up to timeout_s for a twist answering image_utime (others are counted and dropped).
  std::optional<Vector6d> wait_twist(std::int64_t image_utime, double timeout_s);
  // status field of the last twist returned by wait_twist (1: the controller converged)
  std::int32_t last_status() const { return last_status_; }
  // Handles whatever arrives within timeout_ms; the newest twist is kept.
  void poll(int timeout_ms);
  const std::optional<phomo::twist_t>& latest() const { return latest_; }
  // The newest twist received since the last take(), if any (then forgotten).
  std::optional<phomo::twist_t> take() {
    std::optional<phomo::twist_t> t;
    t.swap(latest_);
    return t;
  }
  long stale_twists() const { return stale_; }
  // One controller drives the plant: twists from another instance are ignored and counted;
  // after 1 s without a twist from the current one, a new instance takes over (counted).
  long foreign_twists() const { return foreign_; }
  long instance_changes() const { return instance_changes_; }
  std::uint64_t source() const { return source_; }

 private:
  void on_twist(const lcm::ReceiveBuffer*, const std::string&, const phomo::twist_t* msg);
  lcm::LCM lcm_;
  Channels ch_;
  bot_core::image_t image_;  // preallocated message
  std::uint64_t source_ = 0;  // this simulator's image source id (image_stamp.hpp)
  std::optional<phomo::twist_t> latest_;
  long stale_ = 0, foreign_ = 0, instance_changes_ = 0;
  std::int64_t instance_ = 0;
  std::chrono::steady_clock::time_point last_from_instance_{};
  std::int32_t last_status_ = 0;
};

}  // namespace phomo::sim
