// phomo-sim: the MuJoCo plant. This version renders snapshots and benchmarks the
// renderer; the LCM bridge (lockstep and real time) follows.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "camera_file.hpp"
#include "cli.hpp"
#include "scene.hpp"
#include "world.hpp"

using namespace phomo;

static const char* kUsage =
    "phomo-sim [--scene FILE] [--snapshot OUT.png [--pose tx,ty,tz,rx,ry,rz]] [--render-bench [--frames N] "
    "[--json]] [--print-default-scene]";

int main(int argc, char** argv) {
  return cli::run("phomo-sim", kUsage, [&]() {
    cli::Args args(argc, argv);
    std::string scene_path, snapshot;
    bool bench = false, json = false, have_pose = false;
    int frames = 200;
    Vector6d pose = Vector6d::Zero();
    while (!args.empty()) {
      const std::string a = args.next();
      if (a == "--scene") scene_path = args.value(a);
      else if (a == "--snapshot") snapshot = args.value(a);
      else if (a == "--pose") {
        const auto v = cli::to_doubles(a, args.value(a), 6);
        for (int i = 0; i < 6; ++i) pose[i] = v[i];
        have_pose = true;
      } else if (a == "--render-bench") bench = true;
      else if (a == "--frames") frames = cli::to_int(a, args.value(a));
      else if (a == "--json") json = true;
      else if (a == "--print-default-scene") {
        std::printf("%s", sim::default_scene_yaml());
        return 0;
      } else if (a == "-h" || a == "--help") {
        std::printf("usage: %s\n", kUsage);
        return 0;
      } else throw cli::UsageError("unknown option " + a);
    }
    if (frames < 1) throw cli::UsageError("--frames must be positive");
    if (have_pose && snapshot.empty()) throw cli::UsageError("--pose needs --snapshot");
    if (snapshot.empty() && !bench) throw cli::UsageError("nothing to do: give --snapshot or --render-bench (the LCM bridge is not built yet)");
    const sim::Scene scene = scene_path.empty() ? sim::default_scene() : sim::load_scene(scene_path);
    sim::World world(scene);
    cv::Mat gray;
    if (!snapshot.empty()) {
      if (have_pose) world.set_camera(pose_from_vector(pose));
      world.render(gray);
      if (!cv::imwrite(snapshot, gray)) throw std::runtime_error(snapshot + ": cannot write image");
      save_camera_file(snapshot + ".yml", world.intrinsics());
      std::fprintf(stderr, "phomo-sim: wrote %s and %s.yml\n", snapshot.c_str(), snapshot.c_str());
    }
    if (bench) {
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
