#include "textures.hpp"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace phomo::sim {

namespace {

int texture_height(const TargetSpec& s) {
  return std::max(16, static_cast<int>(std::lround(s.pixels * s.height / s.width)));
}

// Dense, non-periodic, natural-looking: fractal value noise (octaves of random grids
// upsampled bicubically) plus random soft ellipses of all sizes.
cv::Mat dense_texture(const TargetSpec& s) {
  const int W = s.pixels, H = texture_height(s);
  cv::RNG rng(s.seed);
  cv::Mat acc(H, W, CV_32F, cv::Scalar(0));
  double amp = 1.0, total = 0.0;
  for (int cells = 4; cells <= W / 4; cells *= 2, amp *= 0.6) {
    cv::Mat g(std::max(2, cells * H / W), cells, CV_32F);
    rng.fill(g, cv::RNG::UNIFORM, -1.0, 1.0);
    cv::Mat up;
    cv::resize(g, up, cv::Size(W, H), 0, 0, cv::INTER_CUBIC);
    acc += amp * up;
    total += amp;
  }
  acc /= total;
  cv::Mat img(H, W, CV_32F);
  img = 0.5 + 0.8 * acc;
  for (int i = 0; i < 600; ++i) {
    const double r = W * 0.003 * std::exp(rng.uniform(0.0, 2.6));
    const cv::Point c(rng.uniform(0, W), rng.uniform(0, H));
    const cv::Size ax(static_cast<int>(r), static_cast<int>(r * rng.uniform(0.3, 1.0)));
    cv::Mat layer(H, W, CV_32F, cv::Scalar(0));
    cv::ellipse(layer, c, ax, rng.uniform(0.0, 180.0), 0, 360, cv::Scalar(rng.uniform(-0.22, 0.22)), -1, cv::LINE_AA);
    img += layer;
  }
  cv::GaussianBlur(img, img, cv::Size(0, 0), W / 1024.0);
  // stretch to the 2nd..98th percentile band: contrast without clipping most detail
  cv::Mat sorted = img.reshape(1, 1).clone();
  cv::sort(sorted, sorted, cv::SORT_ASCENDING);
  const float lo = sorted.at<float>(0, sorted.cols / 50), hi = sorted.at<float>(0, sorted.cols - 1 - sorted.cols / 50);
  cv::Mat out;
  img.convertTo(out, CV_8U, 235.0 / (hi - lo), 10.0 - lo * 235.0 / (hi - lo));
  return out;
}

// The thesis's synthetic target (Fig. 4.19): polygonal blocks of many grey levels in a
// band along the border of the target, a few in the middle, on a dark ground.
cv::Mat blocks_texture(const TargetSpec& s) {
  const int W = s.pixels, H = texture_height(s);
  cv::RNG rng(s.seed);
  cv::Mat img(H, W, CV_8U, cv::Scalar(35));
  auto polygon = [&](cv::Point2d c, double size) {
    const int n = rng.uniform(3, 7);
    std::vector<cv::Point> pts;
    const double a0 = rng.uniform(0.0, 2 * M_PI);
    for (int k = 0; k < n; ++k) {
      const double a = a0 + 2 * M_PI * k / n + rng.uniform(-0.3, 0.3);
      const double r = size * rng.uniform(0.6, 1.0);
      pts.emplace_back(static_cast<int>(c.x + r * std::cos(a)), static_cast<int>(c.y + r * std::sin(a)));
    }
    cv::fillConvexPoly(img, pts, cv::Scalar(rng.uniform(70, 250)), cv::LINE_AA);
  };
  for (int i = 0; i < 60; ++i) {  // border band: outer 30 % of each half-size
    const double t = rng.uniform(0.0, 1.0);
    const double depth = rng.uniform(0.0, 0.3);
    cv::Point2d c;
    switch (rng.uniform(0, 4)) {
      case 0: c = {t * W, depth * H / 2}; break;
      case 1: c = {t * W, H - depth * H / 2}; break;
      case 2: c = {depth * W / 2, t * H}; break;
      default: c = {W - depth * W / 2, t * H}; break;
    }
    polygon(c, W * rng.uniform(0.02, 0.06));
  }
  for (int i = 0; i < 5; ++i) polygon({W * rng.uniform(0.35, 0.65), H * rng.uniform(0.35, 0.65)}, W * rng.uniform(0.03, 0.06));
  return img;
}

cv::Mat marks_texture(const TargetSpec& s) {
  const int W = s.pixels, H = texture_height(s);
  cv::Mat img(H, W, CV_8U, cv::Scalar(0));
  const double px_per_m = W / s.width;
  for (const cv::Point2d& p : mark_positions(s)) {
    const cv::Point2d c((p.x / s.width + 0.5) * W - 0.5, (p.y / s.height + 0.5) * H - 0.5);
    // sub-pixel centre: shift = 4 fractional bits
    cv::circle(img, cv::Point(static_cast<int>(std::lround(c.x * 16)), static_cast<int>(std::lround(c.y * 16))),
               static_cast<int>(std::lround(mark_radius(s) * px_per_m * 16)), cv::Scalar(255), -1, cv::LINE_AA, 4);
  }
  return img;
}

}  // namespace

std::vector<cv::Point2d> mark_positions(const TargetSpec& s) {
  std::vector<cv::Point2d> p;
  for (int j = 0; j < 4; ++j)
    for (int i = 0; i < 5; ++i) p.emplace_back((i - 2) * 0.18 * s.width, (j - 1.5) * 0.2 * s.height);
  return p;
}

double mark_radius(const TargetSpec& s) { return 0.012 * s.width; }

bool is_natural_texture(const std::string& name) {
  return name == "gravel" || name == "grass" || name == "brick" || name == "astronaut" || name == "coffee" ||
         name == "rocket";
}

// PHOMO_ASSETS, else beside the executable: PREFIX/share/phomo/assets when installed
// (PREFIX/bin/phomo-sim), build/assets in the build tree (build/bin/phomo-sim). No path
// is baked in, so an installed tree never points into the build tree.
std::string asset_dir() {
  const char* env = std::getenv("PHOMO_ASSETS");
  if (env && *env) return env;
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return "assets";
  const std::filesystem::path bin = exe.parent_path();
  const std::filesystem::path installed = bin.parent_path() / "share" / "phomo" / "assets";
  const std::filesystem::path build = bin.parent_path() / "assets";
  if (std::filesystem::is_directory(installed, ec)) return installed.string();
  if (std::filesystem::is_directory(build, ec)) return build.string();
  return installed.string();  // named in the error when a texture is missing
}

cv::Mat target_texture(const TargetSpec& s) {
  if (is_natural_texture(s.generator)) {
    const std::string path = asset_dir() + "/" + s.generator + ".pgm";
    cv::Mat m = cv::imread(path, cv::IMREAD_GRAYSCALE);
    if (m.empty())
      throw std::runtime_error(path + ": natural texture missing (make writes it from the venv's scikit-image into build/assets; make install copies it; PHOMO_ASSETS names another directory)");
    return m;
  }
  if (!s.image.empty()) {
    cv::Mat m = cv::imread(s.image, cv::IMREAD_GRAYSCALE);
    if (m.empty()) throw std::runtime_error(s.image + ": cannot read target image");
    return m;
  }
  if (s.generator == "blocks") return blocks_texture(s);
  if (s.generator == "marks") return marks_texture(s);
  return dense_texture(s);
}

}  // namespace phomo::sim
