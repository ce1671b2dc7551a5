#include "bridge.hpp"

#include "image_stamp.hpp"

#include <chrono>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace phomo::sim {

Bridge::Bridge(const std::string& url, const Channels& channels, int width, int height)
    : lcm_(url), ch_(channels), source_(random_source_id()) {
  if (!lcm_.good()) throw std::runtime_error("LCM: cannot open " + url);
  lcm_.subscribe(ch_.twist, &Bridge::on_twist, this);
  image_.width = width;
  image_.height = height;
  image_.row_stride = width;
  image_.pixelformat = bot_core::image_t::PIXEL_FORMAT_GRAY;
  image_.size = width * height;
  image_.data.resize(image_.size);
  stamp_image(&image_, source_, 0);
}

void Bridge::publish(const unsigned char* gray, int stride, std::int64_t utime, std::int64_t seq, const Pose& cMo,
                     const Vector6d& applied, const Pose& desired, bool virtual_clock) {
  image_.utime = utime;
  for (int v = 0; v < image_.height; ++v)
    std::memcpy(image_.data.data() + static_cast<std::size_t>(v) * image_.width, gray + static_cast<std::size_t>(v) * stride,
                image_.width);
  stamp_image(&image_, source_, seq, virtual_clock);
  phomo::pose_t p;
  p.utime = utime;
  p.seq = seq;
  const Vector6d v = vector_from_pose(cMo), d = vector_from_pose(desired);
  for (int i = 0; i < 3; ++i) {
    p.cMo_t[i] = v[i];
    p.cMo_tu[i] = v[3 + i];
    p.desired_cMo_t[i] = d[i];
    p.desired_cMo_tu[i] = d[3 + i];
  }
  for (int i = 0; i < 6; ++i) p.twist[i] = applied[i];
  lcm_.publish(ch_.pose, &p);  // ground truth first: a twist can never precede it
  lcm_.publish(ch_.image, &image_);
}

void Bridge::on_twist(const lcm::ReceiveBuffer*, const std::string&, const phomo::twist_t* msg) {
  const auto now = std::chrono::steady_clock::now();
  if (instance_ != 0 && msg->instance != instance_) {
    if (now - last_from_instance_ < std::chrono::seconds(1)) {
      if (foreign_++ == 0)
        std::fprintf(stderr, "phomo-sim: twists from a second controller (instance %016llx) ignored: the plant follows "
                             "instance %016llx\n",
                     static_cast<unsigned long long>(msg->instance), static_cast<unsigned long long>(instance_));
      return;
    }
    ++instance_changes_;
    std::fprintf(stderr, "phomo-sim: the controller changed: instance %016llx after %016llx\n",
                 static_cast<unsigned long long>(msg->instance), static_cast<unsigned long long>(instance_));
  }
  instance_ = msg->instance;
  last_from_instance_ = now;
  latest_ = *msg;
}

void Bridge::poll(int timeout_ms) {
  while (lcm_.handleTimeout(timeout_ms) > 0) timeout_ms = 0;
}

std::optional<Vector6d> Bridge::wait_twist(std::int64_t image_utime, double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  for (;;) {
    if (latest_ && latest_->image_utime == image_utime) {
      Vector6d v;
      for (int i = 0; i < 3; ++i) {
        v[i] = latest_->linear[i];
        v[3 + i] = latest_->angular[i];
      }
      last_status_ = latest_->status;
      latest_.reset();
      return v;
    }
    if (latest_) {  // an answer to another frame: late or foreign
      ++stale_;
      latest_.reset();
    }
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()).count();
    if (left <= 0) return std::nullopt;
    lcm_.handleTimeout(static_cast<int>(std::min<long long>(left, 100)));
  }
}

}  // namespace phomo::sim
