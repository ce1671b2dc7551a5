// phomo-bench: per-stage timings of the controller's building blocks on synthetic frames,
// with medians, tail percentiles and the ratio to the plain reference loop.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "cli.hpp"
#include "interaction.hpp"
#include "moments.hpp"

using namespace phomo;

static const char* kUsage = "phomo-bench [--width W --height H] [--frames N] [--json]";

namespace {

struct Result {
  std::string name;
  int width, height, frames;
  double median_us, p99_us, max_us;
};

// Times `frames` calls of f after a few warm-up calls. `sink` keeps results observable.
Result time_it(const std::string& name, int w, int h, int frames, const std::function<double()>& f,
               double* sink) {
  for (int i = 0; i < 3; ++i) *sink += f();
  std::vector<double> us(frames);
  for (int i = 0; i < frames; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    *sink += f();
    const auto t1 = std::chrono::steady_clock::now();
    us[i] = std::chrono::duration<double, std::micro>(t1 - t0).count();
  }
  std::sort(us.begin(), us.end());
  auto pct = [&](double p) {
    const std::size_t k = std::min(us.size() - 1, static_cast<std::size_t>(std::ceil(p * us.size()) - 1));
    return us[k];
  };
  const double median = us.size() % 2 ? us[us.size() / 2]
                                      : 0.5 * (us[us.size() / 2 - 1] + us[us.size() / 2]);
  return Result{name, w, h, frames, median, pct(0.99), us.back()};
}

cv::Mat synthetic_image(int w, int h) {
  cv::Mat img(h, w, CV_8UC1);
  unsigned state = 12345u;
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      state = state * 1664525u + 1013904223u;
      const double s = 128 + 80 * std::sin(0.05 * u) * std::cos(0.07 * v) + ((state >> 24) % 40) - 20;
      img.at<std::uint8_t>(v, u) = static_cast<std::uint8_t>(std::clamp(s, 0.0, 255.0));
    }
  return img;
}

void bench_size(int w, int h, int frames, std::vector<Result>& out, double* sink) {
  const Intrinsics cam = intrinsics_from_fovy(w, h, 45.0);
  const cv::Mat img = synthetic_image(w, h);
  const ImageView view{img.data, img.cols, img.rows, img.step[0], PixelType::u8};
  const int order = 8;
  for (WeightKind kind : {WeightKind::none, WeightKind::gauss, WeightKind::quartic}) {
    Weight wt{kind, 1.0, weight_a_for_border(kind, 1.0, 1e-6, cam.r_border())};
    const MomentModel model = make_moment_model(cam, wt, order);
    MomentData data = make_moment_data(model);
    out.push_back(time_it(std::string("moments_") + weight_name(kind) + "_o8", w, h, frames,
                          [&] {
                            compute_moments(model, data, view);
                            return data.m[0];
                          },
                          sink));
    if (kind == WeightKind::none) {
      MomentIntegral integral = make_moment_integral(model);
      out.push_back(time_it("integral_build_o8", w, h, std::max(3, frames / 10),
                            [&] {
                              build_moment_integral(model, integral, view);
                              return integral.prefix.back();
                            },
                            sink));
      const Roi window{w / 4, h / 4, 3 * w / 4, 3 * h / 4};
      out.push_back(time_it("integral_window_o8", w, h, frames,
                            [&] {
                              integral_moments(model, integral, window, data.m.data());
                              return data.m[0];
                            },
                            sink));
    }
    if (kind == WeightKind::quartic) {
      const InteractionModel im = make_interaction_model(wt, order);
      std::vector<double> L(im.l_count() * 6);
      const Plane plane{0.01, -0.02, 1.0 / 1.8};
      out.push_back(time_it("interaction_quartic_o3", w, h, frames,
                            [&] {
                              evaluate_interaction(im, data.m.data(), plane, L.data());
                              return L[0];
                            },
                            sink));
    }
  }
  {
    const Weight wt{WeightKind::quartic, 1.0, weight_a_for_border(WeightKind::quartic, 1.0, 1e-6, cam.r_border())};
    std::vector<double> m(moment_count(order));
    const int ref_frames = std::max(3, std::min(frames, 20));
    out.push_back(time_it("reference_moments_o8", w, h, ref_frames,
                          [&] {
                            reference_moments(cam, wt, order, view, Roi{0, 0, w, h}, m.data());
                            return m[0];
                          },
                          sink));
  }
  out.push_back(time_it("opencv_moments_o3", w, h, frames,
                        [&] { return cv::moments(img, false).m00; }, sink));
}

}  // namespace

int main(int argc, char** argv) {
  return cli::run("phomo-bench", kUsage, [&]() {
    cli::Args args(argc, argv);
    int width = 0, height = 0, frames = 200;
    bool json = false;
    while (!args.empty()) {
      const std::string a = args.next();
      if (a == "--width") width = cli::to_int(a, args.value(a));
      else if (a == "--height") height = cli::to_int(a, args.value(a));
      else if (a == "--frames") frames = cli::to_int(a, args.value(a));
      else if (a == "--json") json = true;
      else if (a == "-h" || a == "--help") {
        std::printf("usage: %s\n", kUsage);
        return 0;
      } else throw cli::UsageError("unknown option " + a);
    }
    if ((width > 0) != (height > 0)) throw cli::UsageError("give both --width and --height");
    if (width < 0 || height < 0 || width > 8192 || height > 8192)
      throw cli::UsageError("--width/--height must be in [1, 8192]");
    if (frames < 1) throw cli::UsageError("--frames must be positive");
    std::vector<std::pair<int, int>> sizes = {{320, 240}, {640, 480}, {1280, 960}};
    if (width > 0) sizes = {{width, height}};
    std::vector<Result> results;
    double sink = 0;
    for (auto [w, h] : sizes) bench_size(w, h, frames, results, &sink);

    // Ratio of each kernel to the plain double loop at the same size.
    auto reference = [&](const Result& r) {
      for (const Result& x : results)
        if (x.name == "reference_moments_o8" && x.width == r.width && x.height == r.height)
          return x.median_us;
      return 0.0;
    };
    if (json) {
      nlohmann::ordered_json out;
      out["results"] = nlohmann::ordered_json::array();
      for (const Result& r : results) {
        nlohmann::ordered_json j;
        j["name"] = r.name;
        j["width"] = r.width;
        j["height"] = r.height;
        j["frames"] = r.frames;
        j["median_us"] = r.median_us;
        j["p99_us"] = r.p99_us;
        j["max_us"] = r.max_us;
        j["speedup_vs_reference"] = reference(r) / r.median_us;
        out["results"].push_back(j);
      }
      out["checksum"] = sink;  // keeps the timed work observable
      std::printf("%s\n", out.dump(2).c_str());
    } else {
      std::printf("%-24s %9s %7s %11s %11s %11s %9s\n", "name", "size", "frames", "median_us",
                  "p99_us", "max_us", "speedup");
      for (const Result& r : results)
        std::printf("%-24s %4dx%-4d %7d %11.2f %11.2f %11.2f %8.1fx\n", r.name.c_str(), r.width,
                    r.height, r.frames, r.median_us, r.p99_us, r.max_us, reference(r) / r.median_us);
    }
    return 0;
  });
}
