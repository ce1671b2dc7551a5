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
#include "image_stamp.hpp"

using namespace phomo;
namespace fs = std::filesystem;

static const char* kUsage =
    "phomo-camera (--device N | --pipeline GST | --video FILE | --images DIR) [--rate HZ] [--frames N] [--loop] "
    "[--save-video OUT.avi] [--lcm-url URL] [--channel NAME] [--source-id HEX] [--max-frame-mib N]";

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
  long pass_good = 0;  // frames read in the current pass over the files
  std::string error;   // why the source ended early (empty: it ended, or was stopped)

  // false at the end of the source (error says why, if it is not a plain end); *failed when a
  // frame could not be read (skipped, named on stderr)
  bool read(cv::Mat* out, bool* failed) {
    *failed = false;
    if (!files.empty()) {
      if (next >= files.size()) {
        if (pass_good == 0) {  // a whole pass and not one frame: stop, never spin
          error = "no readable image in " + std::to_string(files.size()) + " file(s) (every one failed)";
          return false;
        }
        if (!loop) return false;
        next = 0;
        pass_good = 0;
      }
      const std::string& f = files[next++];
      try {
        *out = cv::imread(f, cv::IMREAD_UNCHANGED);
      } catch (const cv::Exception& e) {  // e.g. a header of 65535 x 65535 pixels
        out->release();
        std::fprintf(stderr, "phomo-camera: %s: OpenCV refused it (%s); skipped\n", f.c_str(), e.what());
        *failed = true;
        return true;
      }
      *failed = out->empty();
      if (*failed) std::fprintf(stderr, "phomo-camera: %s: cannot read it (gone, or not an image); skipped\n", f.c_str());
      else ++pass_good;
      return true;
    }
    if (cap.read(*out) && !out->empty()) return true;
    if (is_files) {
      // a video that ends before the frame count its header gives is broken (truncated,
      // corrupt in the middle): said, not taken for its end
      const double pos = cap.get(cv::CAP_PROP_POS_FRAMES), count = cap.get(cv::CAP_PROP_FRAME_COUNT);
      if (count > 0 && pos + 1 < count) {
        error = "the video stopped at frame " + std::to_string(static_cast<long>(pos)) + " of " +
                std::to_string(static_cast<long>(count)) + " (truncated or corrupt)";
        return false;
      }
      if (loop && cap.set(cv::CAP_PROP_POS_FRAMES, 0) && cap.read(*out) && !out->empty()) return true;
    }
    return false;
  }
};

// The message for one frame, filled in place (buffers kept across frames).
bool fill(const cv::Mat& m, std::int64_t utime, std::uint64_t source, std::int64_t seq, bot_core::image_t* msg) {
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
  stamp_image(msg, source, seq);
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
    std::string source_hex;
    p.option("--source-id", source_hex,
             "the id stamped on every frame (metadata \"source\"; default: random, printed at start), for phomo-ctl's "
             "lcm.image_source")
        ->type_name("HEX");
    double max_mib = 32;
    p.option("--max-frame-mib", max_mib,
             "a frame larger than this many MiB is refused with its size (default 32: a 4K RGB frame is 24)");
    if (!p.parse(argc, argv)) return 0;
    if (sources != 1) throw cli::UsageError("give one source: --device, --pipeline, --video or --images");
    if (!rate_given) rate = device >= 0 || !pipeline.empty() ? 0.0 : 30.0;
    if (rate < 0 || rate > 1000) throw cli::UsageError("--rate must be in [0, 1000] Hz");
    if (frames == 0 || frames < -1) throw cli::UsageError("--frames must be positive");
    if (!(max_mib >= 0.001 && max_mib <= 1024)) throw cli::UsageError("--max-frame-mib must be in [0.001, 1024]");
    const long long max_bytes = static_cast<long long>(max_mib * 1048576.0);
    std::uint64_t source = 0;
    if (source_hex.empty()) source = random_source_id();
    else if (!parse_source_id(source_hex, &source)) throw cli::UsageError("--source-id must be 1-16 hex digits, not 0");
    std::fprintf(stderr, "phomo-camera: source id %s\n", source_id_hex(source).c_str());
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
    long read = 0, published = 0, dropped = 0, failures = 0, unsupported = 0, too_large = 0;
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
      const long long bytes = static_cast<long long>(frame.total() * frame.elemSize());
      if (bytes > max_bytes) {
        if (too_large++ == 0)
          std::fprintf(stderr, "phomo-camera: frame %ld is %d x %d (%lld bytes), larger than --max-frame-mib (%lld bytes): refused\n",
                       read - 1, frame.cols, frame.rows, bytes, max_bytes);
        continue;
      }
      if (!fill(frame, period > 0 ? now_us() : captured, source, read - 1, &msg)) {
        if (unsupported++ == 0)
          std::fprintf(stderr, "phomo-camera: frame %ld has a pixel type phomo does not carry (%s): refused\n", read - 1,
                       cv::typeToString(frame.type()).c_str());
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
                             {"unsupported_frames", unsupported}, {"too_large_frames", too_large},
                             {"rate_hz", secs > 0 ? published / secs : 0.0}, {"seconds", secs}};
    o["source_id"] = source_id_hex(source);
    if (!src.error.empty()) o["error"] = src.error;
    std::printf("%s\n", o.dump(2).c_str());
    // a source that yielded nothing, or broke, is an error: never a silent exit 0
    if (!src.error.empty()) {
      std::fprintf(stderr, "phomo-camera: %s\n", src.error.c_str());
      return 1;
    }
    if (published == 0 && !g_stop) {
      std::fprintf(stderr, "phomo-camera: no frame published (%ld read, %ld failed, %ld too large, %ld unsupported)\n", read,
                   failures, too_large, unsupported);
      return 1;
    }
    return 0;
  });
}
