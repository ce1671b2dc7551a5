// phomo-compare: phomo's dense alignment against public implementations of the same computation
// (ViSP 3.5's template trackers, OpenCV's ECC) on the same frames, interleaved frame by frame in
// one process, each warm-started from its own last estimate, with CPU time per frame and the
// error against the ground truth the frames were made with. A benchmark, not a dependency of
// the product: built only by `make bench-compare` (libvisp-dev, `make setup-compare`).
//
// The frames: a textured plane (a shipped texture, 2 m wide) seen by a pinhole camera, the
// camera moving from the 4.5.1 start of the thesis (5, 12.5, 10 cm; 5, 5, 25 deg) to the taught
// pose 1.2 m above the plane along an exponential decrease, as a servo brings it (time constant
// --tau frames), each view made by OpenCV's warpPerspective of the texture through the plane's
// homography (bilinear). The taught image is the view at the goal; the truth of each frame is
// the homography from the taught image to it. Every tracker starts from the truth at frame 0.
// Error: the largest distance (pixels) between where a tracker and the truth put the corners
// of the tracked region (the taught image inset by a tenth on each side).
#include <cstdlib>
#include <visp3/core/vpImage.h>
#include <visp3/tt/vpTemplateTrackerSSDForwardCompositional.h>
#include <visp3/tt/vpTemplateTrackerSSDInverseCompositional.h>
#include <visp3/tt/vpTemplateTrackerWarpHomography.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <string>
#include <vector>

#include "cli.hpp"
#include "homography.hpp"
#include "pose.hpp"

using namespace phomo;

namespace {

const char* kUsage = "phomo-compare [--texture PGM] [--width W --height H] [--frames N] [--tau T] [--json]";

double cpu_ms() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

struct Stats {
  std::string name, settings;
  std::vector<double> ms, err;
  long lost = 0;  // frames with an error above kLostPx, or whose tracker threw
};
constexpr double kLostPx = 5.0;

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(std::ceil(p * v.size())) - (p > 0 ? 1 : 0))];
}

// A tracker: initialized on the taught image with the truth of frame 0, then one call per frame
// returning its estimate of the pixel homography taught -> frame (or throwing).
struct Tracker {
  Stats stats;
  std::function<Eigen::Matrix3d(const cv::Mat& frame)> track;
};

}  // namespace

int main(int argc, char** argv) {
  return cli::run("phomo-compare", kUsage, [&]() {
    cli::Parser p("phomo-compare", kUsage,
                  "phomo's alignment against ViSP's template trackers and OpenCV's ECC on the same frames of a\n"
                  "camera moving to its taught pose: CPU time per frame (median, p90) and the corner error\n"
                  "against the frames' truth (median, max), measured here and printed; nothing is asserted.");
    std::string texture_path;
    int width = 640, height = 480, frames = 80;
    double tau = 12.0;
    bool json = false;
    p.option("--texture", texture_path, "the plane's texture (8-bit gray image; default: the shipped astronaut)");
    p.option("--width", width, "image width (pixels)");
    p.option("--height", height, "image height (pixels)");
    p.option("--frames", frames, "frames of the approach");
    p.option("--tau", tau, "the approach's time constant (frames)");
    p.flag("--json", json, "print a JSON object instead of a table");
    if (!p.parse(argc, argv)) return 0;
    if (width < 64 || height < 48 || width > 4096 || height > 4096) throw cli::UsageError("--width/--height out of [64, 4096]");
    if (frames < 2 || frames > 100000) throw cli::UsageError("--frames must be in [2, 100000]");
    if (!(tau > 0)) throw cli::UsageError("--tau must be positive");
    if (texture_path.empty()) {
      const char* assets = std::getenv("PHOMO_ASSETS");
      texture_path = std::string(assets ? assets : "build/assets") + "/astronaut.pgm";
    }
    const cv::Mat tex = cv::imread(texture_path, cv::IMREAD_GRAYSCALE);
    if (tex.empty()) throw std::runtime_error(texture_path + ": cannot read the texture");

    // the scene: the texture on the plane Z = 0 of the object frame, 2 m wide, centred
    const Intrinsics cam = intrinsics_from_fovy(width, height, 45.0);
    Eigen::Matrix3d K;
    K << cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1;
    const double s = 2.0 / tex.cols;
    Eigen::Matrix3d S;  // texture pixel -> plane (m)
    S << s, 0, -0.5 * s * (tex.cols - 1), 0, s, -0.5 * s * (tex.rows - 1), 0, 0, 1;
    auto plane_to_image = [&](const Pose& cMo) {
      Eigen::Matrix3d M;
      M << cMo.R.col(0), cMo.R.col(1), cMo.t;
      return Eigen::Matrix3d(K * M * S);
    };
    auto view = [&](const Eigen::Matrix3d& M) {
      cv::Mat Mc(3, 3, CV_64F), out;
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) Mc.at<double>(i, j) = M(i, j);
      cv::warpPerspective(tex, out, Mc, cv::Size(width, height), cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
      return out;
    };
    Pose desired;
    desired.t = Eigen::Vector3d(0, 0, 1.2);
    Vector6d d0;
    d0 << 0.05, 0.125, 0.10, 5 * M_PI / 180, 5 * M_PI / 180, 25 * M_PI / 180;
    auto pose_at = [&](int k) {
      const Vector6d d = d0 * std::exp(-k / tau);
      return pose_from_vector(d).inverse() * desired;
    };
    const Eigen::Matrix3d M_star = plane_to_image(desired);
    const cv::Mat taught = view(M_star);
    auto truth = [&](int k) { return Eigen::Matrix3d(plane_to_image(pose_at(k)) * M_star.inverse()); };
    // the tracked region's corners (taught pixels)
    const double mx = 0.1 * width, my = 0.1 * height;
    const std::vector<Eigen::Vector2d> corners = {
        {mx, my}, {width - 1 - mx, my}, {width - 1 - mx, height - 1 - my}, {mx, height - 1 - my}};
    auto corner_error = [&](const Eigen::Matrix3d& H, const Eigen::Matrix3d& T) {
      double e = 0;
      for (const auto& c : corners) {
        const Eigen::Vector3d a = H * c.homogeneous(), b = T * c.homogeneous();
        e = std::max(e, (a.hnormalized() - b.hnormalized()).norm());
      }
      return std::isfinite(e) ? e : INFINITY;
    };

    std::vector<Tracker> trackers;
    std::vector<int> phomo_iterations;  // Gauss-Newton passes a frame, all levels (HomographyResult::iterations)
    // phomo: the default alignment, warm started as the controller runs it
    const ImageView tv{taught.data, width, height, taught.step[0], PixelType::u8};
    const HomographyModel model = make_homography_model(cam, HomographyParams{}, tv, desired.t.z());
    HomographyData hd = make_homography_data(model);
    hd.G = K.inverse() * truth(0) * K;
    hd.valid = true;
    trackers.push_back({{"phomo", "default (finest level 320 wide, light model, robust weights, verification)", {}, {}, 0},
                        [&](const cv::Mat& f) {
                          HomographyResult r;
                          align_homography(model, hd, ImageView{f.data, width, height, f.step[0], PixelType::u8}, &r);
                          phomo_iterations.push_back(r.iterations);
                          if (!r.ok) hd.valid = true;  // keep tracking from the estimate: a miss is measured, not a search
                          return Eigen::Matrix3d(K * r.G * K.inverse());
                        }});
    // the same at a finest level 160 wide: as many samples as ViSP's tutorial settings take
    // (its level 1 of 320 x 240, every other row and column: 160 x 120)
    HomographyParams p160;
    p160.finest_width = 160;
    const HomographyModel model160 = make_homography_model(cam, p160, tv, desired.t.z());
    HomographyData hd160 = make_homography_data(model160);
    hd160.G = hd.G;
    hd160.valid = true;
    trackers.push_back({{"phomo_finest160", "the default with finest_width 160 (ViSP's sample count)", {}, {}, 0},
                        [&](const cv::Mat& f) {
                          HomographyResult r;
                          align_homography(model160, hd160, ImageView{f.data, width, height, f.step[0], PixelType::u8}, &r);
                          if (!r.ok) hd160.valid = true;
                          return Eigen::Matrix3d(K * r.G * K.inverse());
                        }});
    // ViSP: the template trackers of its tutorial-template-tracker (sampling 2 x 2, lambda 0.001,
    // 200 iterations at most, a pyramid of 2 levels stopping at level 1), homography warp
    vpImage<unsigned char> Iv(height, width);
    auto to_visp = [&](const cv::Mat& f) {
      for (int v = 0; v < height; ++v) std::copy(f.ptr<std::uint8_t>(v), f.ptr<std::uint8_t>(v) + width, Iv[v]);
    };
    to_visp(taught);
    std::vector<vpImagePoint> zone = {vpImagePoint(my, mx), vpImagePoint(my, width - 1 - mx),
                                      vpImagePoint(height - 1 - my, width - 1 - mx), vpImagePoint(my, mx),
                                      vpImagePoint(height - 1 - my, width - 1 - mx), vpImagePoint(height - 1 - my, mx)};
    // (its ESM tracker takes the SL3 warp only, whose parameters cannot be set from a homography
    // through the API: it could not start from the truth, and is left out)
    vpTemplateTrackerWarpHomography warp_ic, warp_fc;
    vpTemplateTrackerSSDInverseCompositional ic(&warp_ic);
    vpTemplateTrackerSSDForwardCompositional fc(&warp_fc);
    // ViSP's warp parameters from a pixel homography (u, v order, H - I column by column), and
    // back; checked both ways on the truth (the int overload of warpX leaves the perspective
    // division to a computeDenom first: its own API is used instead)
    auto visp_params = [&](vpTemplateTrackerWarpHomography& w, const Eigen::Matrix3d& H) {
      vpMatrix Hm(3, 3);
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) Hm[i][j] = H(i, j) / H(2, 2);
      vpColVector pv(8);
      w.getParam(Hm, pv);
      return pv;
    };
    auto visp_homography = [&](vpTemplateTrackerWarpHomography& w, const vpColVector& pv) {
      const vpHomography G = w.getHomography(pv);
      Eigen::Matrix3d H;
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) H(i, j) = G[i][j];
      return H;
    };
    if (!(corner_error(visp_homography(warp_ic, visp_params(warp_ic, truth(0))), truth(0)) < 1e-9))
      throw std::runtime_error("ViSP's homography warp: its parameters do not give the truth back");
    for (vpTemplateTracker* t : {static_cast<vpTemplateTracker*>(&ic), static_cast<vpTemplateTracker*>(&fc)}) {
      t->setSampling(2, 2);
      t->setLambda(0.001);
      t->setIterationMax(200);
      t->setPyramidal(2, 1);
      t->initFromPoints(Iv, zone);
    }
    ic.setp(visp_params(warp_ic, truth(0)));
    fc.setp(visp_params(warp_fc, truth(0)));
    trackers.push_back({{"visp_ssd_inverse_compositional", "ViSP 3.5, sampling 2x2, lambda 0.001, 200 iterations, pyramid 2 levels", {}, {}, 0},
                        [&](const cv::Mat& f) {
                          to_visp(f);
                          ic.track(Iv);
                          return visp_homography(warp_ic, ic.getp());
                        }});
    trackers.push_back({{"visp_ssd_forward_compositional", "ViSP 3.5, the same settings", {}, {}, 0}, [&](const cv::Mat& f) {
                          to_visp(f);
                          fc.track(Iv);
                          return visp_homography(warp_fc, fc.getp());
                        }});
    // OpenCV's ECC (homography), warm started, its default criteria (50 iterations, 1e-3), the
    // region as the template mask
    cv::Mat ecc_w(3, 3, CV_32F), mask = cv::Mat::zeros(height, width, CV_8U);
    mask(cv::Rect(static_cast<int>(mx), static_cast<int>(my), static_cast<int>(width - 2 * mx), static_cast<int>(height - 2 * my))).setTo(255);
    {
      const Eigen::Matrix3d T0 = truth(0) / truth(0)(2, 2);
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) ecc_w.at<float>(i, j) = static_cast<float>(T0(i, j));
    }
    trackers.push_back({{"opencv_find_transform_ecc", "OpenCV 4.6, MOTION_HOMOGRAPHY, 50 iterations, eps 1e-3, Gaussian 5", {}, {}, 0},
                        [&](const cv::Mat& f) {
                          cv::findTransformECC(taught, f, ecc_w, cv::MOTION_HOMOGRAPHY,
                                               cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 50, 1e-3), mask, 5);
                          Eigen::Matrix3d H;
                          for (int i = 0; i < 3; ++i)
                            for (int j = 0; j < 3; ++j) H(i, j) = ecc_w.at<float>(i, j);
                          return H;
                        }});

    // frame 0 is where every tracker starts (the truth): it is not timed
    for (int k = 1; k < frames; ++k) {
      const cv::Mat f = view(plane_to_image(pose_at(k)));
      const Eigen::Matrix3d T = truth(k);
      for (Tracker& t : trackers) {
        const double t0 = cpu_ms();
        double err = INFINITY;
        try {
          err = corner_error(t.track(f), T);
        } catch (const std::exception&) {
        }
        t.stats.ms.push_back(cpu_ms() - t0);
        t.stats.err.push_back(err);
        t.stats.lost += !(err <= kLostPx);
      }
      if (std::getenv("PHOMO_COMPARE_TRACE"))
        std::fprintf(stderr, "trace %d passes %d phomo_ms %.3f err %.4f\n", k, phomo_iterations.back(),
                     trackers[0].stats.ms.back(), trackers[0].stats.err.back());
    }
    nlohmann::ordered_json out;
    out["texture"] = texture_path;
    out["size"] = std::to_string(width) + "x" + std::to_string(height);
    out["frames_timed"] = frames - 1;
    out["tau_frames"] = tau;
    out["lost_above_px"] = kLostPx;
    const double phomo_ms = percentile(trackers[0].stats.ms, 0.5);
    // phomo's Gauss-Newton passes a frame (every level: what its time is made of)
    std::vector<double> passes(phomo_iterations.begin(), phomo_iterations.end());
    out["phomo_passes_median"] = percentile(passes, 0.5);
    out["phomo_passes_p90"] = percentile(passes, 0.9);
    out["phomo_passes_max"] = percentile(passes, 1.0);
    for (const Tracker& t : trackers) {
      const Stats& st = t.stats;
      out["trackers"].push_back({{"name", st.name},
                                 {"settings", st.settings},
                                 {"cpu_ms_median", percentile(st.ms, 0.5)},
                                 {"cpu_ms_p90", percentile(st.ms, 0.9)},
                                 {"cpu_ms_max", percentile(st.ms, 1.0)},
                                 {"time_over_phomo", percentile(st.ms, 0.5) / phomo_ms},
                                 {"corner_error_px_median", percentile(st.err, 0.5)},
                                 {"corner_error_px_max", percentile(st.err, 1.0)},
                                 {"frames_lost", st.lost}});
    }
    if (json) {
      std::printf("%s\n", out.dump(2).c_str());
      return 0;
    }
    std::printf("%s, %s, %d frames of an approach (tau %.0f frames), CPU time per frame and corner error:\n",
                texture_path.c_str(), out["size"].get<std::string>().c_str(), frames - 1, tau);
    std::printf("%-32s %10s %10s %8s %12s %12s %6s\n", "tracker", "median_ms", "p90_ms", "x_phomo", "err_med_px", "err_max_px", "lost");
    for (const auto& r : out["trackers"])
      std::printf("%-32s %10.3f %10.3f %8.2f %12.4f %12.4f %6ld\n", r["name"].get<std::string>().c_str(),
                  r["cpu_ms_median"].get<double>(), r["cpu_ms_p90"].get<double>(), r["time_over_phomo"].get<double>(),
                  r["corner_error_px_median"].get<double>(), r["corner_error_px_max"].get<double>(),
                  r["frames_lost"].get<long>());
    std::printf("phomo's Gauss-Newton passes a frame (all levels): median %.0f, p90 %.0f, max %.0f\n",
                out["phomo_passes_median"].get<double>(), out["phomo_passes_p90"].get<double>(),
                out["phomo_passes_max"].get<double>());
    return 0;
  });
}
