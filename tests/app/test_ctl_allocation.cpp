// The controller's whole per-frame path (decode, validate, servo_step with the shipped
// default: coarse and fine luminance levels; and with the plane estimated online) makes no
// heap allocation on its thread, while another thread allocates all the time (as LCM's
// receive thread does), and while the metadata count of the frames changes (issue 12:
// alternating `seq` and none made 15 allocations in 30 frames).
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <memory>
#include <thread>
#include <vector>

#include "alloc_counter.hpp"
#include "camera_file.hpp"
#include "config.hpp"
#include "controller.hpp"
#include "test_pattern.hpp"

using namespace phomo;
using bot_core::image_t;

namespace {

constexpr int W = 160, H = 120;

std::vector<std::uint8_t> pattern(double shift) { return test::pattern(W, H, shift); }

std::vector<std::uint8_t> encoded(const std::vector<std::uint8_t>& p, std::int64_t utime, int nmeta) {
  image_t m = test::gray_message(W, H, p, utime);
  for (int i = 0; i < nmeta; ++i) {
    bot_core::image_metadata_t md;
    md.key = i == 0 ? "seq" : "exposure_us";
    md.n = 8;
    md.value.assign(8, static_cast<std::uint8_t>(utime));
    m.metadata.push_back(md);
  }
  m.nmetadata = nmeta;
  std::vector<std::uint8_t> b(m.getEncodedSize());
  m.encode(b.data(), 0, static_cast<int>(b.size()));
  return b;
}

// frames: {images of a camera moving back and forth} x {0, 1, 2, 0, 2, 1 metadata entries}
std::size_t run(ControllerConfig cfg, int frames, bool* served, const std::vector<double>& distortion = {},
                Acquirer::Run acquisition = Acquirer::Run::inline_search) {
  const Intrinsics cam = intrinsics_from_fovy(W, H, 45.0);
  const std::vector<std::uint8_t> desired = pattern(0);
  Calibration cal;
  cal.camera = cam;
  cal.distortion = distortion;
  Controller ctl(cfg, cam, ImageView{desired.data(), W, H, W, PixelType::u8},
                 cal.distorted() ? undistort_model(cal) : RemapModel{}, acquisition);
  std::vector<std::vector<std::uint8_t>> msgs;
  const int counts[] = {0, 1, 2, 0, 2, 1};
  for (int k = 0; k < frames; ++k) msgs.push_back(encoded(pattern(3.0 * std::sin(0.2 * k)), 40000 * (k + 1), counts[k % 6]));
  image_t msg;
  msg.data.reserve(W * H * 4);
  msg.metadata.reserve(16);
  std::vector<bot_core::image_metadata_t> spare;
  spare.reserve(16);
  std::atomic<bool> stop{false};
  std::thread noisy([&] {  // another thread of the process allocating all the time
    while (!stop) std::make_unique<std::vector<double>>(64).reset();
  });
  test::alloc_counting(true);
  std::size_t n = 0;
  *served = true;
  bool any_served = false;
  // with the search beside the frame path, frames go on (the messages again, newer) until
  // `frames` were served after it, or a bound on the time it may take on a busy machine
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  int after = 0;
  for (int k = 0; k < frames || (after < frames && std::chrono::steady_clock::now() < give_up); ++k) {
    const std::size_t a0 = test::alloc_count_this_thread();
    const auto& b = msgs[k % frames];
    if (decode_image_message(b.data(), static_cast<int>(b.size()), 8ll * W * H + 4096, &msg, &spare)) {
      msg.utime = 40000ll * (k + 1);
      ctl.on_image(msg, 1000 * k, 1000 * k);
    } else {
      *served = false;
    }
    after += any_served;
    ctl.published(1000 * k, 1000 * k + 100);
    if (k >= 6) n += test::alloc_count_this_thread() - a0;  // the first cycle of metadata counts grows the buffers
    // the first frames wait for the search (answered MODE_ACQUIRING), every one after is served
    const bool acquiring = ctl.status.fault == phomo::status_t::FAULT_ACQUIRING;
    *served = *served && (ctl.status.fault == 0 || (acquiring && !any_served));
    any_served = any_served || ctl.status.fault == 0;
  }
  *served = *served && after >= frames;
  const std::size_t global = test::alloc_count();
  test::alloc_counting(false);
  stop = true;
  noisy.join();
  EXPECT_GT(global, 1000u) << "the other thread's allocations are seen by the global count";
  return n;
}

}  // namespace

TEST(ControllerAllocation, DefaultConfigurationAllocatesNothingPerFrame) {
  ControllerConfig cfg = load_config("");  // homography: acquisition, then warm starts
  ASSERT_EQ(cfg.servo.method, Method::homography);
  bool served = false;
  EXPECT_EQ(run(cfg, 120, &served), 0u);
  EXPECT_TRUE(served);
}

TEST(ControllerAllocation, TheSearchBesideTheFramePathAllocatesNothingPerFrame) {
  ControllerConfig cfg = load_config("");  // the live process's way: the search on its worker
  bool served = false;
  EXPECT_EQ(run(cfg, 400, &served, {}, Acquirer::Run::beside), 0u);
  EXPECT_TRUE(served);
}

TEST(ControllerAllocation, UndistortionAllocatesNothingPerFrame) {
  ControllerConfig cfg = load_config("");
  bool served = false;
  EXPECT_EQ(run(cfg, 60, &served, {-0.2, 0.05, 0.001, -0.001, 0.0}), 0u);
  EXPECT_TRUE(served);
}

TEST(ControllerAllocation, PartitionedHybridAllocatesNothingPerFrame) {
  ControllerConfig cfg = load_config("");
  cfg.servo.method = Method::hybrid;
  cfg.servo.hybrid.to_luminance = 1e9;  // every frame takes the luminance branch too (levels)
  bool served = false;
  EXPECT_EQ(run(cfg, 120, &served), 0u);
  EXPECT_TRUE(served);
}

TEST(ControllerAllocation, PlaneEstimateAllocatesNothingPerFrame) {
  ControllerConfig cfg = load_config("");
  cfg.servo.method = Method::moments;
  cfg.servo.plane_estimator.enabled = true;
  bool served = false;
  EXPECT_EQ(run(cfg, 120, &served), 0u);
  EXPECT_TRUE(served);
}

TEST(ControllerAllocation, WithoutTheSpareListAChangingMetadataCountAllocates) {
  // the generated decoder alone: the failure the spare list exists to prevent
  std::vector<std::vector<std::uint8_t>> msgs;
  for (int k = 0; k < 30; ++k) msgs.push_back(encoded(pattern(0), k + 1, k % 2));
  image_t msg;
  msg.data.reserve(W * H * 4);
  msg.metadata.reserve(16);
  test::alloc_counting(true);
  const std::size_t a0 = test::alloc_count_this_thread();
  for (const auto& b : msgs) ASSERT_TRUE(decode_image_message(b.data(), static_cast<int>(b.size()), 1 << 20, &msg));
  const std::size_t n = test::alloc_count_this_thread() - a0;
  test::alloc_counting(false);
  EXPECT_GT(n, 0u);
}
