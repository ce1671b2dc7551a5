// Command-line parsing shared by every phomo binary (firmware, simulator, tools), on CLI11:
// every problem is one line on stderr and a non-zero exit (2 for usage, 1 for a runtime error).
#pragma once

#include <CLI/CLI.hpp>
#include <cerrno>
#include <functional>
#include <cstdio>
#include <limits>
#ifdef PHOMO_WITH_OPENCV
#include <opencv2/core/utils/logger.hpp>
#endif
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

// The command line of every phomo binary, on CLI11: each option declared once with its
// meaning, unit and default, which --help prints; values converted by phomo's own rules
// (finite numbers, integers in range, exact counts of comma-separated numbers) with errors
// that name the option; --version anywhere prints the tool and version; exit 2 on usage.
class Parser {
  // the tool's own synopsis as the usage line (CLI11's would be "TOOL [OPTIONS]")
  struct Formatter : CLI::Formatter {
    std::string synopsis;
    std::string make_usage(const CLI::App*, std::string) const override { return "\nUsage: " + synopsis + "\n"; }
  };

 public:
  Parser(const char* tool, const std::string& synopsis, const std::string& description) : app(description, tool) {
    tool_name() = tool;
    auto fmt = std::make_shared<Formatter>();
    fmt->synopsis = synopsis;
    fmt->column_width(34);
    app.formatter(fmt);
    app.set_help_flag("-h,--help", "print this help (every option, its unit and default) and exit 0");
    app.add_flag("--version", "print the tool's name and phomo's version and exit 0");
  }
  CLI::App app;

  CLI::Option* option(const std::string& name, std::string& v, const std::string& what) {
    CLI::Option* o = app.add_option(name, v, what);
    if (!v.empty()) o->default_str(v);
    return o;
  }
  CLI::Option* option(const std::string& name, double& v, const std::string& what) {
    const std::string flag = first_name(name);
    return app.add_option_function<std::string>(name, [&v, flag](const std::string& s) { v = to_double(flag, s); }, what)
        ->type_name("NUM")
        ->default_str(number(v));
  }
  CLI::Option* option(const std::string& name, int& v, const std::string& what) {
    const std::string flag = first_name(name);
    return app.add_option_function<std::string>(name, [&v, flag](const std::string& s) { v = to_int(flag, s); }, what)
        ->type_name("INT")
        ->default_str(std::to_string(v));
  }
  // a value handled by the tool (lists, choices): `set` gets the option's name and the text
  CLI::Option* custom(const std::string& name, const std::string& type, const std::string& what,
                      std::function<void(const std::string& flag, const std::string& value)> set,
                      const std::string& default_text = "") {
    const std::string flag = first_name(name);
    CLI::Option* o = app.add_option_function<std::string>(name, [set, flag](const std::string& s) { set(flag, s); }, what)
                         ->type_name(type);
    if (!default_text.empty()) o->default_str(default_text);
    return o;
  }
  CLI::Option* flag(const std::string& name, bool& v, const std::string& what) { return app.add_flag(name, v, what); }

  // false: --help was printed (exit 0). Usage problems throw UsageError.
  bool parse(int argc, char** argv) {
    for (int i = 1; i < argc; ++i)
      if (std::string(argv[i]) == "--version") {
        std::printf("%s %s\n", tool_name(), PHOMO_VERSION);
        std::exit(0);
      }
    try {
      app.parse(argc, argv);
    } catch (const CLI::CallForHelp&) {
      std::printf("%s", app.help().c_str());
      return false;
    } catch (const CLI::ExtrasError& e) {  // "The following argument(s) was/were not expected: A B"
      const std::string m = e.what();
      const std::size_t colon = m.find(": ");
      throw UsageError((m.find("--") != std::string::npos || m.find(" -") != std::string::npos ? "unknown option " : "unexpected argument ") +
                       (colon == std::string::npos ? m : m.substr(colon + 2)));
    } catch (const CLI::RequiredError& e) {  // "--camera is required" -> "missing --camera"
      const std::string m = e.what();
      const std::size_t is = m.find(" is required");
      throw UsageError(is == std::string::npos ? m : "missing " + m.substr(0, is));
    } catch (const CLI::ParseError& e) {
      throw UsageError(e.what());
    }
    return true;
  }

  static std::string number(double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%g", v);
    return b;
  }

 private:
  static std::string first_name(const std::string& names) {
    // "-a,--alpha" -> the long name, as errors name it
    std::string best;
    std::size_t start = 0;
    while (start <= names.size()) {
      const std::size_t comma = names.find(',', start);
      const std::string n = names.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
      if (best.empty() || n.rfind("--", 0) == 0) best = n;
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
    return best;
  }
};

// The weight options every tool shares: --weight none|gauss|quartic, --a A, --K K,
// --border W (the weight on the border that picks a when --a is not given).
struct WeightArgs {
  Weight weight;
  bool a_given = false;
  double border = 1e-8;

  void add_to(Parser& p) {
    p.custom("--weight", "KIND", "moment weight: none, gauss or quartic (thesis 4.10)",
             [this](const std::string&, const std::string& v) {
               if (!parse_weight_kind(v, &weight.kind)) throw UsageError("--weight must be none, gauss or quartic");
             }, weight_name(weight.kind));
    p.custom("--a", "NUM", "weight's a (1/normalized length^2n); default: from --border",
             [this](const std::string& f, const std::string& v) {
               weight.a = to_double(f, v);
               a_given = true;
             });
    p.option("--K", weight.K, "weight's value at the principal point (K)");
    p.option("--border", border, "weight on the image's inscribed border circle, picks a when --a is not given");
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
#ifdef PHOMO_WITH_OPENCV
  // Errors are ours to report, one line each; OpenCV's own log lines would interleave.
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
#endif
  tool_name() = tool;
  try {
    return body();
  } catch (const UsageError& e) {
    std::fprintf(stderr, "%s: %s\nusage: %s\n(%s --help lists every option)\n", tool, e.what(), usage, tool);
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", tool, e.what());
    return 1;
  }
}

}  // namespace phomo::cli
