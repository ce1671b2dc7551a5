// phomo-camera: a real camera (or a video file, a GStreamer pipeline, a directory of
// images) to bot_core.image_t on PHOMO_IMAGE, through OpenCV's VideoCapture. Gray frames
// go out as GRAY (16-bit ones as LE_GRAY16), colour as BGR, as the source gives them; utime
// is the capture time on the monotonic clock (the controller's), `seq` metadata counts
// frames read. With --rate, frames come out on that schedule and a frame that would be
// late is dropped (counted), never queued.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <lcm/lcm-cpp.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <string>
#include <thread>
#include <vector>

#include "bot_core/image_t.hpp"
#include "cli.hpp"

using namespace phomo;
namespace fs = std::filesystem;

static const char* kUsage =
    "phomo-camera (--device N | --pipeline GST | --video FILE | --images DIR) [--rate HZ] [--frames N] [--loop] "
    "[--save-video OUT.avi] [--lcm-url URL] [--channel NAME]";

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

std::int64_t now_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// The frames of a directory, or of VideoCapture.
struct Source {
  cv::VideoCapture cap;
  std::vector<std::string> files;
  std::size_t next = 0;
  bool loop = false;
  bool is_files = false;

  // false at the end of the source; *failed when a frame could not be read (skipped)
  bool read(cv::Mat* out, bool* failed) {
    *failed = false;
    if (!files.empty()) {
      if (next >= files.size()) {
        if (!loop) return false;
        next = 0;
      }
      *out = cv::imread(files[next++], cv::IMREAD_UNCHANGED);
      *failed = out->empty();
      return true;
    }
    if (cap.read(*out) && !out->empty()) return true;
    if (is_files && loop && cap.set(cv::CAP_PROP_POS_FRAMES, 0) && cap.read(*out) && !out->empty()) return true;
    return false;
  }
};

// The message for one frame, filled in place (buffers kept across frames).
bool fill(const cv::Mat& m, std::int64_t utime, std::int64_t seq, bot_core::image_t* msg) {
  cv::Mat img = m;
  if (img.depth() != CV_8U && img.depth() != CV_16U) return false;
  if (img.channels() == 4) cv::cvtColor(img, img, cv::COLOR_BGRA2BGR);  // not in phomo's formats with alpha first
  if (img.channels() != 1 && img.channels() != 3) return false;
  if (img.channels() == 3 && img.depth() == CV_16U) img.convertTo(img, CV_8U, 1.0 / 257);
  const int bpp = static_cast<int>(img.elemSize());
  msg->utime = utime;
  msg->width = img.cols;
  msg->height = img.rows;
  msg->row_stride = img.cols * bpp;
  using I = bot_core::image_t;
  msg->pixelformat = img.channels() == 3  ? static_cast<std::int32_t>(I::PIXEL_FORMAT_BGR)
                     : img.depth() == CV_16U ? static_cast<std::int32_t>(I::PIXEL_FORMAT_LE_GRAY16)
                                             : static_cast<std::int32_t>(I::PIXEL_FORMAT_GRAY);
  msg->data.resize(static_cast<std::size_t>(msg->row_stride) * img.rows);
  for (int y = 0; y < img.rows; ++y)
    std::memcpy(msg->data.data() + static_cast<std::size_t>(y) * msg->row_stride, img.ptr(y),
                static_cast<std::size_t>(msg->row_stride));  // little-endian host: LE_GRAY16 as stored
  msg->size = static_cast<std::int32_t>(msg->data.size());
  msg->nmetadata = 1;
  msg->metadata.resize(1);
  msg->metadata[0].key = "seq";
  msg->metadata[0].n = 8;
  msg->metadata[0].value.resize(8);
  for (int i = 0; i < 8; ++i) msg->metadata[0].value[i] = static_cast<std::uint8_t>((seq >> (8 * i)) & 0xff);
  return true;
}
}  // namespace

int main(int argc, char** argv) {
  return cli::run("phomo-camera", kUsage, [&]() {
    cli::Parser p("phomo-camera", kUsage,
                  "A camera to phomo: a V4L2 device, a GStreamer pipeline, a video file or an image directory,\n"
                  "through OpenCV's VideoCapture, published as bot_core.image_t (GRAY, LE_GRAY16 or BGR as the source\n"
                  "gives them; utime = capture time, monotonic clock; seq metadata). Prints a JSON summary at the\n"
                  "end: frames read, published, dropped, read failures, rate.");
    std::string pipeline, video, images, save, url = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304",
                                                  channel = "PHOMO_IMAGE";
    int device = -1, frames = -1;
    double rate = 0;
    bool rate_given = false;
    bool loop = false;
    int sources = 0;
    p.custom("--device", "N", "a V4L2 camera (/dev/videoN)", [&](const std::string& f, const std::string& v) {
      device = cli::to_int(f, v);
      ++sources;
    });
    p.custom("--pipeline", "GST", "a GStreamer pipeline ending in appsink", [&](const std::string&, const std::string& v) {
      pipeline = v;
      ++sources;
    });
    p.custom("--video", "FILE", "a video file (read as fast as --rate allows)", [&](const std::string&, const std::string& v) {
      video = v;
      ++sources;
    });
    p.custom("--images", "DIR", "the images of DIR in name order (png, pgm, jpg, tif, bmp), 8- or 16-bit",
             [&](const std::string&, const std::string& v) {
               images = v;
               ++sources;
             });
    p.custom("--rate", "HZ", "frames per second (0: as the source gives them); default 0 for cameras, 30 for files",
             [&](const std::string& f, const std::string& v) {
               rate = cli::to_double(f, v);
               rate_given = true;
             });
    p.option("--frames", frames, "stop after N frames published (-1: until the source ends or SIGINT)");
    p.flag("--loop", loop, "files and directories: start again at the end");
    p.option("--save-video", save, "also write the published frames to this file (MJPG AVI)")->type_name("OUT.avi");
    p.option("--lcm-url", url, "LCM URL")->type_name("URL");
    p.option("--channel", channel, "image channel")->type_name("NAME");
    if (!p.parse(argc, argv)) return 0;
    if (sources != 1) throw cli::UsageError("give one source: --device, --pipeline, --video or --images");
    if (!rate_given) rate = device >= 0 || !pipeline.empty() ? 0.0 : 30.0;
    if (rate < 0 || rate > 1000) throw cli::UsageError("--rate must be in [0, 1000] Hz");
    if (frames == 0 || frames < -1) throw cli::UsageError("--frames must be positive");
    Source src;
    src.loop = loop;
    if (!images.empty()) {
      std::error_code ec;
      if (!fs::is_directory(images, ec)) throw std::runtime_error(images + ": not a directory");
      for (const auto& e : fs::directory_iterator(images)) {
        std::string ext = e.path().extension().string();
        std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
        if (ext == ".png" || ext == ".pgm" || ext == ".ppm" || ext == ".jpg" || ext == ".jpeg" || ext == ".tif" ||
            ext == ".tiff" || ext == ".bmp")
          src.files.push_back(e.path().string());
      }
      std::sort(src.files.begin(), src.files.end());
      if (src.files.empty()) throw std::runtime_error(images + ": no images (png, pgm, jpg, tif, bmp)");
    } else if (!video.empty()) {
      if (!fs::is_regular_file(video)) throw std::runtime_error(video + ": no such video file");
      if (!src.cap.open(video)) throw std::runtime_error(video + ": OpenCV cannot open this video");
      src.is_files = true;
    } else if (!pipeline.empty()) {
      if (!src.cap.open(pipeline, cv::CAP_GSTREAMER)) throw std::runtime_error("cannot open the GStreamer pipeline: " + pipeline);
    } else if (!src.cap.open(device, cv::CAP_V4L2)) {
      throw std::runtime_error("/dev/video" + std::to_string(device) + ": cannot open the camera");
    }
    lcm::LCM lc(url);
    if (!lc.good()) throw std::runtime_error("LCM: cannot open " + url);
    cv::VideoWriter writer;
    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    bot_core::image_t msg;
    std::vector<std::uint8_t> buf;
    long read = 0, published = 0, dropped = 0, failures = 0, unsupported = 0;
    const std::int64_t period = rate > 0 ? static_cast<std::int64_t>(1e6 / rate) : 0;
    const std::int64_t t0 = now_us();
    std::int64_t due = t0;
    cv::Mat frame;
    while (!g_stop && (frames < 0 || published < frames)) {
      bool failed = false;
      if (!src.read(&frame, &failed)) break;
      ++read;
      if (failed) {
        ++failures;
        continue;
      }
      const std::int64_t captured = now_us();
      if (period > 0) {
        if (captured > due + period) {  // a whole period late: this frame is dropped, the schedule kept
          ++dropped;
          due += period * ((captured - due) / period);
          continue;
        }
        if (captured < due) std::this_thread::sleep_for(std::chrono::microseconds(due - captured));
        due += period;
      }
      if (!fill(frame, period > 0 ? now_us() : captured, read - 1, &msg)) {
        ++unsupported;
        continue;
      }
      const int n = msg.getEncodedSize();
      if (static_cast<std::size_t>(n) > buf.size()) buf.resize(static_cast<std::size_t>(n));
      msg.encode(buf.data(), 0, n);
      lc.publish(channel, buf.data(), static_cast<unsigned>(n));
      ++published;
      if (!save.empty()) {
        if (!writer.isOpened() &&
            !writer.open(save, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), rate > 0 ? rate : 30.0,
                         cv::Size(frame.cols, frame.rows), frame.channels() == 3))
          throw std::runtime_error(save + ": cannot write the video");
        cv::Mat out = frame;
        if (out.depth() == CV_16U) out.convertTo(out, CV_8U, 1.0 / 257);
        writer.write(out);
      }
    }
    writer.release();
    const double secs = (now_us() - t0) * 1e-6;
    nlohmann::ordered_json o{{"frames_read", read},        {"frames_published", published},
                             {"frames_dropped", dropped},  {"read_failures", failures},
                             {"unsupported_frames", unsupported},
                             {"rate_hz", secs > 0 ? published / secs : 0.0}, {"seconds", secs}};
    std::printf("%s\n", o.dump(2).c_str());
    return 0;
  });
}
