// phomo-latency: end-to-end latency over LCM, image published to the twist that answers
// it received, against a running phomo-ctl. Prints percentiles as JSON.
#include <sched.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <lcm/lcm-cpp.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "bot_core/image_t.hpp"
#include "cli.hpp"
#include "phomo/twist_t.hpp"

using namespace phomo;

static const char* kUsage =
    "phomo-latency IMAGE.png [--frames N] [--motion alternate|circle] [--lcm-url URL] [--label TEXT]";

int main(int argc, char** argv) {
  return cli::run("phomo-latency", kUsage, [&]() {
    cli::Parser p("phomo-latency", kUsage,
                  "End-to-end latency over LCM against a running phomo-ctl: publishes IMAGE as PHOMO_IMAGE frames and\n"
                  "times each until the twist that answers it arrives; prints percentiles (microseconds) as JSON.");
    std::string path, url = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304", label = "idle", motion = "alternate";
    int frames = 10000;
    p.app.add_option("IMAGE", path, "the image to publish (the controller's camera size)")->required();
    p.option("--frames", frames, "frames to publish and time");
    p.option("--motion", motion,
             "alternate: IMAGE and IMAGE shifted by (2, -1.5) pixels, in turn (each frame jumps back: the worst for a\n"
             "tracker that predicts the motion); circle: IMAGE shifted along a circle of 6 pixels, 0.31 pixel a frame,\n"
             "and turned by up to 0.5 deg (a servo's frames: the motion goes on)")
        ->check(CLI::IsMember({"alternate", "circle"}));
    p.option("--lcm-url", url, "LCM URL")->type_name("URL");
    p.option("--label", label, "a label copied into the JSON (the load the run was taken under)");
    if (!p.parse(argc, argv)) return 0;
    if (path.empty()) throw cli::UsageError("missing IMAGE");
    cv::Mat img = cv::imread(path, cv::IMREAD_GRAYSCALE);
    if (img.empty()) throw std::runtime_error(path + ": cannot read image");
    // the frames published in turn, each different from the last: the controller does real work each time
    std::vector<cv::Mat> sequence;
    if (motion == "alternate") {
      cv::Mat shifted;
      const cv::Mat M = (cv::Mat_<double>(2, 3) << 1, 0, 2.0, 0, 1, -1.5);
      cv::warpAffine(img, shifted, M, img.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
      sequence = {img, shifted};
    } else {
      constexpr int kSteps = 120;
      const cv::Point2f centre(0.5f * img.cols, 0.5f * img.rows);
      for (int k = 0; k < kSteps; ++k) {
        const double th = 2 * M_PI * k / kSteps;
        cv::Mat M = cv::getRotationMatrix2D(centre, 0.5 * std::sin(th), 1.0);
        M.at<double>(0, 2) += 6.0 * std::cos(th);
        M.at<double>(1, 2) += 6.0 * std::sin(th);
        cv::Mat f;
        cv::warpAffine(img, f, M, img.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
        sequence.push_back(f);
      }
    }
    lcm::LCM lc(url);
    if (!lc.good()) throw std::runtime_error("LCM: cannot open " + url);
    // the measuring end runs real-time too where permitted, or it measures its own waits
    sched_param sp{};
    sp.sched_priority = 40;
    const bool rt = sched_setscheduler(0, SCHED_FIFO, &sp) == 0;
    std::int64_t answered = -1;
    std::int32_t answer_status = 0;
    std::chrono::steady_clock::time_point received;
    struct H {
      std::int64_t* answered;
      std::int32_t* status;
      std::chrono::steady_clock::time_point* received;
      void on(const lcm::ReceiveBuffer*, const std::string&, const phomo::twist_t* t) {
        *received = std::chrono::steady_clock::now();
        *answered = t->image_utime;
        *status = t->status;
      }
    } h{&answered, &answer_status, &received};
    lc.subscribe("PHOMO_TWIST", &H::on, &h);
    bot_core::image_t msg;
    msg.width = img.cols;
    msg.height = img.rows;
    msg.row_stride = img.cols;
    msg.pixelformat = bot_core::image_t::PIXEL_FORMAT_GRAY;
    msg.size = img.cols * img.rows;
    msg.nmetadata = 0;
    std::vector<std::uint8_t> buf;
    // frames answered while the controller searched for the taught image (kind homography:
    // twist status 100 + FAULT_ACQUIRING, answered at once) are timed apart: the percentiles
    // are those of the frames it served
    constexpr std::int32_t kSearching = 100 + 19;
    std::vector<double> us, searching_us;
    us.reserve(frames);
    long lost = 0;
    for (int k = 0; k < frames + 20; ++k) {
      const cv::Mat& src = sequence[static_cast<std::size_t>(k) % sequence.size()];
      msg.data.assign(src.data, src.data + msg.size);
      // the capture time on the monotonic clock (the controller's): frames of a second run
      // against the same controller are newer than the first run's, and their age is true
      msg.utime = std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now().time_since_epoch())
                      .count();
      buf.resize(msg.getEncodedSize());
      msg.encode(buf.data(), 0, static_cast<int>(buf.size()));
      const auto t0 = std::chrono::steady_clock::now();
      lc.publish("PHOMO_IMAGE", buf.data(), static_cast<unsigned>(buf.size()));
      const auto deadline = t0 + std::chrono::milliseconds(500);
      while (answered != msg.utime && std::chrono::steady_clock::now() < deadline) lc.handleTimeout(50);
      if (answered != msg.utime) {
        ++lost;
        continue;
      }
      if (k < 20) continue;  // 20 warm-up frames
      const double dt = std::chrono::duration<double, std::micro>(received - t0).count();
      if (answer_status == kSearching) {
        searching_us.push_back(dt);
        --k;  // not counted: the served frames are the ones asked for
        if (searching_us.size() > 1000000) throw std::runtime_error("the controller never ended its search");
        continue;
      }
      us.push_back(dt);
    }
    std::sort(us.begin(), us.end());
    auto pct = [&](double p) { return us.empty() ? NAN : us[std::min(us.size() - 1, static_cast<std::size_t>(std::ceil(p * us.size()) - 1))]; };
    nlohmann::ordered_json out{{"label", label},      {"motion", motion},      {"width", img.cols},     {"height", img.rows},
                               {"frames", us.size()}, {"lost", lost},          {"p50_us", pct(0.5)},
                               {"p99_us", pct(0.99)}, {"p999_us", pct(0.999)}, {"max_us", us.empty() ? NAN : us.back()},
                               {"sched_fifo", rt},
                               {"searching_frames", searching_us.size()},
                               {"searching_max_us", searching_us.empty() ? 0.0 : *std::max_element(searching_us.begin(), searching_us.end())}};
    std::printf("%s\n", out.dump().c_str());
    return 0;
  });
}
