// phomo-ctl: the controller process. Camera frames in (PHOMO_IMAGE), camera twists out
// (PHOMO_TWIST) within a per-frame deadline, state on PHOMO_STATUS; teach and replay modes.
#include <malloc.h>
#include <pthread.h>
#include <sched.h>
#include <unistd.h>
#include <sys/mman.h>

#include <array>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstring>
#include <set>
#include <functional>
#include <random>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <lcm/lcm-cpp.hpp>
#include <nlohmann/json.hpp>
#include <thread>

#include "alloc_counter.hpp"
#include "atomic_file.hpp"
#include "camera_file.hpp"
#include "cli.hpp"
#include "config.hpp"
#include "controller.hpp"
#include "image_stamp.hpp"
#include "event_log.hpp"
#include "phomo/config_t.hpp"
#include "png_file.hpp"
#include "systemd_unit.hpp"  // generated from firmware/install/phomo-ctl.service.in
#include "moment_features.hpp"
#include "tune.hpp"

using namespace phomo;

static const char* kUsage =
    "phomo-ctl [--config FILE] [--desired DIR] [--camera CAM.yml] [--lcm-url URL] "
    "[--teach DIR] [--replay IN.lcmlog --out OUT.lcmlog] [--inject-delay-ms MS [--inject-every N] [--inject-count K]] "
    "[--print-default-config]";

namespace {

// Encodes into a buffer kept across frames and publishes the bytes: LCM's C++ publish of a
// message object allocates its encoding buffer every call.
struct Publisher {
  lcm::LCM* lc;
  std::vector<std::uint8_t> buf = std::vector<std::uint8_t>(1 << 16);
  template <typename M>
  void operator()(const std::string& channel, const M& m) {
    const int n = m.getEncodedSize();
    if (static_cast<std::size_t>(n) > buf.size()) buf.resize(n);
    m.encode(buf.data(), 0, n);
    lc->publish(channel, buf.data(), static_cast<unsigned>(n));
  }
};

std::atomic<bool> g_stop{false};
constexpr const char* kConfigChannel = "PHOMO_CONFIG";
constexpr const char* kDesiredChannel = "PHOMO_DESIRED";
void on_signal(int) { g_stop = true; }

std::int64_t now_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// Before any thread exists (LCM's receive thread is glib's, created with default attributes):
// one malloc arena for every thread (glibc reserves 64 MiB for each new one, which mlockall
// would count), and 512 KiB thread stacks instead of RLIMIT_STACK's 8 MiB (LCM's thread
// waits in select and copies datagrams; the controller runs on the main thread).
void memory_setup() {
  mallopt(M_ARENA_MAX, 1);
  pthread_attr_t attr;
  if (pthread_attr_init(&attr) == 0) {
    pthread_attr_setstacksize(&attr, 512 * 1024);
    pthread_setattr_default_np(&attr);
    pthread_attr_destroy(&attr);
  }
}

void realtime_setup(const ControllerConfig& c) {
  if (c.mlockall && mlockall(MCL_CURRENT | MCL_FUTURE) != 0)
    std::fprintf(stderr, "phomo-ctl: warning: mlockall not permitted (%s); running unlocked\n", std::strerror(errno));
  if (c.rt_priority > 0) {
    sched_param p{};
    p.sched_priority = c.rt_priority;
    if (sched_setscheduler(0, SCHED_FIFO, &p) != 0)
      std::fprintf(stderr, "phomo-ctl: warning: SCHED_FIFO %d not permitted (%s); normal scheduling\n", c.rt_priority,
                   std::strerror(errno));
  }
  if (c.cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(c.cpu, &set);
    if (sched_setaffinity(0, sizeof set, &set) != 0)
      std::fprintf(stderr, "phomo-ctl: warning: cannot pin to CPU %d (%s)\n", c.cpu, std::strerror(errno));
  }
}

// LCM gives no authentication: any process that reaches the multicast group may publish.
// A ttl above 0 lets datagrams leave the host; say so at start.
void warn_if_routed(const std::string& url) {
  const auto at = url.find("ttl=");
  if (at == std::string::npos) return;  // LCM's default ttl is 0
  if (std::atoi(url.c_str() + at + 4) > 0)
    std::fprintf(stderr, "phomo-ctl: warning: %s has ttl > 0: commands and images leave this host, and any host on the "
                         "network can publish twists (docs/deployment.md, threat model)\n", url.c_str());
}

struct Setup {
  ControllerConfig config;
  Intrinsics camera;
  RemapModel undistort;  // empty without lens distortion
  GrayImage desired;
};

// Resolves the camera and the desired image; every failure names what is missing.
Setup resolve(ControllerConfig config) {
  Setup s;
  if (config.desired_dir.empty())
    throw std::runtime_error(config.source + ": desired: no taught directory (set desired, or pass --desired DIR)");
  const std::string img = config.desired_dir + "/desired.png";
  if (!std::ifstream(img).good()) throw std::runtime_error(config.source + ": desired: " + img + " does not exist");
  apply_goal_depth(config);  // the taught directory's goal.yml, or the configuration's zstar; neither: refused
  if (config.camera_file.empty()) config.camera_file = config.desired_dir + "/camera.yml";
  const Calibration cal = load_calibration(config.camera_file);
  s.camera = cal.camera;
  if (cal.distorted()) {
    s.undistort = undistort_model(cal);
    std::fprintf(stderr, "phomo-ctl: %s: lens distortion (%zu coefficients): frames are undistorted to its K\n",
                 config.camera_file.c_str(), cal.distortion.size());
  }
  s.desired = read_png_gray(img);
  if (s.desired.width != s.camera.width || s.desired.height != s.camera.height)
    throw std::runtime_error(img + ": size does not match " + config.camera_file);
  if (config.auto_shift) {  // phomo-tune's conditioning criterion on the desired image
    Weight w = config.servo.weight;
    if (w.kind != WeightKind::none && w.a == 0.0) w.a = weight_a_for_border(w.kind, w.K, config.border, s.camera.r_border());
    FeatureParams fp = config.servo.features;
    fp.z_star = config.servo.z_star;
    MomentFeatureModel fm = make_moment_feature_model(s.camera, w, fp);
    MomentFeatureData fd = make_moment_feature_data(fm);
    compute_moments(fm.moments, fd.moments, s.desired.view());
    fm.features.a_star = fd.moments.m[0];
    evaluate_interaction(fm.interaction, fd.moments.m.data(), Plane::parallel(fp.z_star), fd.Lm.data());
    const TuneResult t = tune_shift_angles(fm.features, fd.moments.m.data(), fd.Lm.data(), 360);
    config.servo.features.d1 = t.d1_joint * M_PI / 180.0;
    config.servo.features.d2 = t.d2_joint * M_PI / 180.0;
    std::fprintf(stderr, "phomo-ctl: shift angles (%d, %d) deg: cond %.3g (default %.3g)\n", t.d1_joint, t.d2_joint,
                 t.condition_joint, t.condition_default);
  }
  s.config = config;
  return s;
}

// The taught view's self-match, said at start when the search finds the taught image elsewhere
// in itself (a periodic or symmetric target)
void report_self_match(const Controller& ctl) {
  const HomographyResult& r = ctl.self_match();
  if (!r.ok) return;
  const SelfMatchPlace p = self_match_place(ctl.model().homography, r);
  std::fprintf(stderr,
               "phomo-ctl: the taught view matches itself %.0f, %.0f pixels (finest level, %d wide) from the goal, turned "
               "%.1f deg (residual %.2f, noise %.2f): %s\n",
               p.u, p.v, ctl.model().homography.levels[0].camera.width, p.rotation_deg, r.residual, r.noise_residual,
               ctl.model().homography.ambiguous
                   ? "a rest there looks like the goal, so CONVERGED is never claimed (FAULT_AMBIGUOUS_GOAL); "
                     "teach on a view that does not repeat within the search's range for a claim"
                   : "a rest there does not match the goal within the images' noise (held as FAULT_GOAL_MISMATCH)");
}

int run_live(const Setup& s, double inject_ms, int inject_every, long inject_count) {
  const ControllerConfig& c = s.config;
  // the homography's search for the taught image on a worker beside the frame path
  Controller ctl(c, s.camera, s.desired.view(), s.undistort, Acquirer::Run::beside);
  report_self_match(ctl);
  const std::int64_t instance = static_cast<std::int64_t>(random_source_id());  // never 0
  ctl.set_instance(instance);
  lcm::LCM lc(c.lcm_url);
  if (!lc.good()) throw std::runtime_error("LCM: cannot open " + c.lcm_url);
  warn_if_routed(c.lcm_url);
  Publisher publish{&lc};
  bot_core::image_t msg;  // decoded into in place: buffers are reused frame to frame
  msg.data.reserve(static_cast<std::size_t>(s.camera.width) * s.camera.height * 4);
  msg.metadata.reserve(16);
  std::vector<bot_core::image_metadata_t> spare;
  spare.reserve(16);
  std::int64_t last_image = now_us(), last_watchdog = 0;
  long frames = 0;
  std::size_t lcm_allocs = 0;
  struct Handler {
    Controller* ctl;
    Publisher* publish;
    const ControllerConfig* c;
    bot_core::image_t* msg;
    std::int64_t* last_image;
    long* frames;
    std::size_t* lcm_allocs;
    double inject_ms;
    int inject_every;
    long inject_count;
    std::int64_t max_data;  // the largest image this camera can send: 4 bytes a pixel, padded rows
    std::vector<bot_core::image_metadata_t>* spare;  // metadata entries kept across frames
    bool flange;  // also publish the flange twist
    long injected = 0;
    // The newest message heard and not yet served (the loop drains what is waiting first: after
    // a pause, a flood or a burst only the newest is served, the others counted as dropped).
    std::vector<std::uint8_t> pending{};
    std::size_t pending_size = 0;
    std::int64_t pending_arrival = 0;
    bool has_pending = false, pending_too_large = false;
    std::int64_t dropped = 0;
    void on(const lcm::ReceiveBuffer* rbuf, const std::string&) {
      if (has_pending) ++dropped;
      has_pending = true;
      pending_arrival = now_us();
      pending_too_large = rbuf->data_size > pending.size();
      pending_size = pending_too_large ? 0 : rbuf->data_size;
      if (!pending_too_large) std::memcpy(pending.data(), rbuf->data, pending_size);
    }
    void serve() {
      if (!has_pending) return;
      has_pending = false;
      if (dropped > 0) ctl->dropped(dropped);
      dropped = 0;
      const std::int64_t arrival = pending_arrival;
      // this thread's allocations only: LCM's receive thread allocates on its own
      const std::size_t a0 = test::alloc_count_this_thread();
      const int n = !pending_too_large && decode_image_message(pending.data(), static_cast<int>(pending_size), max_data, msg, spare)
                        ? 0
                        : -1;
      if (n >= 0) *last_image = arrival;  // a corrupt stream does not feed the watchdog
      const std::int64_t decoded = now_us();
      if (n < 0) {
        ctl->on_decode_error(arrival);
      } else {
        ctl->on_image(*msg, arrival, decoded);
        ctl->status.step_us = static_cast<float>(now_us() - decoded);
      }
      ++*frames;
      // warm-up frames may grow buffers; from the 3rd frame on, count what the path allocates
      if (*frames > 2) ctl->allocations += static_cast<std::int64_t>(test::alloc_count_this_thread() - a0);
      // debug: a delay inside the per-frame path, on every n-th frame (and only the first
      // inject_count of those when given), to test the deadline logic
      const bool pick = inject_every <= 1 || *frames % inject_every == 0;
      if (inject_ms > 0 && pick && (inject_count < 0 || injected < inject_count)) {
        ++injected;
        std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(inject_ms));
      }
      const std::size_t b0 = test::alloc_count_this_thread();
      if (ctl->twist_due) {  // a stale frame gets its status only
        // utime: the publication time (the step filled it with the frame's decode time)
        const std::int64_t out_us = now_us();
        ctl->twist.utime = ctl->flange_twist.utime = ctl->status.utime = out_us;
        ctl->expire_if_old(arrival, out_us);  // stopped or starved since its checks: no motion on it
        (*publish)(c->twist_channel, ctl->twist);
        ctl->published(arrival, now_us());
        if (flange) (*publish)(c->flange_twist_channel, ctl->flange_twist);
      }
      (*publish)(c->status_channel, ctl->status);
      if (*frames > 2) *lcm_allocs += test::alloc_count_this_thread() - b0;
    }
  } handler{&ctl, &publish, &c, &msg, &last_image, &frames, &lcm_allocs, inject_ms, inject_every, inject_count,
            8ll * s.camera.width * s.camera.height + 4096, &spare,
            c.has_hand_eye && !c.flange_twist_channel.empty()};
  handler.pending.assign(static_cast<std::size_t>(handler.max_data) + 65536, 0);  // the image and its metadata
  lc.subscribe(c.image_channel, &Handler::on, &handler);
  // our own output channel: a twist there from another instance is a second controller
  struct Output {
    Controller* ctl;
    phomo::twist_t t{};
    void on(const lcm::ReceiveBuffer* rbuf, const std::string&) {
      if (t.decode(rbuf->data, 0, static_cast<int>(rbuf->data_size)) >= 0) {
        const std::int64_t before = ctl->foreign_twists;
        ctl->on_output_twist(t, now_us());
        if (ctl->foreign_twists == 1 && before == 0)
          std::fprintf(stderr, "phomo-ctl: another publisher (instance %016llx) on the twist channel: holding zero twists "
                               "(FAULT_FOREIGN_PUBLISHER) until it stops\n",
                       static_cast<unsigned long long>(t.instance));
      }
    }
  } output{&ctl};
  output.t.frame_id.reserve(32);
  lc.subscribe(c.twist_channel, &Output::on, &output);
  realtime_setup(c);
  test::alloc_counting(true);
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  std::fprintf(stderr, "phomo-ctl: %s, %d DOF, listening on %s (%s), instance %016llx\n", method_name(c.servo.method),
               [&] {  // the DOF the task drives
                 std::array<int, 6> cols{};
                 return task_columns(c.servo, &cols);
               }(), c.image_channel.c_str(), c.lcm_url.c_str(),
               static_cast<unsigned long long>(instance));
  // The configuration and the taught image for loggers and monitors, at start and at a
  // low rate after (0, 0.5, 1, 2 s, then every 5 s), between frames, never inside one.
  phomo::config_t cfg_msg{};
  cfg_msg.instance = instance;
  cfg_msg.source = c.source;
  cfg_msg.text = c.text;
  cfg_msg.settings_json = settings_json(c);
  cfg_msg.desired_dir = c.desired_dir;
  cfg_msg.camera_file = c.camera_file;
  bot_core::image_t desired_msg{};
  {
    const ImageView v = s.desired.view();
    const int bpp = v.type == PixelType::u16 ? 2 : 1;
    desired_msg.width = v.width;
    desired_msg.height = v.height;
    desired_msg.row_stride = v.width * bpp;
    desired_msg.pixelformat = bpp == 2 ? static_cast<std::int32_t>(bot_core::image_t::PIXEL_FORMAT_LE_GRAY16)
                                       : static_cast<std::int32_t>(bot_core::image_t::PIXEL_FORMAT_GRAY);
    desired_msg.data.resize(static_cast<std::size_t>(desired_msg.row_stride) * v.height);
    for (int y = 0; y < v.height; ++y)
      std::memcpy(desired_msg.data.data() + static_cast<std::size_t>(y) * desired_msg.row_stride, v.row(y),
                  static_cast<std::size_t>(desired_msg.row_stride));
    desired_msg.size = static_cast<std::int32_t>(desired_msg.data.size());
    desired_msg.nmetadata = 0;
  }
  const std::int64_t t_start = now_us();
  int announced = 0;
  auto announce = [&](std::int64_t t) {
    static const std::int64_t at_us[] = {0, 500000, 1000000, 2000000};
    const std::int64_t due = announced < 4 ? at_us[announced] : 2000000 + 5000000ll * (announced - 3);
    if (t - t_start < due) return;
    cfg_msg.utime = t;
    desired_msg.utime = t;
    publish(kConfigChannel, cfg_msg);
    publish(kDesiredChannel, desired_msg);
    ++announced;
  };
  const int wd_ms = static_cast<int>(c.watchdog_ms);
  while (!g_stop) {
    if (lc.handleTimeout(std::min(wd_ms, 500)) > 0) {
      // what else is waiting, at once: the newest frame is served, the rest dropped (bounded:
      // a flood faster than this loop still gets a frame served every kMaxDrain messages)
      constexpr int kMaxDrain = 256;
      for (int k = 0; k < kMaxDrain && lc.handleTimeout(0) > 0; ++k) {
      }
      handler.serve();
    }
    const std::int64_t t = now_us();
    announce(t);
    if (t - last_image > c.watchdog_ms * 1e3 && t - last_watchdog > c.watchdog_ms * 1e3) {
      ctl.on_watchdog(t);
      publish(c.twist_channel, ctl.twist);
      if (handler.flange) publish(c.flange_twist_channel, ctl.flange_twist);
      publish(c.status_channel, ctl.status);
      last_watchdog = t;
    }
  }
  ctl.on_shutdown(now_us());
  publish(c.twist_channel, ctl.twist);
  if (handler.flange) publish(c.flange_twist_channel, ctl.flange_twist);
  publish(c.status_channel, ctl.status);
  std::fprintf(stderr,
               "phomo-ctl: stopped after %ld frames; per-frame path allocations %lld, LCM publish allocations %zu, foreign "
               "twists %lld, frames from a second camera %lld, dropped for a newer one %lld, refused as old %lld\n",
               frames, static_cast<long long>(ctl.allocations), lcm_allocs, static_cast<long long>(ctl.foreign_twists),
               static_cast<long long>(ctl.status.foreign_images), static_cast<long long>(ctl.status.frames_dropped),
               static_cast<long long>(ctl.status.old_frames));
  return 0;
}

int run_replay(const Setup& s, const std::string& in_path, const std::string& out_path) {
  const ControllerConfig& c = s.config;
  Controller ctl(c, s.camera, s.desired.view(), s.undistort);
  LogReader in(in_path);  // reads past damage, and says where
  // written aside and renamed when complete: a killed replay leaves no half log under the name
  const std::string part = out_path + ".part";
  bot_core::image_t msg;
  long images = 0, recorded = 0, same = 0;
  std::vector<phomo::twist_t> live;  // the recorded twists, to compare with
  std::vector<phomo::twist_t> replayed;
  // The frames the live run answered while its search (beside the frame path) was still
  // under way, by their image time: the replay's search runs inline, and its result is taken
  // at the frame the live run took it, so that every frame is answered as it was.
  // What else of the live run depended on its machine's timing, taken from its twists the same
  // way: the frames it held for a run of deadline misses (held again), and the frames it never
  // answered, dropped for a newer one waiting (dropped again; a log without twists: none).
  std::set<std::int64_t> live_searching, live_deadline, live_answered;
  {
    LogReader first(in_path);
    LogRecord ev;
    phomo::twist_t t;
    while (first.next(&ev)) {
      if (ev.channel != c.twist_channel || t.decode(ev.data.data(), 0, static_cast<int>(ev.data.size())) < 0) continue;
      live_answered.insert(t.image_utime);
      if (t.status == twist_fault(phomo::status_t::FAULT_ACQUIRING)) live_searching.insert(t.image_utime);
      if (t.status == twist_fault(phomo::status_t::FAULT_DEADLINE)) live_deadline.insert(t.image_utime);
    }
  }
  long dropped_live = 0;
  {
    lcm::LogFile out(part, "w");
    if (!out.good()) throw std::runtime_error(part + ": cannot write log");
    std::vector<std::uint8_t> buf;
    auto write = [&](const std::string& channel, std::int64_t t, const auto& m) {
      buf.resize(m.getEncodedSize());
      m.encode(buf.data(), 0, static_cast<int>(buf.size()));
      lcm::LogEvent ev{};
      ev.timestamp = t;
      ev.channel = channel;
      ev.datalen = static_cast<std::int32_t>(buf.size());
      ev.data = buf.data();
      if (out.writeEvent(&ev) != 0) throw std::runtime_error(part + ": write failed");
    };
    const std::int64_t max_data = 8ll * s.camera.width * s.camera.height + 4096;
    LogRecord ev;
    while (in.next(&ev)) {
      const int n = static_cast<int>(ev.data.size());
      if (ev.channel == c.twist_channel) {
        phomo::twist_t t;
        if (t.decode(ev.data.data(), 0, n) >= 0) live.push_back(t);
        continue;
      }
      if (ev.channel != c.image_channel) continue;
      const std::int64_t t = ev.timestamp;
      if (!decode_image_message(ev.data.data(), n, max_data, &msg)) {
        ctl.on_decode_error(t);
      } else if (!live_answered.empty() && live_answered.count(msg.utime) == 0) {
        ++dropped_live;  // the live run dropped it for a newer frame
        continue;
      } else {
        ctl.acquisition_hint(live_searching.count(msg.utime) > 0);
        ctl.deadline_hint(live_deadline.count(msg.utime) > 0);
        ctl.on_image(msg, t, t);
      }
      ++images;
      if (ctl.twist_due) {
        write(c.twist_channel, t, ctl.twist);
        replayed.push_back(ctl.twist);
      }
      write(c.status_channel, t, ctl.status);
    }
  }
  std::error_code ec;
  std::filesystem::rename(part, out_path, ec);
  if (ec) throw std::runtime_error(out_path + ": cannot rename " + part + " (" + ec.message() + ")");
  // compare with the recorded twists by the image they answer
  std::size_t j = 0;
  for (const auto& r : replayed) {
    while (j < live.size() && live[j].image_utime != r.image_utime) ++j;
    if (j == live.size()) break;
    ++recorded;
    const auto& l = live[j];
    bool eq = l.status == r.status && l.image_seq == r.image_seq;
    for (int i = 0; i < 3; ++i) eq = eq && std::memcmp(&l.linear[i], &r.linear[i], 8) == 0 && std::memcmp(&l.angular[i], &r.angular[i], 8) == 0;
    same += eq;
    ++j;
  }
  nlohmann::ordered_json dmg = nlohmann::ordered_json::array();
  for (const auto& d : in.damage()) dmg.push_back({{"offset", d.offset}, {"skipped_bytes", d.skipped}, {"error", d.what}});
  nlohmann::ordered_json o{{"images", images},
                           {"dropped_as_live", dropped_live},
                           {"held_for_deadline_as_live", static_cast<long>(live_deadline.size())},
                           {"recorded_twists_matched", recorded},
                           {"bit_identical", same},
                           {"events_read", in.events()},
                           {"damaged_regions", in.damage().size()},
                           {"skipped_bytes", in.skipped_bytes()},
                           {"damage", dmg}};
  std::printf("%s\n", o.dump(2).c_str());
  for (const auto& d : in.damage())
    std::fprintf(stderr, "phomo-ctl: %s: damaged at byte %lld (%s): skipped %lld bytes\n", in_path.c_str(),
                 static_cast<long long>(d.offset), d.what.c_str(), static_cast<long long>(d.skipped));
  if (recorded > 0 && same != recorded) return 4;
  return in.damage().empty() ? 0 : 3;  // 3: replayed what was readable; the log is damaged
}

// Teach: the average of teach_frames consecutive frames of one size. With a camera file,
// frames of another size are refused; without one, the size comes from the frames
// themselves, judged on their own layout before anything is allocated, and a change of
// size restarts the average (a stray frame does not fix the camera). The directory is
// built aside and renamed into place: a killed or failed teach leaves the old one whole.
int run_teach(ControllerConfig c, const std::string& dir) {
  lcm::LCM lc(c.lcm_url);
  if (!lc.good()) throw std::runtime_error("LCM: cannot open " + c.lcm_url);
  Intrinsics cam;
  const bool fixed_cam = !c.camera_file.empty();
  bool have_cam = fixed_cam;
  Calibration cal;
  RemapModel undistort;  // a distorted camera: the taught image is the undistorted average
  RemapData undistorted;
  if (fixed_cam) {
    cal = load_calibration(c.camera_file);
    cam = cal.camera;
    if (cal.distorted()) {
      undistort = undistort_model(cal);
      undistorted = make_remap_data(undistort);
    }
  }
  constexpr std::int64_t kMaxTeachPixels = 1ll << 26;  // 8192 x 8192
  std::vector<double> acc;
  PixelType type = PixelType::u8;
  int got = 0, refused = 0, restarts = 0;
  bot_core::image_t msg;
  std::vector<std::uint8_t> g8;
  std::vector<std::uint16_t> g16;
  auto refuse = [&](const char* why) {
    if (refused++ < 10) std::fprintf(stderr, "phomo-ctl: teach: frame refused (%s)\n", why);
  };
  struct H {
    std::function<void(const lcm::ReceiveBuffer*)> f;
    void on(const lcm::ReceiveBuffer* b, const std::string&) { f(b); }
  } h{[&](const lcm::ReceiveBuffer* b) {
    if (got >= c.teach_frames) return;
    if (!decode_image_message(static_cast<const std::uint8_t*>(b->data), static_cast<int>(b->data_size), 1ll << 28, &msg))
      return refuse(fault_name(phomo::status_t::FAULT_DECODE));
    std::int32_t code = 0;
    if (image_layout(msg, &code) == 0) return refuse(fault_name(code));
    if (static_cast<std::int64_t>(msg.width) * msg.height > kMaxTeachPixels) return refuse("size: over 8192 x 8192 pixels");
    if (!fixed_cam && (!have_cam || msg.width != cam.width || msg.height != cam.height)) {
      if (have_cam) {
        std::fprintf(stderr, "phomo-ctl: teach: frame size changed from %d x %d to %d x %d: the average restarts\n",
                     cam.width, cam.height, msg.width, msg.height);
        ++restarts;
      }
      cam = intrinsics_from_fovy(msg.width, msg.height, 45.0);  // the simulator's default optics
      have_cam = true;
      got = 0;
      acc.assign(static_cast<std::size_t>(cam.width) * cam.height, 0.0);
      g8.assign(acc.size(), 0);
      g16.assign(acc.size(), 0);
    }
    if (g8.size() != static_cast<std::size_t>(cam.width) * cam.height) {
      acc.assign(static_cast<std::size_t>(cam.width) * cam.height, 0.0);
      g8.assign(acc.size(), 0);
      g16.assign(acc.size(), 0);
    }
    ImageView v;
    if (!image_view_of(msg, cam, g8, g16, &v, &code)) return refuse(fault_name(code));
    if (!undistort.empty() && !remap(undistort, undistorted, v, &v)) return refuse("layout");
    if (const std::int32_t e = exposure_fault(v); e != 0) return refuse(fault_name(e));
    if (got > 0 && v.type != type) {
      std::fprintf(stderr, "phomo-ctl: teach: pixel depth changed: the average restarts\n");
      std::fill(acc.begin(), acc.end(), 0.0);
      got = 0;
      ++restarts;
    }
    type = v.type;
    for (int y = 0; y < cam.height; ++y)
      for (int x = 0; x < cam.width; ++x) acc[static_cast<std::size_t>(y) * cam.width + x] += v.at(x, y);
    ++got;
  }};
  lc.subscribe(c.image_channel, &H::on, &h);
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  std::fprintf(stderr, "phomo-ctl: teaching: averaging %d frames from %s\n", c.teach_frames, c.image_channel.c_str());
  const auto start = std::chrono::steady_clock::now();
  while (got < c.teach_frames && !g_stop) {
    lc.handleTimeout(200);
    if (std::chrono::steady_clock::now() - start > std::chrono::seconds(30))
      throw std::runtime_error("teach: fewer than " + std::to_string(c.teach_frames) + " good frames of one size in 30 s on " +
                               c.image_channel + " (" + std::to_string(refused) + " refused, " + std::to_string(restarts) +
                               " restarts)");
  }
  if (got < c.teach_frames) return 1;
  if (!fixed_cam) std::fprintf(stderr, "phomo-ctl: no camera file: assuming a 45-degree vertical field of view\n");
  GrayImage out;
  out.width = cam.width;
  out.height = cam.height;
  out.type = type == PixelType::u16 ? PixelType::u16 : PixelType::u8;
  out.storage.assign((static_cast<std::size_t>(cam.width) * cam.height * pixel_bytes(out.type) + 1) / 2, 0);
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x) {
      const double m = std::round(acc[static_cast<std::size_t>(y) * cam.width + x] / got);
      const std::size_t i = static_cast<std::size_t>(y) * cam.width + x;
      if (out.type == PixelType::u16) out.storage[i] = static_cast<std::uint16_t>(m);
      else out.data()[i] = static_cast<std::uint8_t>(m);
    }
  write_directory_atomically(dir, [&](const std::string& tmp) {
    write_png_gray(tmp + "/desired.png", out.view());
    save_camera_file(tmp + "/camera.yml", cam, cal.distortion);  // desired.png is undistorted; live frames will be
    c.desired_dir = tmp;
    c.camera_file = tmp + "/camera.yml";
    const Setup s = resolve(c);  // the taught image must make a controller (L* conditioned) before it replaces anything
    Controller ctl(s.config, s.camera, s.desired.view(), s.undistort);
    report_self_match(ctl);
    nlohmann::ordered_json j;
    j["frames_averaged"] = got;
    j["frames_refused"] = refused;
    j["method"] = method_name(s.config.servo.method);
    if (uses_alignment(s.config.servo.method)) {  // the taught view found elsewhere in itself (homography.hpp)
      const HomographyResult& r = ctl.self_match();
      const SelfMatchPlace p = self_match_place(ctl.model().homography, r);
      j["self_match"] = {{"found", r.ok},
                         {"ambiguous", ctl.model().homography.ambiguous},
                         {"shift_px", r.ok ? std::vector<double>{p.u, p.v} : std::vector<double>{}},
                         {"level_width", ctl.model().homography.levels[0].camera.width},
                         {"rotation_deg", r.ok ? p.rotation_deg : 0.0},
                         {"residual", r.ok ? r.residual : 0.0},
                         {"noise_residual", std::isfinite(r.noise_residual) ? r.noise_residual : 0.0}};
    }
    FeatureParams fp = ctl.model().moments.features;
    std::vector<std::string> names;
    std::vector<double> values;
    for (int i = 0; i < fp.size(); ++i) {
      names.push_back(feature_name(fp, i));
      values.push_back(ctl.model().s_star[i]);
    }
    j["features"] = {{"names", names}, {"values", values}, {"a_star", fp.a_star}, {"z_star", fp.z_star},
                     {"shift_deg", {fp.d1 * 180 / M_PI, fp.d2 * 180 / M_PI}}};
    if (fp.set == FeatureSet::dof6) {  // the shift-angle criteria on the taught image (phomo-tune's), for shift: "auto"
      MomentFeatureData fd = make_moment_feature_data(ctl.model().moments);
      compute_moments(ctl.model().moments.moments, fd.moments, s.desired.view());
      evaluate_interaction(ctl.model().moments.interaction, fd.moments.m.data(), Plane::parallel(fp.z_star), fd.Lm.data());
      const TuneResult t = tune_shift_angles(fp, fd.moments.m.data(), fd.Lm.data(), 360);
      j["tune"] = {{"responsiveness_d1_deg", t.d1_responsive},
                   {"orthogonality_d2_deg", t.d2_orthogonal},
                   {"conditioning_deg", {t.d1_joint, t.d2_joint}},
                   {"condition_tuned", t.condition_joint},
                   {"condition_default", t.condition_default}};
    }
    {
      std::ofstream g(tmp + "/" + kGoalFile);
      g << goal_file_text(s.config.servo.z_star);
      g.close();
      if (!g) throw std::runtime_error(tmp + "/" + kGoalFile + ": cannot write");
    }
    std::ofstream f(tmp + "/desired.json");
    f << j.dump(2) << "\n";
    f.close();
    if (!f) throw std::runtime_error(tmp + "/desired.json: cannot write");
  });
  std::fprintf(stderr, "phomo-ctl: wrote %s/desired.png, camera.yml, goal.yml (zstar %.6g m), desired.json\n", dir.c_str(),
               c.servo.z_star);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  return cli::run("phomo-ctl", kUsage, [&]() {
    memory_setup();
    cli::Parser p("phomo-ctl", kUsage,
                  "phomo's controller: images in (PHOMO_IMAGE), a camera twist out (PHOMO_TWIST) each frame, with\n"
                  "PHOMO_STATUS; --teach records the goal, --replay reruns a log. Exit 0; 1 runtime error; 2 usage;\n"
                  "3 replay of a damaged log; 4 replay that did not reproduce every twist.");
    std::string config_path, desired, camera, url, teach, replay, out;
    double inject_ms = 0;
    int inject_every = 1;
    int inject_count = -1;
    bool print_default = false;
    p.option("--config", config_path, "controller configuration (YAML; only what differs from --print-default-config)")->type_name("FILE");
    p.option("--desired", desired, "taught directory (desired.png, camera.yml): overrides the configuration's desired")->type_name("DIR");
    p.option("--camera", camera, "camera file (OpenCV calibration YAML/XML or ROS camera_info); default DIR/camera.yml")->type_name("CAM.yml");
    p.option("--lcm-url", url, "LCM URL (default: the configuration's lcm.url)")->type_name("URL");
    p.option("--teach", teach, "record the goal: average teach.frames live frames into this directory, then exit")->type_name("DIR");
    p.option("--replay", replay, "run the per-frame code on a recorded LCM log (needs --out)")->type_name("IN.lcmlog");
    p.option("--out", out, "replay: the LCM log written with the replayed twists and statuses")->type_name("OUT.lcmlog");
    p.option("--inject-delay-ms", inject_ms, "test: sleep this long (ms) inside selected frames, to exercise the deadline");
    p.option("--inject-every", inject_every, "test: inject the delay in every N-th frame");
    p.option("--inject-count", inject_count, "test: inject the delay this many times (-1: always)");
    p.flag("--print-default-config", print_default, "print the embedded default configuration (every key) and exit");
    bool print_unit = false;
    p.flag("--print-systemd-unit", print_unit,
           "print the systemd unit for this binary where it is now (the installed one names the install prefix) and exit");
    if (!p.parse(argc, argv)) return 0;
    if (print_default) {
      std::printf("%s", default_config_yaml());
      return 0;
    }
    if (print_unit) {
      std::error_code ec;
      const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
      if (ec) throw std::runtime_error("cannot tell where phomo-ctl runs from (/proc/self/exe: " + ec.message() + ")");
      const std::string prefix = exe.parent_path().parent_path().string();
      std::string unit = kSystemdUnit;
      for (std::size_t at; (at = unit.find("@PREFIX@")) != std::string::npos;) unit.replace(at, 8, prefix);
      std::printf("%s", unit.c_str());
      return 0;
    }
    if (!replay.empty() && out.empty()) throw cli::UsageError("--replay needs --out OUT.lcmlog");
    if (!teach.empty() && !replay.empty()) throw cli::UsageError("give --teach or --replay, not both");
    ControllerConfig c = load_config(config_path);
    if (!desired.empty()) c.desired_dir = desired;
    if (!camera.empty()) c.camera_file = camera;
    if (!url.empty()) c.lcm_url = url;
    if (!teach.empty()) {
      if (!c.zstar_given)
        throw std::runtime_error(c.source + ": teaching needs the goal depth: set control.zstar, the camera's distance to "
                                 "the target plane at this pose (m: a tape, the robot's kinematics, or the calibration "
                                 "target's pose); it is recorded with the taught image (goal.yml), and a wrong one scales "
                                 "the approach (twice the depth, twice the speed)");
      return run_teach(c, teach);
    }
    const Setup s = resolve(c);
    if (!replay.empty()) return run_replay(s, replay, out);
    return run_live(s, inject_ms, inject_every, inject_count);
  });
}
