#include "tune.hpp"

#include <cmath>

#include "control.hpp"

namespace phomo {

namespace {
struct Rows {
  double wx1, wy1, wx2, wy2;
};
}  // namespace

TuneResult tune_shift_angles(const FeatureParams& base, const double* m, const double* Lm, int steps) {
  TuneResult r;
  r.steps = steps;
  r.step_deg = 360.0 / steps;
  const double rad = M_PI / 180.0 * r.step_deg;
  FeatureParams p = base;
  p.set = FeatureSet::dof6;
  auto eval = [&](int i1, int i2, FeatureMatrix* L) {
    p.d1 = i1 * rad;
    p.d2 = i2 * rad;
    FeatureVector s;
    compute_features_and_interaction(p, m, Lm, &s, L);
  };
  FeatureMatrix L;
  // 2.123: the P1 row depends on D1 only.
  r.responsiveness.resize(steps);
  for (int i = 0; i < steps; ++i) {
    eval(i, (i + steps / 4) % steps, &L);
    r.responsiveness[i] = std::hypot(L(3, kWx), L(3, kWy));
  }
  double best = -1;
  for (int i = 0; i < steps; ++i) best = std::max(best, r.responsiveness[i]);
  for (int i = 0; i < steps; ++i)
    if (r.responsiveness[i] >= best * (1 - 1e-6)) r.responsiveness_maxima.push_back(i);
  r.d1_responsive = r.responsiveness_maxima.empty() ? 0 : r.responsiveness_maxima.front();

  // 2.127 at D1*.
  r.orthogonality.resize(steps);
  for (int i = 0; i < steps; ++i) {
    eval(r.d1_responsive, i, &L);
    const double n2 = std::hypot(L(4, kWx), L(4, kWy));
    r.orthogonality[i] = n2 > 0 ? (L(3, kWx) * L(4, kWx) + L(3, kWy) * L(4, kWy)) / n2 : 0.0;
  }
  for (int i = 0; i < steps; ++i) {
    const double a = r.orthogonality[i], b = r.orthogonality[(i + 1) % steps];
    if (i == r.d1_responsive) continue;  // D2 = D1 is singular
    if (a == 0.0 || (a < 0) != (b < 0)) r.orthogonal_zeros.push_back(std::fabs(a) <= std::fabs(b) ? i : (i + 1) % steps);
  }
  int pick = (r.d1_responsive + steps / 4) % steps;
  int best_dist = steps;
  for (int z : r.orthogonal_zeros) {
    if (z == r.d1_responsive) continue;
    const int dist = std::min(z, steps - z);  // angular distance to 0
    if (dist < best_dist) {
      best_dist = dist;
      pick = z;
    }
  }
  r.d2_orthogonal = pick;

  // 2.128 over the whole grid.
  r.inv_condition.assign(static_cast<std::size_t>(steps) * steps, 0.0);
  double bestJ = -1;
  for (int i = 0; i < steps; ++i)
    for (int j = 0; j < steps; ++j) {
      eval(i, j, &L);
      const double c = condition_number(L, 6);
      const double J = std::isfinite(c) && c > 0 ? 1.0 / c : 0.0;
      r.inv_condition[static_cast<std::size_t>(i) * steps + j] = J;
      if (J > bestJ) {
        bestJ = J;
        r.d1_joint = i;
        r.d2_joint = j;
      }
    }
  r.condition_joint = 1.0 / bestJ;
  eval(r.d1_responsive, r.d2_orthogonal, &L);
  r.condition_orthogonal = condition_number(L, 6);
  eval(0, steps / 4, &L);
  r.condition_default = condition_number(L, 6);
  return r;
}

}  // namespace phomo
