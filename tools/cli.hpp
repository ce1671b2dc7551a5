// Minimal command-line parsing shared by the tools: every problem is one line on stderr
// and a non-zero exit (2 for usage, 1 for bad input files).
#pragma once

#include <cerrno>
#include <cstdio>
#include <limits>
#include <opencv2/core/utils/logger.hpp>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

#include <cmath>

#include "camera.hpp"
#include "weights.hpp"

namespace phomo::cli {

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

#ifndef PHOMO_VERSION
#define PHOMO_VERSION "unknown"
#endif

inline const char*& tool_name() {
  static const char* name = "phomo";
  return name;
}

class Args {
 public:
  // --version anywhere: the tool's name and phomo's version, exit 0 (every tool, one place)
  Args(int argc, char** argv) : args_(argv + 1, argv + argc) {
    for (const auto& a : args_)
      if (a == "--version") {
        std::printf("%s %s\n", tool_name(), PHOMO_VERSION);
        std::exit(0);
      }
  }
  bool empty() const { return pos_ >= args_.size(); }
  std::string next() { return args_.at(pos_++); }
  const std::string& peek() const { return args_.at(pos_); }
  std::string value(const std::string& flag) {
    if (empty()) throw UsageError(flag + " needs a value");
    return next();
  }

 private:
  std::vector<std::string> args_;
  std::size_t pos_ = 0;
};

inline double to_double(const std::string& flag, const std::string& s) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || *end != '\0') throw UsageError(flag + ": not a number: '" + s + "'");
  if (!std::isfinite(v)) throw UsageError(flag + ": not a finite number: '" + s + "'");
  return v;
}

inline int to_int(const std::string& flag, const std::string& s) {
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(s.c_str(), &end, 10);
  if (s.empty() || *end != '\0') throw UsageError(flag + ": not an integer: '" + s + "'");
  if (errno == ERANGE || v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max())
    throw UsageError(flag + ": out of range: '" + s + "'");
  return static_cast<int>(v);
}

inline std::vector<double> to_doubles(const std::string& flag, const std::string& s, int n) {
  std::vector<double> out;
  std::size_t start = 0;
  while (start <= s.size()) {
    const std::size_t comma = s.find(',', start);
    out.push_back(to_double(flag, s.substr(start, comma - start)));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (static_cast<int>(out.size()) != n)
    throw UsageError(flag + ": expected " + std::to_string(n) + " comma-separated numbers");
  return out;
}

// The weight options every tool shares: --weight none|gauss|quartic, --a A, --K K,
// --border W (the weight on the border that picks a when --a is not given).
struct WeightArgs {
  Weight weight;
  bool a_given = false;
  double border = 1e-8;

  // Consumes `flag` (and its value) if it is a weight option.
  bool handle(const std::string& flag, Args& args) {
    if (flag == "--weight") {
      if (!parse_weight_kind(args.value(flag), &weight.kind))
        throw UsageError("--weight must be none, gauss or quartic");
    } else if (flag == "--a") {
      weight.a = to_double(flag, args.value(flag));
      a_given = true;
    } else if (flag == "--K") {
      weight.K = to_double(flag, args.value(flag));
    } else if (flag == "--border") {
      border = to_double(flag, args.value(flag));
    } else {
      return false;
    }
    return true;
  }
  // Validates and fills a from the border value for the camera.
  Weight resolve(const Intrinsics& cam) const {
    if (!(weight.K > 0) || !std::isfinite(weight.K)) throw UsageError("--K must be positive");
    if (!(border > 0 && border < weight.K)) throw UsageError("--border must be in (0, K)");
    if (a_given && (!(weight.a >= 0) || !std::isfinite(weight.a))) throw UsageError("--a must be non-negative");
    Weight w = weight;
    if (w.kind != WeightKind::none && !a_given) w.a = weight_a_for_border(w.kind, w.K, border, cam.r_border());
    return w;
  }
};

// Runs body(), turning exceptions into one-line errors and exit codes.
template <typename F>
int run(const char* tool, const char* usage, F body) {
  // Errors are ours to report, one line each; OpenCV's own log lines would interleave.
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
  tool_name() = tool;
  try {
    return body();
  } catch (const UsageError& e) {
    std::fprintf(stderr, "%s: %s\nusage: %s\n", tool, e.what(), usage);
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", tool, e.what());
    return 1;
  }
}

}  // namespace phomo::cli
