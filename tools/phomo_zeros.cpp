// phomo-zeros: the search for the taught patch's wrong zeros (tests/support/patch_probe.hpp) on
// the textures of shipped scenes: the scene's own texture on the plane (sim/textures.hpp, the
// image the simulator draws), rendered by the exact renderer at 3 x 3 samples a pixel (--samples; the true
// homography of every pose is known: no alignment, the features alone are searched), taught at
// 1.2 m. For each texture: the patch features' runs that end at the goal, wrong zeros, stalls and
// the largest cond(L) over every pose visited; the whole image's 6-DOF quartic moments and the
// thesis's features on the patch from the same starts. A study from the source tree (make
// study-zeros), not installed.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "atomic_file.hpp"
#include "cli.hpp"
#include "patch_probe.hpp"
#include "scene.hpp"
#include "textures.hpp"

using namespace phomo;

static const char* kUsage = "phomo-zeros SCENE.yml... [--runs N] [--steps K] [--samples S] [--seed S] [--json OUT.json]";

namespace {

// The scene's texture as a function of the target coordinates (m): bilinear between texel
// centres (sim/textures.hpp's convention), black beyond the target.
test::Texture texture_of(const sim::TargetSpec& spec) {
  const cv::Mat img = sim::target_texture(spec);
  const double w = spec.width, h = spec.height;
  return [img, w, h](double X, double Y) {
    if (std::abs(X) > 0.5 * w || std::abs(Y) > 0.5 * h) return 0.0;
    const double c = (X / w + 0.5) * img.cols - 0.5, r = (Y / h + 0.5) * img.rows - 0.5;
    const int c0 = std::clamp(static_cast<int>(std::floor(c)), 0, img.cols - 2);
    const int r0 = std::clamp(static_cast<int>(std::floor(r)), 0, img.rows - 2);
    const double a = std::clamp(c - c0, 0.0, 1.0), b = std::clamp(r - r0, 0.0, 1.0);
    auto at = [&](int rr, int cc) { return img.at<std::uint8_t>(rr, cc) / 255.0; };
    return (1 - a) * (1 - b) * at(r0, c0) + a * (1 - b) * at(r0, c0 + 1) + (1 - a) * b * at(r0 + 1, c0) +
           a * b * at(r0 + 1, c0 + 1);
  };
}

}  // namespace

int main(int argc, char** argv) {
  return cli::run("phomo-zeros", kUsage, [&]() {
    cli::Parser p("phomo-zeros", kUsage,
                  "The taught patch's features searched for wrong zeros within the thesis's 4.5.1 displacement\n"
                  "on each scene's texture (damped Newton on the features at the true homography), beside the\n"
                  "whole image's 6-DOF moments and the thesis's features on the patch from the same starts.");
    std::vector<std::string> scenes;
    int runs = 16, steps = 40, samples = 3;
    unsigned seed = 1;
    std::string json_path;
    p.app.add_option("SCENE", scenes, "scene files (YAML) whose textures are searched")->required();
    p.custom("--runs", "N", "starts per texture", [&](const std::string& f, const std::string& v) {
      runs = cli::to_int(f, v);
      if (runs < 1) throw cli::UsageError("--runs must be at least 1");
    }, std::to_string(runs));
    p.custom("--steps", "K", "damped Newton steps a start", [&](const std::string& f, const std::string& v) {
      steps = cli::to_int(f, v);
      if (steps < 1) throw cli::UsageError("--steps must be at least 1");
    }, std::to_string(steps));
    p.custom("--samples", "S", "the renderer's samples a pixel, per axis", [&](const std::string& f, const std::string& v) {
      samples = cli::to_int(f, v);
      if (samples < 1 || samples > 16) throw cli::UsageError("--samples must be in [1, 16]");
    }, std::to_string(samples));
    p.custom("--seed", "S", "the starts' random seed", [&](const std::string& f, const std::string& v) {
      const int s = cli::to_int(f, v);
      if (s < 0) throw cli::UsageError("--seed must be non-negative");
      seed = static_cast<unsigned>(s);
    }, std::to_string(seed));
    p.option("--json", json_path, "also write the results as JSON (written aside and renamed)")->type_name("OUT.json");
    if (!p.parse(argc, argv)) return 0;
    nlohmann::json out = nlohmann::json::array();
    std::printf("| texture | patch: at the goal | wrong zeros | stalled | max cond(L) | whole image 6-DOF: at the goal "
                "| wrong zeros | thesis's features on the patch: at the goal | wrong zeros | s |\n");
    std::printf("|---|---|---|---|---|---|---|---|---|---|\n");
    for (const std::string& path : scenes) {
      const sim::Scene scene = sim::load_scene(path);
      test::PatchScene sc;
      sc.cam = intrinsics_from_fovy(scene.width, scene.height, scene.fovy);
      sc.tex = texture_of(scene.target);
      sc.samples = samples;
      const auto t0 = std::chrono::steady_clock::now();
      const test::ZeroSearch z = test::search_wrong_zeros(sc, runs, seed, steps);
      const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const std::string name = std::filesystem::path(path).stem().stem().string();
      std::printf("| %s | %d/%d | %d | %d | %.1f | %d/%d | %d | %d/%d | %d | %.0f |\n", name.c_str(), z.goal, z.runs, z.wrong,
                  z.stalled, z.max_cond, z.whole_goal, z.runs, z.whole_wrong, z.thesis_goal, z.runs, z.thesis_wrong, secs);
      std::fflush(stdout);
      nlohmann::json runs_json = nlohmann::json::array();
      for (const test::ZeroRun& r : z.patch_runs)
        runs_json.push_back({{"start", std::vector<double>(r.start.data(), r.start.data() + 6)},
                             {"end_m", r.end_m},
                             {"end_deg", r.end_deg},
                             {"e_norm", r.e_norm},
                             {"home", r.home}});
      out.push_back({{"scene", path},
                     {"texture", name},
                     {"runs", z.runs},
                     {"steps", steps},
                     {"samples", samples},
                     {"patch", {{"goal", z.goal}, {"wrong", z.wrong}, {"stalled", z.stalled}, {"max_cond", z.max_cond}}},
                     {"whole_image_6dof", {{"goal", z.whole_goal}, {"wrong", z.whole_wrong}}},
                     {"thesis_on_patch", {{"goal", z.thesis_goal}, {"wrong", z.thesis_wrong}}},
                     {"patch_runs", runs_json},
                     {"seconds", secs}});
    }
    if (!json_path.empty()) write_text_atomically(json_path, out.dump(2) + "\n");
    return 0;
  });
}
