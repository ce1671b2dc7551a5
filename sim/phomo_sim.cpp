// phomo-sim: the MuJoCo plant. Renders snapshots, benchmarks the renderer, and closes
// the loop over LCM: lockstep (frame k, wait for its twist, advance dt, render k+1) or
// real time (wall clock, camera at 1/dt, latest twist, watchdog).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <thread>

#include "bridge.hpp"
#include "image_stamp.hpp"
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "atomic_file.hpp"
#include "camera_file.hpp"
#include "cli.hpp"
#include "config.hpp"  // goal_file_text
#include "scene.hpp"
#include "world.hpp"

using namespace phomo;

static const char* kUsage =
    "phomo-sim [--scene FILE] [--lockstep | --realtime] [--frames N] [--timeout S] [--watchdog S] "
    "[--lcm-url URL] [--stop-on-converged] [--snapshot OUT.png [--pose tx,ty,tz,rx,ry,rz | --at start|desired]] "
    "[--render-bench [--json]] "
    "[--print-default-scene]";

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

double rotation_deg(const Pose& a, const Pose& b) {
  return theta_u_from_rotation(a.R * b.R.transpose()).norm() * 180.0 / M_PI;
}
double translation_m(const Pose& a, const Pose& b) { return (a.inverse().t - b.inverse().t).norm(); }

Pose pose_of(const std::array<double, 6>& a) {
  Vector6d v;
  for (int i = 0; i < 6; ++i) v[i] = a[i];
  return pose_from_vector(v);
}

// Runs the loop over LCM; returns the process exit code.
int run_loop(sim::World& world, bool lockstep, long frames, double timeout_s, double watchdog_s, const std::string& url,
             bool stop_on_converged) {
  const sim::Scene& sc = world.scene();
  sim::Channels channels;
  const bool by_flange = sc.command == "flange";
  if (by_flange) channels.twist = "PHOMO_FLANGE_TWIST";
  sim::Bridge bridge(url, channels, sc.width, sc.height);
  // a flange command moves the camera through the hand-eye transform (the same library
  // function the controller maps with, inverted)
  const Pose cMe = pose_of(sc.hand_eye).inverse();
  const Pose desired = pose_of(sc.desired);
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  cv::Mat gray;
  Vector6d applied = Vector6d::Zero();
  long k = 0, dropped = 0, nonfinite = 0, expired = 0;
  const auto t_start = std::chrono::steady_clock::now();
  auto last_twist_time = t_start;
  Vector6d latest = Vector6d::Zero();
  const std::int64_t dt_us = static_cast<std::int64_t>(std::llround(sc.dt * 1e6));
  for (; (frames < 0 || k < frames) && !g_stop; ++k) {
    const std::int64_t utime = lockstep ? (k + 1) * dt_us
                                        : std::chrono::duration_cast<std::chrono::microseconds>(
                                              std::chrono::steady_clock::now().time_since_epoch()).count();
    const bool drop = sc.faults.drop_every > 0 && (k + 1) % sc.faults.drop_every == 0;
    if (!drop) {
      world.render(gray, k);
      if (sc.faults.latency_ms > 0) std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(sc.faults.latency_ms));
      bridge.publish(gray.data, static_cast<int>(gray.step[0]), utime, k, world.camera(), applied, desired, lockstep);
    } else {
      ++dropped;
    }
    Vector6d v = Vector6d::Zero();
    if (lockstep) {
      if (!drop) {
        // Frame 0 is repeated every 0.5 s until the first answer, so the start order of
        // the processes does not matter; later frames are published once.
        std::optional<Vector6d> answer;
        if (k == 0) {
          for (double waited = 0; !answer && waited < timeout_s && !g_stop; waited += 0.5) {
            answer = bridge.wait_twist(utime, std::min(0.5, timeout_s - waited));
            if (!answer) bridge.publish(gray.data, static_cast<int>(gray.step[0]), utime, k, world.camera(), applied, desired, lockstep);
          }
        } else {
          answer = bridge.wait_twist(utime, timeout_s);
        }
        if (!answer) {
          std::fprintf(stderr, "phomo-sim: no twist answered frame %ld (utime %lld) within %.1f s on PHOMO_TWIST\n", k,
                       static_cast<long long>(utime), timeout_s);
          return 3;
        }
        v = *answer;
      }
    } else {
      // real time: wait out the frame period handling twists, keep the newest
      const auto tick = t_start + std::chrono::duration<double>((k + 1) * sc.dt);
      while (std::chrono::steady_clock::now() < tick && !g_stop) {
        const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(tick - std::chrono::steady_clock::now()).count();
        bridge.poll(static_cast<int>(std::max<long long>(0, left)));
        if (const auto t = bridge.take()) {  // a twist that arrived in this poll, not the last one ever
          for (int i = 0; i < 3; ++i) {
            latest[i] = t->linear[i];
            latest[3 + i] = t->angular[i];
          }
          last_twist_time = std::chrono::steady_clock::now();
        }
      }
      const double age = std::chrono::duration<double>(std::chrono::steady_clock::now() - last_twist_time).count();
      v = age <= watchdog_s ? latest : Vector6d::Zero();  // a stale twist is not applied
      if (age > watchdog_s && latest != Vector6d::Zero()) {
        ++expired;
        latest.setZero();  // expired for good: only a new twist moves the camera again
      }
    }
    if (!v.allFinite()) {
      ++nonfinite;
      v.setZero();
    }
    if (by_flange) v = twist_in_frame(cMe, v);
    if (lockstep && stop_on_converged && bridge.last_status() == 1) {  // the controller is at the goal
      applied = v;
      ++k;
      break;
    }
    applied = world.move_camera(v, sc.dt);  // within the plant's speed limits
    world.set_time((k + 1) * sc.dt);
  }
  nlohmann::ordered_json out{{"frames", k},
                             {"converged", bridge.last_status() == 1},
                             {"dropped", dropped},
                             {"non_finite_twists", nonfinite},
                             {"stale_twists", bridge.stale_twists()},
                             {"foreign_twists", bridge.foreign_twists()},
                             {"instance_changes", bridge.instance_changes()},
                             {"image_source", source_id_hex(bridge.source())},
                             {"limited_twists", world.limited_twists()},
                             {"refused_twists", world.refused_twists()},
                             {"expired_twists", expired},
                             {"final_translation_error_m", translation_m(world.camera(), desired)},
                             {"final_rotation_error_deg", rotation_deg(world.camera(), desired)},
                             {"final_cMo", std::vector<double>(6)}};
  const Vector6d fin = vector_from_pose(world.camera());
  for (int i = 0; i < 6; ++i) out["final_cMo"][i] = fin[i];
  std::printf("%s\n", out.dump(2).c_str());
  return 0;
}
}  // namespace

int main(int argc, char** argv) {
  return cli::run("phomo-sim", kUsage, [&]() {
    cli::Parser p("phomo-sim", kUsage,
                  "The MuJoCo 2.2 plant (offscreen OSMesa): renders the scene's camera, publishes PHOMO_IMAGE and\n"
                  "PHOMO_POSE, integrates the twists it receives (docs/sim.md). With --snapshot: one frame and its\n"
                  "calibration file; --render-bench: the renderer's timing.");
    std::string scene_path, snapshot;
    bool bench = false, json = false, have_pose = false, lockstep = false, realtime = false, stop_conv = false;
    bool print_default = false;
    std::string at;
    int frames = -1;
    double timeout_s = 10.0, watchdog_s = 0.2;
    std::string url = sim::kDefaultLcmUrl;
    Vector6d pose = Vector6d::Zero();
    p.option("--scene", scene_path, "scene file (YAML; default: the embedded scene, --print-default-scene)")->type_name("FILE");
    p.flag("--lockstep", lockstep, "deterministic: each frame waits for the twist that answers it (or --watchdog)");
    p.flag("--realtime", realtime, "frames at the scene's camera rate on the wall clock");
    p.option("--frames", frames, "stop after N frames (-1: no limit)");
    p.option("--timeout", timeout_s, "give up after this long without any twist (s)");
    p.option("--watchdog", watchdog_s, "lockstep: go on without a twist after this long (s)");
    p.option("--lcm-url", url, "LCM URL")->type_name("URL");
    p.flag("--stop-on-converged", stop_conv, "stop at the first converged twist (status 1)");
    p.option("--snapshot", snapshot, "render one frame to this PNG, its calibration to OUT.png.yml and the target plane's depth at the pose to OUT.png.goal.yml (a taught directory's camera.yml and goal.yml), then exit")
        ->type_name("OUT.png");
    p.custom("--pose", "tx,ty,tz,rx,ry,rz", "snapshot: the camera pose cMo, the target in the camera frame (m, theta-u rad; docs/sim.md)",
             [&](const std::string& f, const std::string& v) {
               const auto x = cli::to_doubles(f, v, 6);
               for (int i = 0; i < 6; ++i) pose[i] = x[i];
               if (!pose.allFinite()) throw cli::UsageError("--pose: non-finite value");
               have_pose = true;
             });
    p.custom("--at", "start|desired", "snapshot: at the scene's start or desired pose (default start)",
             [&](const std::string&, const std::string& v) {
               at = v;
               if (at != "start" && at != "desired") throw cli::UsageError("--at must be start or desired");
             });
    p.flag("--render-bench", bench, "time the renderer (median, p99 in ms) and exit");
    p.flag("--json", json, "render-bench: print JSON");
    p.flag("--print-default-scene", print_default, "print the embedded default scene and exit");
    if (!p.parse(argc, argv)) return 0;
    if (print_default) {
      std::printf("%s", sim::default_scene_yaml());
      return 0;
    }
    if (frames == 0 || frames < -1) throw cli::UsageError("--frames must be positive");
    if ((have_pose || !at.empty()) && snapshot.empty()) throw cli::UsageError("--pose and --at need --snapshot");
    if (have_pose && !at.empty()) throw cli::UsageError("give --pose or --at, not both");
    if (lockstep && realtime) throw cli::UsageError("give --lockstep or --realtime, not both");
    if (!(timeout_s > 0) || !(watchdog_s > 0)) throw cli::UsageError("--timeout and --watchdog must be positive");
    const bool loop = snapshot.empty() && !bench;  // the default job: the plant over LCM
    if (loop && !lockstep) realtime = true;
    const sim::Scene scene = scene_path.empty() ? sim::default_scene() : sim::load_scene(scene_path);
    sim::World world(scene);
    cv::Mat gray;
    if (!snapshot.empty()) {
      Pose cMo = pose_of(scene.start);
      if (have_pose) cMo = pose_from_vector(pose);
      if (at == "desired") cMo = pose_of(scene.desired);
      world.set_camera(cMo);
      world.render(gray);
      // aside, then renamed: a killed run never leaves a half-written image or calibration
      write_atomically(snapshot, [&](const std::string& tmp) { return cv::imwrite(tmp, gray); });
      write_atomically(snapshot + ".yml", [&](const std::string& tmp) {
        save_camera_file(tmp, world.intrinsics(), scene.distortion);
        return true;
      });
      // the goal depth of a taught directory (goal.yml): the target plane's depth along the
      // optical axis at this pose, (n . t) / n_z with n = R e3 the plane's normal in the camera
      const Eigen::Vector3d n = cMo.R.col(2);
      const double depth = n.dot(cMo.t) / n.z();
      if (std::isfinite(depth) && depth > 0)
        write_atomically(snapshot + ".goal.yml", [&](const std::string& tmp) {
          std::ofstream f(tmp);
          f << goal_file_text(depth);
          return static_cast<bool>(f);
        });
      std::fprintf(stderr, "phomo-sim: wrote %s, %s.yml (the camera) and %s.goal.yml (the plane's depth %.6g m)\n",
                   snapshot.c_str(), snapshot.c_str(), snapshot.c_str(), depth);
    }
    if (loop) return run_loop(world, lockstep, frames, timeout_s, watchdog_s, url, stop_conv);
    if (bench) {
      if (frames < 0) frames = 200;
      std::vector<double> ms;
      for (int i = 0; i < frames + 5; ++i) {
        Vector6d p;
        for (int k = 0; k < 6; ++k) p[k] = scene.start[k];
        p[0] += 0.001 * (i % 10);  // a moving camera, as in a run
        world.set_camera(pose_from_vector(p));
        const auto t0 = std::chrono::steady_clock::now();
        world.render(gray, i);
        const auto t1 = std::chrono::steady_clock::now();
        if (i >= 5) ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
      }
      std::sort(ms.begin(), ms.end());
      const double median = ms[ms.size() / 2], p99 = ms[std::min(ms.size() - 1, ms.size() * 99 / 100)];
      if (json) {
        nlohmann::ordered_json out{{"width", scene.width}, {"height", scene.height}, {"frames", frames},
                                   {"median_ms", median}, {"p99_ms", p99}, {"max_ms", ms.back()}};
        std::printf("%s\n", out.dump(2).c_str());
      } else {
        std::printf("render %dx%d: median %.2f ms, p99 %.2f ms, max %.2f ms over %d frames\n", scene.width,
                    scene.height, median, p99, ms.back(), frames);
      }
    }
    return 0;
  });
}
