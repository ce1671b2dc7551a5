// Minimal command-line parsing shared by the tools: every problem is one line on stderr
// and a non-zero exit (2 for usage, 1 for bad input files).
#pragma once

#include <cstdio>
#include <opencv2/core/utils/logger.hpp>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

namespace phomo::cli {

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class Args {
 public:
  Args(int argc, char** argv) : args_(argv + 1, argv + argc) {}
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
  return v;
}

inline int to_int(const std::string& flag, const std::string& s) {
  char* end = nullptr;
  const long v = std::strtol(s.c_str(), &end, 10);
  if (s.empty() || *end != '\0') throw UsageError(flag + ": not an integer: '" + s + "'");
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

// Runs body(), turning exceptions into one-line errors and exit codes.
template <typename F>
int run(const char* tool, const char* usage, F body) {
  // Errors are ours to report, one line each; OpenCV's own log lines would interleave.
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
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
