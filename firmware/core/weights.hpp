// Spatial weights w(x, y) = K exp(-a r^(2n)) of the weighted photometric moments
// (thesis 4.25, 4.26). n = 1 is the Gaussian, n = 2 the "custom exponential" (quartic).
// The weight must vanish on the image border for the interaction matrix to hold without
// the zero-border assumption, so `a` is normally chosen from the wanted border value.
#pragma once

#include <string>

namespace phomo {

enum class WeightKind { none = 0, gauss = 1, quartic = 2 };

struct Weight {
  WeightKind kind = WeightKind::none;
  double K = 1.0;
  double a = 0.0;

  // Exponent n of r^(2n); 0 for the plain moments.
  int n() const { return static_cast<int>(kind); }
  // Extra moment orders the interaction matrix of an order-k moment needs beyond k:
  // 1 (plain), 3 (Gaussian), 5 (quartic): 2n + 1, or 1 when unweighted.
  int extra_orders() const { return kind == WeightKind::none ? 1 : 2 * n() + 1; }
  double eval(double x, double y) const;
};

// a such that K exp(-a r^(2n)) = w_border at radius r_border: a = -ln(w_border/K)/r^(2n).
double weight_a_for_border(WeightKind kind, double K, double w_border, double r_border);

const char* weight_name(WeightKind kind);
// Parses "none" | "gauss" | "quartic"; returns false on anything else.
bool parse_weight_kind(const std::string& s, WeightKind* out);

}  // namespace phomo
