// The controller's per-frame logic without LCM: the bad-input suite, conversions, the
// deadline hold and recovery, convergence, watchdog and shutdown.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "config.hpp"
#include "controller.hpp"
#include "image_stamp.hpp"
#include "test_pattern.hpp"

using namespace phomo;
using S = phomo::status_t;
using bot_core::image_t;

namespace {

constexpr int W = 96, H = 72;

std::vector<std::uint8_t> pattern(double shift) { return test::pattern(W, H, shift); }

image_t gray_msg(const std::vector<std::uint8_t>& p, std::int64_t utime) { return test::gray_message(W, H, p, utime); }

struct Fixture {
  ControllerConfig config = load_config("");
  Intrinsics cam = intrinsics_from_fovy(W, H, 45.0);
  std::vector<std::uint8_t> desired = pattern(0);
  Controller make() {
    config.servo.method = Method::moments;
    return Controller(config, cam, ImageView{desired.data(), W, H, W, PixelType::u8});
  }
};

void expect_zero_twist(const Controller& c) {
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(c.twist.linear[i], 0.0);
    EXPECT_EQ(c.twist.angular[i], 0.0);
  }
}

}  // namespace

TEST(Controller, GoodFrameGivesAFiniteTwist) {
  Fixture f;
  Controller c = f.make();
  c.on_image(gray_msg(pattern(2.0), 1000), 0, 10);
  EXPECT_EQ(c.status.fault, +S::FAULT_NONE);
  EXPECT_EQ(c.status.mode, +S::MODE_MOMENTS);
  EXPECT_EQ(c.twist.status, 0);
  EXPECT_EQ(c.twist.image_utime, 1000);
  double n = 0;
  for (int i = 0; i < 3; ++i) n += std::fabs(c.twist.linear[i]) + std::fabs(c.twist.angular[i]);
  EXPECT_GT(n, 0.0);
  EXPECT_TRUE(std::isfinite(n));
}

TEST(Controller, BadInputSuiteGivesFaultZeroTwistAndKeepsRunning) {
  Fixture f;
  Controller c = f.make();
  struct Case {
    const char* name;
    image_t msg;
    std::int32_t fault;
    bool rejected;
  };
  std::vector<Case> cases;
  image_t m = gray_msg(pattern(1), 1);
  m.pixelformat = image_t::PIXEL_FORMAT_MJPEG;
  cases.push_back({"unknown pixel format", m, +S::FAULT_PIXEL_FORMAT, true});
  m = gray_msg(pattern(1), 2);
  m.width = W - 1;
  cases.push_back({"mismatched size", m, +S::FAULT_SIZE, true});
  m = gray_msg({}, 3);
  m.width = m.height = 0;
  cases.push_back({"zero size", m, +S::FAULT_SIZE, true});
  m = gray_msg(pattern(1), 4);
  m.row_stride = W - 5;
  cases.push_back({"stride shorter than a row", m, +S::FAULT_LAYOUT, true});
  m = gray_msg(pattern(1), 5);
  m.size = m.size - 10;
  cases.push_back({"size field and data disagree", m, +S::FAULT_LAYOUT, true});
  m = gray_msg(pattern(1), 6);
  m.data.resize(m.data.size() / 2);
  m.size = static_cast<std::int32_t>(m.data.size());
  cases.push_back({"data shorter than the image", m, +S::FAULT_LAYOUT, true});
  cases.push_back({"black image", gray_msg(std::vector<std::uint8_t>(W * H, 0), 7), +S::FAULT_EXPOSURE, true});
  cases.push_back({"saturated image", gray_msg(std::vector<std::uint8_t>(W * H, 255), 8), +S::FAULT_EXPOSURE, true});
  cases.push_back({"flat grey image", gray_msg(std::vector<std::uint8_t>(W * H, 128), 9), +S::FAULT_EXPOSURE, true});
  std::vector<std::uint8_t> noise(W * H);
  std::uint32_t x = 5;
  for (auto& p : noise) p = static_cast<std::uint8_t>((x = x * 1664525u + 1013904223u) >> 24);
  cases.push_back({"pure noise", gray_msg(noise, 10), +S::FAULT_NO_STRUCTURE, true});
  for (const Case& k : cases) {
    const std::int64_t rejected = c.status.images_rejected;
    c.on_image(k.msg, 0, 1);
    EXPECT_EQ(c.status.fault, k.fault) << k.name;
    EXPECT_EQ(c.status.mode, +S::MODE_HOLD) << k.name;
    EXPECT_EQ(c.twist.status, twist_fault(k.fault)) << k.name;
    expect_zero_twist(c);
    EXPECT_EQ(c.status.images_rejected, rejected + (k.rejected ? 1 : 0)) << k.name;
    // and the next good frame is served normally
    c.on_image(gray_msg(pattern(2.0), 100 + c.status.images_rejected), 0, 1);
    EXPECT_EQ(c.status.fault, +S::FAULT_NONE) << "after " << k.name;
  }
  c.on_decode_error(5);
  EXPECT_EQ(c.status.fault, +S::FAULT_DECODE);
  expect_zero_twist(c);
}

// Duplicated and out-of-order frames are not answered (no twist: the newer frame's command
// stands); a jump back of more than a second is a restarted stream, served afresh.
TEST(Controller, StaleFramesAreNotAnswered) {
  Fixture f;
  Controller c = f.make();
  c.on_image(gray_msg(pattern(1.0), 500000), 0, 1);
  ASSERT_TRUE(c.twist_due);
  ASSERT_EQ(c.status.fault, +S::FAULT_NONE);
  const double vx = c.twist.linear[0];
  const std::int64_t it = c.status.iteration;
  for (std::int64_t t : {500000, 499999, 460000}) {  // the same utime, then older ones
    c.on_image(gray_msg(pattern(2.0), t), 0, 1);
    EXPECT_FALSE(c.twist_due) << t;
    EXPECT_EQ(c.status.fault, +S::FAULT_STALE_FRAME) << t;
    EXPECT_EQ(c.status.image_utime, t);
    EXPECT_EQ(c.twist.image_utime, 500000) << "the twist of the newer frame is untouched";
    EXPECT_EQ(c.twist.linear[0], vx);
  }
  EXPECT_EQ(c.status.iteration, it);
  EXPECT_EQ(c.status.images_rejected, 3);
  c.on_image(gray_msg(pattern(2.0), 540000), 0, 1);  // newer: served
  EXPECT_TRUE(c.twist_due);
  EXPECT_EQ(c.status.fault, +S::FAULT_NONE);
  EXPECT_EQ(c.twist.image_utime, 540000);
  c.on_image(gray_msg(pattern(2.0), 40000), 0, 1);  // 0.5 s back: still stale
  EXPECT_FALSE(c.twist_due);
  c.on_image(gray_msg(pattern(2.0), 540000 - Controller::kStreamRestartUs - 1), 0, 1);  // a restarted stream
  EXPECT_TRUE(c.twist_due);
  EXPECT_EQ(c.status.fault, +S::FAULT_NONE);
  EXPECT_EQ(c.status.iteration, it + 2);
}

// A second controller publishing on this one's output channel: every frame gets a zero
// twist and FAULT_FOREIGN_PUBLISHER until it has been quiet for a second; the
// controller's own twists (looped back by LCM) do not count. Sequence numbers count twists.
TEST(Controller, ForeignPublisherHoldsUntilQuiet) {
  Fixture f;
  Controller c = f.make();
  c.set_instance(42);
  c.on_image(gray_msg(pattern(1.0), 40000), 0, 1);
  ASSERT_EQ(c.status.fault, +S::FAULT_NONE);
  EXPECT_EQ(c.twist.instance, 42);
  EXPECT_EQ(c.twist.seq, 0);
  phomo::twist_t own = c.twist;
  c.on_output_twist(own, 10);
  // (image times 40 ms ahead of the arrivals: a camera clock apart from this one, no frame late)
  c.on_image(gray_msg(pattern(1.0), 40020), 20, 21);
  EXPECT_EQ(c.status.fault, +S::FAULT_NONE) << "our own twist looped back is not foreign";
  EXPECT_EQ(c.twist.seq, 1);
  phomo::twist_t other = own;
  other.instance = 7;
  c.on_output_twist(other, 100);
  EXPECT_EQ(c.foreign_twists, 1);
  c.on_image(gray_msg(pattern(1.0), 40200), 200, 201);
  EXPECT_EQ(c.status.fault, +S::FAULT_FOREIGN_PUBLISHER);
  EXPECT_EQ(c.twist.status, twist_fault(S::FAULT_FOREIGN_PUBLISHER));
  expect_zero_twist(c);
  EXPECT_EQ(c.twist.seq, 2);
  c.on_image(gray_msg(pattern(1.0), 40099 + Controller::kForeignQuietUs), 100 + Controller::kForeignQuietUs - 1,
             100 + Controller::kForeignQuietUs);
  EXPECT_EQ(c.status.fault, +S::FAULT_FOREIGN_PUBLISHER) << "still within the quiet time";
  c.on_image(gray_msg(pattern(1.0), 40100 + Controller::kForeignQuietUs), 100 + Controller::kForeignQuietUs,
             100 + Controller::kForeignQuietUs + 1);
  EXPECT_EQ(c.status.fault, +S::FAULT_NONE) << "quiet for a second: served again";
  EXPECT_EQ(c.twist.seq, 4);
}

// A second camera on the image channel (issue 21: the plant was driven 0.18-0.52 m off): the
// first source heard is served; a frame of another id, or one without an id beside the
// stamped stream, is answered with a zero twist and FAULT_SECOND_CAMERA, and so is the
// served stream until it alone was heard for kForeignQuietUs. A camera restarted (silent for
// a second, a new id) is served again; a source named in the configuration is the only one.
TEST(Controller, ASecondCameraHoldsUntilTheStreamIsSingleAgain) {
  Fixture f;
  Controller c = f.make();
  const std::vector<std::uint8_t> own = pattern(1.0), other = pattern(4.0);
  std::int64_t t = 0;
  auto frame = [&](const std::vector<std::uint8_t>& img, std::uint64_t source, bool stamped = true) {
    t += 20000;  // 50 Hz of the two together
    image_t m = gray_msg(img, t + 5000);
    if (stamped) stamp_image(&m, source, t / 20000);
    c.on_image(m, t, t + 1);
    c.published(t, t + 2);
    return c.status.fault;
  };
  EXPECT_EQ(frame(own, 0xA1), +S::FAULT_NONE);
  EXPECT_EQ(c.status.image_source, 0xA1);
  EXPECT_NE(c.twist.linear[0], 0.0) << "the served stream moves the robot";
  int moved_while_two = 0, frames_while_two = 0;
  for (int k = 0; k < 25; ++k) {  // interleaved for 1 s
    for (std::uint64_t src : {std::uint64_t{0xB2}, std::uint64_t{0xA1}}) {
      const std::int32_t fault = frame(src == 0xA1 ? own : other, src);
      ++frames_while_two;
      EXPECT_EQ(fault, +S::FAULT_SECOND_CAMERA) << "frame " << frames_while_two;
      moved_while_two += c.twist.linear[0] != 0.0 || c.twist.angular[2] != 0.0;
    }
  }
  EXPECT_EQ(moved_while_two, 0);
  EXPECT_EQ(c.status.foreign_images, 25);
  // the second camera stops: the served one alone for less than a second still holds ...
  int held = 0;
  while (frame(own, 0xA1) == S::FAULT_SECOND_CAMERA) ++held;
  // (the last frame of the second camera was 20 ms before the served one's last held frame)
  EXPECT_EQ(held, Controller::kForeignQuietUs / 20000 - 2);  // ... then it is served again
  EXPECT_EQ(c.status.fault, +S::FAULT_NONE);
  // a frame without an id beside the stamped stream is a second camera too
  EXPECT_EQ(frame(other, 0, false), +S::FAULT_SECOND_CAMERA);
  EXPECT_EQ(c.status.foreign_images, 26);
  // the served camera restarts with a new id after a second of silence: served afresh
  t += Controller::kStreamRestartUs + Controller::kForeignQuietUs;
  EXPECT_EQ(frame(own, 0xC3), +S::FAULT_NONE);
  EXPECT_EQ(c.status.image_source, 0xC3);
  // named in the configuration: that one only, whoever speaks first
  f.config.image_source = 0xD4;
  Controller named = f.make();
  image_t m = gray_msg(own, 1000);
  stamp_image(&m, 0xA1, 1);
  named.on_image(m, 0, 1);
  EXPECT_EQ(named.status.fault, +S::FAULT_SECOND_CAMERA);
  expect_zero_twist(named);
  stamp_image(&m, 0xD4, 2);
  m.utime = 1000 + 2 * Controller::kForeignQuietUs;
  named.on_image(m, 2 * Controller::kForeignQuietUs, 2 * Controller::kForeignQuietUs + 1);
  EXPECT_EQ(named.status.fault, +S::FAULT_NONE);
}

// Old frames (issue 21: after SIGSTOP 2 s, 26-31 non-zero twists answered images 0.2-2 s old):
// the camera's clock is not this one's, so a frame's delay is judged against the stream's
// least: a frame that waited more than max_age_ms (a paused process, a backlog) gets a zero
// twist and FAULT_OLD_FRAME; on time again, served. The age goes out on the status.
TEST(Controller, FramesThatWaitedAreNotServed) {
  Fixture f;
  f.config.max_age_ms = 100;
  Controller c = f.make();
  const std::vector<std::uint8_t> img = pattern(1.5);
  const std::int64_t offset = 123456789;  // the camera's clock, far from this one
  std::int64_t now = 0;
  auto frame = [&](std::int64_t capture, std::int64_t arrival) {
    now = arrival;
    c.on_image(gray_msg(img, capture + offset), arrival, arrival + 1);
    c.published(arrival, arrival + 500);
    return c.status.fault;
  };
  // 25 Hz, 3-7 ms transport jitter: all served, the age is the jitter plus the time here
  for (int k = 0; k < 50; ++k) ASSERT_EQ(frame(40000 * k, 40000 * k + 3000 + (k * 37) % 5000), +S::FAULT_NONE) << k;
  EXPECT_LT(c.status.image_age_us, 5000 + 500 + 1);
  EXPECT_GE(c.status.image_age_us, 500);
  // paused for 2 s: the 50 frames captured meanwhile arrive at once afterwards; those that
  // waited more than 100 ms beyond the least delay (3 ms) are old: all but the last captured
  int refused = 0, moved = 0, old = 0;
  const std::int64_t resume = 40000 * 50 + 2000000;
  for (int k = 50; k < 100; ++k) {
    const std::int64_t arrival = resume + (k - 50) * 10;
    old += arrival - 40000 * k - 3000 > 100000;
    refused += frame(40000 * k, arrival) == S::FAULT_OLD_FRAME;
    moved += c.twist.linear[0] != 0.0;
  }
  EXPECT_EQ(old, 48);
  EXPECT_EQ(refused, old);
  EXPECT_EQ(moved, 50 - old) << "only the frames that did not wait move the robot";
  EXPECT_EQ(c.status.old_frames, old);
  // live again: the next frame on time is served
  EXPECT_EQ(frame(40000 * 100, 40000 * 100 + 2000000 + 4000), +S::FAULT_OLD_FRAME)
      << "still 2 s behind the stream: the camera clock did not pause";
  EXPECT_EQ(frame(resume + 100000, resume + 100000 + 4000), +S::FAULT_NONE);
  // a frame checked on time, then the process stopped before its twist went out: the moving
  // twist becomes a zero one (same seq: one twist per publication)
  ASSERT_EQ(frame(resume + 140000, resume + 140000 + 4000), +S::FAULT_NONE);
  ASSERT_NE(c.twist.linear[0], 0.0);
  const std::int64_t seq = c.twist.seq;
  EXPECT_FALSE(c.expire_if_old(resume + 144000, resume + 144000 + 50000));  // 50 ms later: still young
  EXPECT_TRUE(c.expire_if_old(resume + 144000, resume + 144000 + 900000));  // 0.9 s later
  expect_zero_twist(c);
  EXPECT_EQ(c.status.fault, +S::FAULT_OLD_FRAME);
  EXPECT_EQ(c.twist.seq, seq);
  // a virtual clock (the lockstep simulator's time, slower or faster than any clock) has no
  // age: such a frame is not judged by it
  image_t m = gray_msg(img, offset + resume + 200000);
  stamp_image(&m, 0, 101, true);
  Controller v = f.make();
  v.on_image(m, 0, 1);
  m.utime += 40000;
  stamp_image(&m, 0, 102, true);
  v.on_image(m, 5000000, 5000001);  // 5 s later for a frame time of 40 ms
  EXPECT_EQ(v.status.fault, +S::FAULT_NONE);
}

// A taught image nothing can be served on (issue 21: a uniform grey, an all-white and a noise
// image started without complaint; with the grey one a half-grey frame was served at 0.2 m/s):
// refused at start, for every kind, with the reason; a textured one is accepted.
TEST(Controller, ATaughtImageWithoutStructureIsRefused) {
  const Intrinsics cam = intrinsics_from_fovy(W, H, 45.0);
  std::vector<std::uint8_t> grey(static_cast<std::size_t>(W) * H, 128), white(grey.size(), 255), noise(grey.size());
  std::uint32_t x = 12345;
  for (auto& p : noise) {
    x = x * 1664525u + 1013904223u;
    p = static_cast<std::uint8_t>(x >> 24);
  }
  struct Case {
    const std::vector<std::uint8_t>* img;
    const char* says;
  };
  for (Method method : {Method::moments, Method::homography})
    for (const Case& k : {Case{&grey, "exposure"}, Case{&white, "exposure"}, Case{&noise, "no_structure"}}) {
      ControllerConfig cfg = load_config("");
      cfg.servo.method = method;
      try {
        Controller c(cfg, cam, ImageView{k.img->data(), W, H, W, PixelType::u8});
        ADD_FAILURE() << method_name(method) << ": accepted a taught image that is " << k.says;
      } catch (const std::invalid_argument& e) {
        EXPECT_NE(std::string(e.what()).find(k.says), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("not fit to servo on"), std::string::npos) << e.what();
      }
    }
  ControllerConfig cfg = load_config("");
  const std::vector<std::uint8_t> good = pattern(0);
  EXPECT_NO_THROW(Controller(cfg, cam, ImageView{good.data(), W, H, W, PixelType::u8}));
}

TEST(Controller, MessagesThatDoNotDecode) {
  // truncated bytes and a wrong fingerprint are refused by the generated decoder
  image_t m = gray_msg(pattern(0), 9);
  std::vector<std::uint8_t> bytes(m.getEncodedSize());
  m.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  image_t out;
  EXPECT_LT(out.decode(bytes.data(), 0, static_cast<int>(bytes.size()) - 100), 0);
  const int len = static_cast<int>(bytes.size());
  EXPECT_TRUE(image_message_plausible(bytes.data(), len, W * H));
  EXPECT_FALSE(image_message_plausible(bytes.data(), len - 100, W * H));  // truncated
  EXPECT_FALSE(image_message_plausible(bytes.data(), len, W * H - 1));    // more data than this camera sends
  std::vector<std::uint8_t> huge = bytes;
  huge[32] = 0x7f;  // size field: 2 GB, which the generated decoder would allocate
  EXPECT_FALSE(image_message_plausible(huge.data(), len, 1ll << 40));
  std::vector<std::uint8_t> meta = bytes;
  meta[len - 4] = 0x7f;  // nmetadata: 2^31 entries
  EXPECT_FALSE(image_message_plausible(meta.data(), len, W * H));
  EXPECT_FALSE(image_message_plausible(bytes.data(), 0, W * H));
  // a metadata entry whose byte count is negative (found by the fuzzer: the generated
  // decoder throws length_error resizing to it)
  image_t withmeta = gray_msg(pattern(0), 9);
  withmeta.metadata.resize(1);
  withmeta.metadata[0].key = "seq";
  withmeta.metadata[0].n = 8;
  withmeta.metadata[0].value.assign(8, 0);
  withmeta.nmetadata = 1;
  std::vector<std::uint8_t> mb(withmeta.getEncodedSize());
  withmeta.encode(mb.data(), 0, static_cast<int>(mb.size()));
  EXPECT_TRUE(image_message_plausible(mb.data(), static_cast<int>(mb.size()), W * H));
  mb[mb.size() - 8 - 4] = 0xff;  // n of the entry: negative
  EXPECT_FALSE(image_message_plausible(mb.data(), static_cast<int>(mb.size()), W * H));
  image_t sink;
  EXPECT_FALSE(decode_image_message(mb.data(), static_cast<int>(mb.size()), W * H, &sink));
  bytes[0] ^= 0xff;  // fingerprint
  EXPECT_LT(out.decode(bytes.data(), 0, len), 0);
  EXPECT_FALSE(image_message_plausible(bytes.data(), len, W * H));
}

TEST(Controller, ColourAndSixteenBitImagesAreConverted) {
  Fixture f;
  Controller ref = f.make();
  const std::vector<std::uint8_t> g = pattern(2.0);
  ref.on_image(gray_msg(g, 1), 0, 1);
  auto same = [&](const Controller& c, double tol, const char* what) {
    EXPECT_EQ(c.status.fault, +S::FAULT_NONE) << what;
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(c.twist.linear[i], ref.twist.linear[i], tol * (1 + std::fabs(ref.twist.linear[i]))) << what;
      EXPECT_NEAR(c.twist.angular[i], ref.twist.angular[i], tol * (1 + std::fabs(ref.twist.angular[i]))) << what;
    }
  };
  struct Fmt {
    std::int32_t fmt;
    int bpp;
    const char* name;
  };
  for (const Fmt& k : {Fmt{image_t::PIXEL_FORMAT_RGB, 3, "RGB"}, Fmt{image_t::PIXEL_FORMAT_BGR, 3, "BGR"},
                       Fmt{image_t::PIXEL_FORMAT_RGBA, 4, "RGBA"}, Fmt{image_t::PIXEL_FORMAT_BGRA, 4, "BGRA"}}) {
    const std::int32_t fmt = k.fmt;
    const int bpp = k.bpp;
    const char* name = k.name;
    image_t m = gray_msg(g, 1);
    m.pixelformat = fmt;
    m.row_stride = W * bpp + 3;  // padded rows
    m.data.assign(static_cast<std::size_t>(m.row_stride) * H, 0);
    for (int v = 0; v < H; ++v)
      for (int u = 0; u < W; ++u)
        for (int k = 0; k < 3; ++k) m.data[v * m.row_stride + u * bpp + k] = g[v * W + u];
    m.size = static_cast<std::int32_t>(m.data.size());
    Controller c = f.make();
    c.on_image(m, 0, 1);
    same(c, 0.0, name);  // R = G = B: the same gray, bit for bit
  }
  for (bool big : {false, true}) {
    image_t m = gray_msg(g, 1);
    m.pixelformat = big ? static_cast<std::int32_t>(image_t::PIXEL_FORMAT_BE_GRAY16)
                        : static_cast<std::int32_t>(image_t::PIXEL_FORMAT_LE_GRAY16);
    m.row_stride = 2 * W;
    m.data.assign(2 * W * H, 0);
    for (int i = 0; i < W * H; ++i) {
      const std::uint16_t v16 = static_cast<std::uint16_t>(g[i] * 257);
      m.data[2 * i + (big ? 0 : 1)] = v16 >> 8;
      m.data[2 * i + (big ? 1 : 0)] = v16 & 0xff;
    }
    m.size = static_cast<std::int32_t>(m.data.size());
    Controller c = f.make();
    c.on_image(m, 0, 1);
    same(c, 1e-9, big ? "BE_GRAY16" : "LE_GRAY16");  // v*257/65535 = v/255 up to rounding
  }
}

TEST(Controller, DeadlineMissesHoldThenRecover) {
  Fixture f;
  f.config.max_misses = 3;
  f.config.deadline_ms = 10;
  Controller c = f.make();
  const std::vector<std::uint8_t> img = pattern(2.0);
  // frame k arrives at 100 ms k; frames 1-5 take 15 ms, later ones 1 ms
  std::vector<std::int32_t> faults;
  for (int k = 1; k <= 8; ++k) {
    const std::int64_t t = 100000 * k;
    c.on_image(gray_msg(img, t), t, t);
    faults.push_back(c.status.fault);
    c.published(t, t + (k <= 5 ? 15000 : 1000));
  }
  const std::vector<std::int32_t> expect = {0, 0, 0, S::FAULT_DEADLINE, S::FAULT_DEADLINE, S::FAULT_DEADLINE, 0, 0};
  EXPECT_EQ(faults, expect);
  EXPECT_EQ(c.status.deadline_misses, 5);
  EXPECT_EQ(c.status.misses_in_row, 0);
}

TEST(Controller, ConvergesOnTheDesiredImage) {
  Fixture f;
  f.config.converged_frames = 4;
  Controller c = f.make();
  for (int k = 1; k <= 3; ++k) {
    c.on_image(gray_msg(f.desired, k), 0, 1);
    EXPECT_EQ(c.status.mode, +S::MODE_MOMENTS);
  }
  c.on_image(gray_msg(f.desired, 4), 0, 1);
  EXPECT_EQ(c.status.mode, +S::MODE_CONVERGED);
  EXPECT_EQ(c.twist.status, kTwistConverged);
  expect_zero_twist(c);
  c.on_image(gray_msg(pattern(3.0), 5), 0, 1);  // disturbed: servoing again
  EXPECT_EQ(c.status.mode, +S::MODE_MOMENTS);
}

TEST(Controller, WatchdogAndShutdown) {
  Fixture f;
  Controller c = f.make();
  c.on_image(gray_msg(pattern(2.0), 1), 0, 1);
  c.on_watchdog(5000000);
  EXPECT_EQ(c.status.fault, +S::FAULT_WATCHDOG);
  EXPECT_EQ(c.twist.status, twist_fault(+S::FAULT_WATCHDOG));
  expect_zero_twist(c);
  c.on_shutdown(6000000);
  EXPECT_EQ(c.status.mode, +S::MODE_STOPPED);
  expect_zero_twist(c);
}

TEST(Config, DefaultsAndNamedErrors) {
  const ControllerConfig d = load_config("");
  EXPECT_EQ(d.servo.method, Method::homography);
  EXPECT_EQ(d.servo.homography.finest_width, 320);
  EXPECT_EQ(d.servo.dof, 6);
  // the other kinds' sections keep the partitioned hybrid (4-DOF moments, then luminance)
  EXPECT_EQ(d.servo.features.set, FeatureSet::dof4);
  EXPECT_EQ(d.servo.luminance_level_width, 40);
  EXPECT_EQ(d.servo.weight.kind, WeightKind::quartic);
  EXPECT_DOUBLE_EQ(d.servo.z_star, 1.2);
  auto error_of = [](const std::string& text) {
    const std::string path = ::testing::TempDir() + "cfg.yml";
    FILE* fp = std::fopen(path.c_str(), "w");
    std::fputs(text.c_str(), fp);
    std::fclose(fp);
    try {
      load_config(path);
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(error_of("control:\n  gain: 2.0\n"), "");
  EXPECT_NE(error_of("control:\n  gian: 2.0\n").find("control.gian: unknown key"), std::string::npos);
  EXPECT_NE(error_of("control:\n  gain: fast\n").find("control.gain: must be a number"), std::string::npos);
  EXPECT_NE(error_of("control:\n  gain: -1\n").find("control.gain: must be in (0, 50]"), std::string::npos);
  EXPECT_NE(error_of("method:\n  kind: magic\n").find("method.kind: 'magic' is not one of"), std::string::npos);
  EXPECT_NE(error_of("method:\n  shift: [10, 10]\n").find("method.shift"), std::string::npos);
  EXPECT_NE(error_of("timing:\n  max_misses: 0\n").find("timing.max_misses"), std::string::npos);
  EXPECT_NE(error_of("hybrid:\n  to_luminance: 0.1\n  to_moments: 0.01\n").find("hybrid.to_moments"), std::string::npos);
  EXPECT_EQ(error_of("method:\n  features: 6dof\n"), "");  // yaml-cpp: no quotes needed (OpenCV read a bad number)
  EXPECT_EQ(error_of("%YAML:1.0\n---\ncontrol:\n  gain: 3.0\n"), "");  // a file written for the earlier reader
  EXPECT_NE(error_of("control:\n  gain: \"2.0\"\n").find("control.gain: must be a number"), std::string::npos);
  EXPECT_NE(error_of("control: [1, 2\n").find("not valid YAML"), std::string::npos);
  EXPECT_NE(error_of("control:\n  max_damped_frames: 2.5\n").find("control.max_damped_frames: must be an integer"), std::string::npos);
  EXPECT_NE(error_of("robot:\n  hand_eye: [0, 0, 0]\n").find("robot.hand_eye: must be"), std::string::npos);
  EXPECT_NE(error_of("lcm:\n  url: udpm://x # comment\n"), "x");  // a trailing comment is not part of a value
  EXPECT_NE(error_of("method:\n  kind: moments   # plain comment\n"), std::string("x"));
  EXPECT_EQ(error_of("method:\n  kind: moments   # plain comment\n"), "");
  EXPECT_NE(error_of("speed: 3\n").find("speed: unknown key"), std::string::npos);
  EXPECT_NE(error_of("homography:\n  finest: 80\n").find("homography.finest: unknown key"), std::string::npos);
  EXPECT_NE(error_of("homography:\n  min_overlap: 0\n").find("homography.min_overlap: must be in (0, 1]"),
            std::string::npos);
  EXPECT_NE(error_of("homography:\n  acquisition_range: 3\n").find("homography.acquisition_range"), std::string::npos);
  EXPECT_NE(error_of("homography:\n  acquisition_widen: 2\n").find("homography.acquisition_widen: must be true or false"),
            std::string::npos);
  EXPECT_EQ(error_of("homography:\n  finest_width: 0\n"), "");
  // issue 21: what an integrator gets wrong, each measured moving the robot: a limit of 0 (it
  // meant "none"), absurd gains and limits, infinite or NaN values, a watchdog that never or
  // always fires, channels that feed the controller its own output, duplicate keys
  struct Bad {
    const char* yaml;
    const char* key;
  };
  for (const Bad& b : {Bad{"control:\n  max_linear: 0\n", "control.max_linear: must be in (0, 2]"},
                       Bad{"control:\n  max_angular: 0\n", "control.max_angular: must be in (0, 6.3]"},
                       Bad{"control:\n  max_linear: 5\n", "control.max_linear"},
                       Bad{"control:\n  max_linear: -0.1\n", "control.max_linear"},
                       Bad{"control:\n  gain: 1.0e300\n", "control.gain: must be in (0, 50]"},
                       Bad{"control:\n  max_linear_accel: 0\n", "control.max_linear_accel: must be in (0, 20]"},
                       Bad{"control:\n  max_angular_accel: 0\n", "control.max_angular_accel"},
                       Bad{"control:\n  max_linear: .nan\n", "control.max_linear: must be a finite number"},
                       Bad{"homography:\n  max_residual: .inf\n", "homography.max_residual: must be a finite number"},
                       Bad{"homography:\n  max_residual: 1000\n", "homography.max_residual: must be in (0, 255]"},
                       Bad{"homography:\n  match_noise: 0\n", "homography.match_noise: must be in [1, 10]"},
                       Bad{"homography:\n  match_residual: -1\n", "homography.match_residual: must be in [0, 20]"},
                       Bad{"homography:\n  match_residual: .nan\n", "homography.match_residual: must be a finite number"},
                       Bad{"timing:\n  watchdog_ms: .inf\n", "timing.watchdog_ms: must be a finite number"},
                       Bad{"timing:\n  watchdog_ms: 1.0e10\n", "timing.watchdog_ms: must be in [10, 2000]"},
                       Bad{"timing:\n  watchdog_ms: 0.001\n", "timing.watchdog_ms: must be in [10, 2000]"},
                       Bad{"converged:\n  pose_m: 0.5\n", "converged.pose_m: must be in (0, 0.01]"},
                       Bad{"lcm:\n  twist: PHOMO_IMAGE\n", "lcm.twist: 'PHOMO_IMAGE' is also lcm.image"},
                       Bad{"lcm:\n  status: PHOMO_TWIST\n", "lcm.status: 'PHOMO_TWIST' is also lcm.twist"},
                       Bad{"lcm:\n  image: \".*\"\n", "lcm.image: '.*' is not a channel name"},
                       Bad{"lcm:\n  image: \"\"\n", "lcm.image: '' is not a channel name"},
                       Bad{"control:\n  gain: 2.0\n  gain: 9.0\n", "control.gain: given twice"},
                       Bad{"control:\n  gain: 2.0\ncontrol:\n  gain: 9.0\n", "control: given twice"}}) {
    const std::string e = error_of(b.yaml);
    EXPECT_NE(e.find(b.key), std::string::npos) << b.yaml << " gave: '" << e << "'";
  }
  EXPECT_EQ(error_of("control:\n  max_linear: 2.0\n  max_angular: 6.3\n  max_linear_accel: 20\n"), "");
  EXPECT_EQ(error_of("lcm:\n  image: robot/camera_1\n"), "");
  try {
    load_config("/nonexistent/phomo.yml");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot read config file"), std::string::npos);
  }
}

// The goal depth is asked for (issue 24: --teach and the start took 1.2 m silently, and the
// default's translation scales with it): the configuration says whether the file set it.
TEST(Config, TheGoalDepthIsKnownToBeGivenOrNot) {
  EXPECT_FALSE(load_config("").zstar_given);
  const std::string path = ::testing::TempDir() + "zstar.yml";
  for (const auto& [text, given] : {std::pair<const char*, bool>{"control:\n  gain: 2.0\n", false},
                                    std::pair<const char*, bool>{"control:\n  zstar: 0.8\n", true}}) {
    FILE* fp = std::fopen(path.c_str(), "w");
    std::fputs(text, fp);
    std::fclose(fp);
    const ControllerConfig c = load_config(path);
    EXPECT_EQ(c.zstar_given, given) << text;
    if (given) {
      EXPECT_DOUBLE_EQ(c.servo.z_star, 0.8);
    }
  }
}

// An ill-conditioned current L is a degraded step, not a hold: the L* twist is published
// with twist status 2 and FAULT_FALLBACK_DESIRED on the status; a conditioned frame clears it.
TEST(Controller, IllConditionedCurrentLFallsBackToDesiredAndKeepsMoving) {
  Fixture f;
  f.config.servo.control.lhat = LhatMode::current;
  Controller probe = f.make();
  const double cond_star = lhat_condition(probe.model().moments.features, probe.model().L_star);
  double shift = 0, cond = 0;
  for (double s = 1; s <= 12 && !(cond > 1.2 * cond_star); s += 1) {
    probe.on_image(gray_msg(pattern(s), static_cast<std::int64_t>(1000 * s)), 0, 1);
    cond = probe.status.condition;
    shift = s;
  }
  ASSERT_GT(cond, 1.2 * cond_star) << "no shifted view worse conditioned than the desired (" << cond_star << ")";
  f.config.servo.control.max_condition = std::sqrt(cond * cond_star);
  Controller c = f.make();
  c.on_image(gray_msg(pattern(shift), 1000), 0, 10);
  EXPECT_EQ(c.status.fault, +S::FAULT_FALLBACK_DESIRED);
  EXPECT_EQ(c.status.mode, +S::MODE_MOMENTS);
  EXPECT_EQ(c.twist.status, kTwistDegraded);
  double n = 0;
  for (int i = 0; i < 3; ++i) n += std::fabs(c.twist.linear[i]) + std::fabs(c.twist.angular[i]);
  EXPECT_GT(n, 0.0);
  EXPECT_TRUE(std::isfinite(n));
  c.on_image(gray_msg(pattern(0.5), 1040), 0, 10);  // near the desired view: conditioned again
  EXPECT_EQ(c.status.fault, +S::FAULT_NONE);
  EXPECT_EQ(c.twist.status, 0);
}

// The acceleration limit and the flange twist inside the controller: each servo twist
// differs from the last by at most the limits times the camera's frame time, and the
// flange twist is the same motion (pose.hpp's twist_in_frame, checked there against the
// motion itself) with the configured eMc.
TEST(Controller, AccelerationLimitAndFlangeTwist) {
  Fixture f;
  f.config.max_linear_accel = 0.05;
  f.config.max_angular_accel = 0.2;
  f.config.has_hand_eye = true;
  f.config.hand_eye = {0.01, 0.03, 0.05, 0.1, -0.2, 0.5};
  Controller c = f.make();
  Vector6d he;
  for (int i = 0; i < 6; ++i) he[i] = f.config.hand_eye[i];
  const Pose eMc = pose_from_vector(he);
  Vector6d prev = Vector6d::Zero();
  int limited = 0;
  for (int k = 1; k <= 30; ++k) {
    c.on_image(gray_msg(pattern(6.0), 40000 * k), 0, 1);  // a fixed offset: the law asks for a step
    ASSERT_EQ(c.status.fault, +S::FAULT_NONE) << k;
    Vector6d v;
    for (int i = 0; i < 3; ++i) {
      v[i] = c.twist.linear[i];
      v[3 + i] = c.twist.angular[i];
    }
    const double dt = k == 1 ? 1.0 / 30 : 0.04;  // the first frame: the default frame time
    EXPECT_LE((v - prev).head<3>().norm(), 0.05 * dt + 1e-12) << k;
    EXPECT_LE((v - prev).tail<3>().norm(), 0.2 * dt + 1e-12) << k;
    limited += (v - prev).head<3>().norm() > 0.05 * dt * 0.999 || (v - prev).tail<3>().norm() > 0.2 * dt * 0.999;
    Vector6d ve;
    for (int i = 0; i < 3; ++i) {
      ve[i] = c.flange_twist.linear[i];
      ve[3 + i] = c.flange_twist.angular[i];
    }
    EXPECT_LT((ve - twist_in_frame(eMc, v)).norm(), 1e-15);
    EXPECT_EQ(c.flange_twist.frame_id, "flange");
    EXPECT_EQ(c.flange_twist.seq, c.twist.seq);
    prev = v;
  }
  EXPECT_GT(limited, 5) << "the limit must have bound on some frames for this test to mean anything";
}

// Image times at the ends of int64 (fuzzing found the staleness test overflowing): a jump
// back to -2^63 + 1 is a restarted stream, served, with no undefined arithmetic (UBSan runs
// this suite in CI).
TEST(Controller, ExtremeImageTimesDoNotOverflow) {
  Fixture f;
  Controller c = f.make();
  c.on_image(gray_msg(pattern(1.0), 1000), 0, 1);
  c.on_image(gray_msg(pattern(1.0), std::numeric_limits<std::int64_t>::min() + 1), 0, 1);
  EXPECT_TRUE(c.twist_due);
  EXPECT_EQ(c.status.fault, +S::FAULT_NONE);
  c.on_image(gray_msg(pattern(1.0), std::numeric_limits<std::int64_t>::max()), 0, 1);
  EXPECT_TRUE(c.twist_due);
  EXPECT_EQ(c.status.fault, +S::FAULT_NONE);
}

// kind homography: a shifted view is aligned and servoed (MODE_HOMOGRAPHY); a view of
// something else is refused with FAULT_NOT_ALIGNED and a zero twist; the taught view
// again is served afresh; it converges on the taught view by the image's residual.
TEST(Controller, HomographyServoesRefusesAnotherSceneAndResumes) {
  Fixture f;
  ControllerConfig cfg = f.config;
  cfg.servo.method = Method::homography;
  cfg.converged_frames = 2;
  Controller c(cfg, f.cam, ImageView{f.desired.data(), W, H, W, PixelType::u8});
  EXPECT_EQ(c.status.method, "homography");
  // the first frame starts the search (inline here: it has ended by the next frame)
  c.on_image(gray_msg(pattern(3.0), 1000), 0, 10);
  EXPECT_EQ(c.status.fault, +S::FAULT_ACQUIRING);
  EXPECT_EQ(c.status.mode, +S::MODE_ACQUIRING);
  EXPECT_EQ(c.twist.status, 100 + S::FAULT_ACQUIRING);
  expect_zero_twist(c);
  c.on_image(gray_msg(pattern(3.0), 1020), 0, 10);
  EXPECT_EQ(c.status.fault, +S::FAULT_NONE);
  EXPECT_EQ(c.status.mode, +S::MODE_HOMOGRAPHY);
  EXPECT_EQ(c.status.nfeatures, 6);
  // the status is consistent: features (c*t_c / Z*, theta-u), desired 0, error = features
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(c.status.desired[i], 0.0f) << i;
    EXPECT_EQ(c.status.error[i], c.status.features[i]) << i;
  }
  // the content moved 3 pixels to -u (the camera moved along +x): back along -x
  EXPECT_LT(c.twist.linear[0], 0.0);
  double n = 0;
  for (int i = 0; i < 3; ++i) n += std::fabs(c.twist.linear[i]) + std::fabs(c.twist.angular[i]);
  EXPECT_GT(n, 0.0);
  // another scene: a pattern of other frequencies
  std::vector<std::uint8_t> other(static_cast<std::size_t>(W) * H);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u)
      other[static_cast<std::size_t>(v) * W + u] =
          static_cast<std::uint8_t>(128 + 100 * std::sin(0.9 * u + 0.3 * v) * std::cos(0.55 * v - 0.2 * u));
  c.on_image(gray_msg(other, 1040), 0, 10);  // the tracked frame does not verify
  EXPECT_EQ(c.status.fault, +S::FAULT_NOT_ALIGNED);
  EXPECT_EQ(c.status.mode, +S::MODE_HOLD);
  expect_zero_twist(c);
  // searched afresh on the next frame: the other scene again is not found there, and the
  // frame after the search is refused and searched again
  EXPECT_EQ(c.status.acquisitions, 1);
  c.on_image(gray_msg(other, 1060), 0, 10);
  EXPECT_EQ(c.status.fault, +S::FAULT_ACQUIRING);
  EXPECT_EQ(c.status.acquisitions, 2);
  c.on_image(gray_msg(other, 1070), 0, 10);
  EXPECT_EQ(c.status.fault, +S::FAULT_NOT_ALIGNED);
  EXPECT_EQ(c.status.acquisitions, 3);
  EXPECT_GT(c.status.acquisition_us, 0.0f);
  expect_zero_twist(c);
  c.on_image(gray_msg(pattern(0.0), 1080), 0, 10);  // the search on the other scene ends: refused
  EXPECT_EQ(c.status.fault, +S::FAULT_NOT_ALIGNED);
  c.on_image(gray_msg(pattern(0.0), 1090), 0, 10);  // the taught view found (searched at 1080)
  EXPECT_EQ(c.status.fault, +S::FAULT_NONE);
  c.on_image(gray_msg(pattern(0.0), 1120), 0, 10);
  EXPECT_EQ(c.status.mode, +S::MODE_CONVERGED);
  expect_zero_twist(c);
}

// kind patch: the same acquisition and alignment, then the taught patch's moment features drive
// (MODE_MOMENTS, s* the taught patch's, the error s - s*); a shifted view moves the camera back;
// another scene is refused with a zero twist; CONVERGED is judged on the alignment's estimate.
TEST(Controller, PatchServoesOnTheTaughtPatchsMomentsAndConvergesOnTheAlignment) {
  Fixture f;
  ControllerConfig cfg = f.config;
  cfg.servo.method = Method::patch;
  cfg.servo.control.lhat = LhatMode::current;
  cfg.converged_frames = 2;
  Controller c(cfg, f.cam, ImageView{f.desired.data(), W, H, W, PixelType::u8});
  EXPECT_EQ(c.status.method, "patch");
  c.on_image(gray_msg(pattern(3.0), 1000), 0, 10);
  EXPECT_EQ(c.status.mode, +S::MODE_ACQUIRING);
  expect_zero_twist(c);
  c.on_image(gray_msg(pattern(3.0), 1020), 0, 10);
  EXPECT_EQ(c.status.fault, +S::FAULT_NONE);
  EXPECT_EQ(c.status.mode, +S::MODE_MOMENTS);
  EXPECT_EQ(c.status.nfeatures, 6);
  double de = 0;
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(c.status.error[i], c.status.features[i] - c.status.desired[i], 1e-6) << i;
    de += std::fabs(c.status.error[i]);
  }
  EXPECT_GT(de, 0.0);
  // the content moved 3 pixels to -u (the camera moved along +x): xn below xn*, back along -x
  EXPECT_LT(c.twist.linear[0], 0.0);
  EXPECT_LT(c.status.error[0], 0.0);
  std::vector<std::uint8_t> other(static_cast<std::size_t>(W) * H);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u)
      other[static_cast<std::size_t>(v) * W + u] =
          static_cast<std::uint8_t>(128 + 100 * std::sin(0.9 * u + 0.3 * v) * std::cos(0.55 * v - 0.2 * u));
  c.on_image(gray_msg(other, 1040), 0, 10);
  EXPECT_EQ(c.status.fault, +S::FAULT_NOT_ALIGNED);
  expect_zero_twist(c);
  // the taught view: searched afresh, then tracked, and converged on the alignment
  std::int64_t t = 1060;
  bool converged = false;
  for (int k = 0; k < 8 && !converged; ++k, t += 20) {
    c.on_image(gray_msg(pattern(0.0), t), 0, 10);
    converged = c.status.mode == S::MODE_CONVERGED;
  }
  EXPECT_TRUE(converged);
  expect_zero_twist(c);
}

// The search beside the frame path (the live process's worker): while it runs, every frame is
// answered at once with a zero twist and MODE_ACQUIRING (the search held at a closed gate
// cannot end: the frame path returned without waiting for it); once it ends, the next frame is
// tracked from it. An inline search told, frame by frame, whether the live one was still
// running (what a replay reads from the recorded twists) answers every frame bit for bit alike.
TEST(Controller, TheSearchRunsBesideTheFramePathAndEveryFrameIsAnsweredMeanwhile) {
  Fixture f;
  ControllerConfig cfg = f.config;
  cfg.servo.method = Method::homography;
  const ImageView dv{f.desired.data(), W, H, W, PixelType::u8};
  Controller live(cfg, f.cam, dv, {}, Acquirer::Run::beside);
  live.acquisition_gate(false);
  std::vector<phomo::twist_t> twists;
  std::int64_t t = 1000;
  const std::vector<std::uint8_t> view = pattern(3.0);
  for (int k = 0; k < 20; ++k, t += 20) {
    live.on_image(gray_msg(view, t), 0, 10);
    twists.push_back(live.twist);
    EXPECT_EQ(live.status.mode, +S::MODE_ACQUIRING) << k;
    EXPECT_EQ(live.twist.status, 100 + S::FAULT_ACQUIRING) << k;
    expect_zero_twist(live);
    EXPECT_TRUE(live.acquiring());
  }
  EXPECT_EQ(live.status.acquisitions, 1);
  live.acquisition_gate(true);
  // the search's end is the event waited for (frames keep coming meanwhile, as from a camera)
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (std::chrono::steady_clock::now() < give_up) {
    live.on_image(gray_msg(view, t), 0, 10);
    t += 20;
    twists.push_back(live.twist);
    if (live.status.mode != S::MODE_ACQUIRING) break;
    expect_zero_twist(live);
  }
  ASSERT_NE(live.status.mode, +S::MODE_ACQUIRING) << "the search never ended";
  EXPECT_EQ(live.status.fault, +S::FAULT_NONE);
  EXPECT_EQ(live.status.mode, +S::MODE_HOMOGRAPHY);
  EXPECT_LT(live.twist.linear[0], 0.0);  // the content moved to -u: back along -x
  EXPECT_GT(live.status.acquisition_us, 0.0f);
  EXPECT_EQ(live.status.acquisitions, 1);
  for (int k = 0; k < 5; ++k, t += 20) {  // tracked from then on
    live.on_image(gray_msg(pattern(3.0 - 0.5 * k), t), 0, 10);
    twists.push_back(live.twist);
    EXPECT_EQ(live.status.mode, +S::MODE_HOMOGRAPHY) << k;
  }
  // the replay's way: the same frames, the search inline, taken where the live run took it
  Controller replay(cfg, f.cam, dv);
  t = 1000;
  for (std::size_t k = 0; k < twists.size(); ++k, t += 20) {
    const int j = static_cast<int>(k) - static_cast<int>(twists.size() - 5);
    replay.acquisition_hint(twists[k].status == 100 + S::FAULT_ACQUIRING);
    replay.on_image(gray_msg(j < 0 ? view : pattern(3.0 - 0.5 * j), t), 0, 10);
    EXPECT_EQ(replay.twist.status, twists[k].status) << k;
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(std::memcmp(&replay.twist.linear[i], &twists[k].linear[i], 8), 0) << k;
      EXPECT_EQ(std::memcmp(&replay.twist.angular[i], &twists[k].angular[i], 8), 0) << k;
    }
  }
}

// kind homography at the goal by the estimate, on a view that is not the taught one: the
// taught image with a fine checker of +-8 % over it (the alignment is the identity and its
// cells correlate, but no change of light explains it: the views do not match). Held with
// FAULT_GOAL_MISMATCH and a zero twist, frame after frame, never CONVERGED; the taught view
// again converges.
TEST(Controller, HomographyAtTheGoalOnAViewThatDoesNotMatchHolds) {
  Fixture f;
  ControllerConfig cfg = f.config;
  cfg.servo.method = Method::homography;
  cfg.converged_frames = 2;
  // the checker pulls the estimate about 1 mm and 0.05 deg on these 96 x 72 pixels (a closed
  // loop would take it to zero): a zone of ten times 1 mm and 0.1 deg holds it
  cfg.converged_pose_m = 1e-3;
  cfg.converged_pose_deg = 0.1;
  Controller c(cfg, f.cam, ImageView{f.desired.data(), W, H, W, PixelType::u8});
  std::vector<std::uint8_t> changed = f.desired;
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      std::uint8_t& p = changed[static_cast<std::size_t>(v) * W + u];
      p = static_cast<std::uint8_t>(std::clamp(std::lround(p * ((u / 3 + v / 3) % 2 ? 1.08 : 0.92)), 0L, 255L));
    }
  c.on_image(gray_msg(changed, 960), 0, 10);  // the search
  EXPECT_EQ(c.status.fault, +S::FAULT_ACQUIRING);
  for (int k = 0; k < 5; ++k) {
    c.on_image(gray_msg(changed, 1000 + 40 * k), 0, 10);
    EXPECT_EQ(c.status.fault, +S::FAULT_GOAL_MISMATCH) << "frame " << k << ": error " << c.status.error_norm;
    EXPECT_EQ(c.status.mode, +S::MODE_HOLD) << "frame " << k;
    expect_zero_twist(c);
  }
  for (int k = 0; k < 2; ++k) c.on_image(gray_msg(f.desired, 2000 + 40 * k), 0, 10);
  EXPECT_EQ(c.status.mode, +S::MODE_CONVERGED);
  EXPECT_EQ(c.status.fault, +S::FAULT_NONE);
}

// A taught view that repeats (the test pattern's top-left 24 x 24 pixels tiled): the controller's
// self-match at start finds it again a tile away (homography_self_match) and the goal is
// ambiguous; at the goal the frames are served (MODE_HOMOGRAPHY, twist status 2) with
// FAULT_AMBIGUOUS_GOAL once CONVERGED's rule holds, never MODE_CONVERGED. The pattern itself does
// not repeat (the tests above converge on it).
TEST(Controller, AGoalThatRepeatsIsServedButNeverClaimed) {
  Fixture f;
  ControllerConfig cfg = f.config;
  cfg.servo.method = Method::homography;
  cfg.converged_frames = 2;
  std::vector<std::uint8_t> tiled(f.desired.size());
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) tiled[static_cast<std::size_t>(v) * W + u] = f.desired[static_cast<std::size_t>(v % 24) * W + u % 24];
  Controller plain(cfg, f.cam, ImageView{f.desired.data(), W, H, W, PixelType::u8});
  EXPECT_FALSE(plain.model().homography.ambiguous);
  Controller c(cfg, f.cam, ImageView{tiled.data(), W, H, W, PixelType::u8});
  ASSERT_TRUE(c.self_match().ok);
  ASSERT_TRUE(c.model().homography.ambiguous) << "residual " << c.self_match().residual;
  c.on_image(gray_msg(tiled, 1000), 0, 10);  // the search
  EXPECT_EQ(c.status.fault, +S::FAULT_ACQUIRING);
  int ambiguous = 0;
  for (int k = 0; k < 6; ++k) {
    c.on_image(gray_msg(tiled, 1040 + 40 * k), 0, 10);
    EXPECT_NE(c.status.mode, +S::MODE_CONVERGED) << "frame " << k;
    EXPECT_EQ(c.status.mode, +S::MODE_HOMOGRAPHY) << "frame " << k << ": fault " << c.status.fault;
    if (c.status.fault == S::FAULT_AMBIGUOUS_GOAL) {
      ++ambiguous;
      EXPECT_EQ(c.twist.status, kTwistDegraded);
    }
  }
  EXPECT_GE(ambiguous, 4);  // from the second served frame on (converged_frames 2)
}

// The CONVERGED rule over frames (the controller's and phomo-study's): a camera at rest whose
// estimate jitters with the images' noise (+-30 um a frame about a true 3 um, each frame
// above the 20 um threshold) is judged on the mean of the last frames, and converges; a camera
// still approaching (60 um down to 6 um in 10 frames, every frame inside the zone) does not
// until it rests; a frame whose views do not
// match (or that is no servo step) starts the count again; the moment kinds keep the per-frame
// threshold.
TEST(Config, ConvergenceIsJudgedOnTheMeanOfTheLastFrames) {
  ControllerConfig c = load_config("");
  c.converged_frames = 10;
  Fixture f;
  ServoConfig sc = c.servo;
  sc.method = Method::homography;
  const ServoModel model = make_servo_model(f.cam, sc, ImageView{f.desired.data(), W, H, W, PixelType::u8});
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> jitter(-30e-6, 30e-6);
  auto step = [&](double offset_m, bool matched = true) {
    StepResult r;
    r.alignment.ok = r.alignment.verified = true;
    r.alignment.matched = matched;
    r.s = FeatureVector::Zero();
    // a jitter of which every frame's norm exceeds 20 um, about the offset along x
    r.s(0) = (offset_m + (jitter(rng) >= 0 ? 25e-6 : -25e-6) + 0.2 * jitter(rng)) / model.config.z_star;
    r.s(1) = jitter(rng) / model.config.z_star;
    r.estimate = r.s.head<6>();  // the homography's features are its estimate
    return r;
  };
  ConvergenceJudge j;
  int first = -1;
  for (int k = 0; k < 60 && first < 0; ++k) {
    const StepResult r = step(3e-6);
    ASSERT_GT(r.s.head<3>().norm() * model.config.z_star, c.converged_pose_m);
    if (j.update(c, model, r)) first = k;
  }
  EXPECT_GE(first, 9) << "not before converged_frames frames";
  EXPECT_LT(first, 60) << "at rest within 3 um, the jittering estimate never converged";
  // an unmatched frame: the count starts again
  EXPECT_FALSE(j.update(c, model, step(3e-6, false)));
  int again = 0;
  while (!j.update(c, model, step(3e-6)) && again < 60) ++again;
  EXPECT_GE(again, 9);
  // approaching inside the zone: from 60 um down to 6 um in 10 frames, every frame qualifying
  // (within 5 x 20 um with its jitter: 91 um at most), the mean 33 um: not yet
  ConvergenceJudge moving;
  bool claimed = false;
  for (int k = 0; k < 10; ++k) claimed |= moving.update(c, model, step(60e-6 * (10 - k) / 10.0));
  EXPECT_FALSE(claimed);
  // and the same frames at rest at 3 um afterwards: the window forgets the approach
  int rest = 0;
  while (!moving.update(c, model, step(3e-6)) && rest < 60) ++rest;
  EXPECT_LT(rest, 60);
  // the moment kinds: the per-frame error threshold, converged_frames in a row
  ServoConfig mc = c.servo;
  mc.method = Method::moments;
  const ServoModel mm = make_servo_model(f.cam, mc, ImageView{f.desired.data(), W, H, W, PixelType::u8});
  ConvergenceJudge jm;
  StepResult small;
  small.error_norm = 0.5 * c.converged_error;
  for (int k = 0; k < 9; ++k) EXPECT_FALSE(jm.update(c, mm, small)) << k;
  EXPECT_TRUE(jm.update(c, mm, small));
}

// A tracked frame whose near start does not verify (a view half covered by a grey card) is not
// run again coarse to fine on the frame path: that run goes beside it like a search
// (MODE_ACQUIRING, an acquisition counted), and the frame after it is refused when it did not
// verify either, then searched afresh. The frame path of a refused frame is the near start
// alone. At 320 x 240 the pyramid has levels above the near start (96 x 72 has not).
TEST(Controller, ATrackedFrameThatDoesNotVerifyIsRunFromTheTopBesideTheFramePath) {
  constexpr int w = 320, h = 240;
  ControllerConfig cfg = load_config("");
  const Intrinsics cam = intrinsics_from_fovy(w, h, 45.0);
  const std::vector<std::uint8_t> taught = test::pattern(w, h, 0.0);
  Controller c(cfg, cam, ImageView{taught.data(), w, h, w, PixelType::u8});
  std::int64_t t = 0;
  auto feed = [&](const std::vector<std::uint8_t>& px) {
    t += 33333;
    c.on_image(test::gray_message(w, h, px, t), 0, 10);
  };
  feed(test::pattern(w, h, 2.0));
  ASSERT_EQ(c.status.mode, +S::MODE_ACQUIRING);
  feed(test::pattern(w, h, 2.0));
  ASSERT_EQ(c.status.mode, +S::MODE_HOMOGRAPHY);
  ASSERT_EQ(c.status.acquisitions, 1);
  std::vector<std::uint8_t> covered = test::pattern(w, h, 2.0);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w * 3 / 5; ++u) covered[static_cast<std::size_t>(v) * w + u] = 128;
  feed(covered);
  EXPECT_EQ(c.status.mode, +S::MODE_ACQUIRING) << fault_name(c.status.fault);
  EXPECT_EQ(c.status.acquisitions, 2);
  expect_zero_twist(c);
  feed(covered);  // the run from the top did not verify either: refused, searched afresh
  EXPECT_EQ(c.status.fault, +S::FAULT_NOT_ALIGNED);
  EXPECT_EQ(c.status.acquisitions, 3);
  expect_zero_twist(c);
  feed(test::pattern(w, h, 2.0));  // that search was on the covered view: refused
  feed(test::pattern(w, h, 2.0));  // the view found again
  EXPECT_EQ(c.status.mode, +S::MODE_HOMOGRAPHY) << fault_name(c.status.fault);
}
