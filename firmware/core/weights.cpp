#include "weights.hpp"

#include <cmath>

namespace phomo {

double Weight::eval(double x, double y) const {
  const double r2 = x * x + y * y;
  switch (kind) {
    case WeightKind::none:
      return 1.0;
    case WeightKind::gauss:
      return K * std::exp(-a * r2);
    case WeightKind::quartic:
      return K * std::exp(-a * r2 * r2);
  }
  return 1.0;
}

double weight_a_for_border(WeightKind kind, double K, double w_border, double r_border) {
  if (kind == WeightKind::none || w_border <= 0 || K <= 0 || r_border <= 0) return 0.0;
  const int n = static_cast<int>(kind);
  return -std::log(w_border / K) / std::pow(r_border, 2 * n);
}

const char* weight_name(WeightKind kind) {
  switch (kind) {
    case WeightKind::none:
      return "none";
    case WeightKind::gauss:
      return "gauss";
    case WeightKind::quartic:
      return "quartic";
  }
  return "none";
}

bool parse_weight_kind(const std::string& s, WeightKind* out) {
  if (s == "none") *out = WeightKind::none;
  else if (s == "gauss") *out = WeightKind::gauss;
  else if (s == "quartic") *out = WeightKind::quartic;
  else return false;
  return true;
}

}  // namespace phomo
