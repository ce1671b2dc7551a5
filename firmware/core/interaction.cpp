#include "interaction.hpp"

#include <cmath>
#include <stdexcept>

namespace phomo {

void point_velocity_field(int dof, const Plane& pl, FieldPoly* xd, FieldPoly* yd) {
  using P = FieldPoly;
  // inverse depth 1/Z = A x + B y + C
  const P iz = P::monomial(1, 0, pl.A) + P::monomial(0, 1, pl.B) + P::constant(pl.C);
  const P x = P::monomial(1, 0), y = P::monomial(0, 1), one = P::constant(1.0);
  P zero;
  switch (dof) {
    case kVx: *xd = iz * -1.0; *yd = zero; break;
    case kVy: *xd = zero; *yd = iz * -1.0; break;
    case kVz: *xd = x * iz; *yd = y * iz; break;
    case kWx: *xd = x * y; *yd = one + y * y; break;
    case kWy: *xd = (one + x * x) * -1.0; *yd = (x * y) * -1.0; break;
    case kWz: *xd = y; *yd = x * -1.0; break;
    default: throw std::invalid_argument("dof must be in [0, 6)");
  }
}

FieldPoly interaction_integrand(int p, int q, int dof, const Weight& weight, const Plane& plane) {
  FieldPoly xd, yd;
  point_velocity_field(dof, plane, &xd, &yd);
  const FieldPoly f = FieldPoly::monomial(p, q);
  FieldPoly g = (f * xd).dx() + (f * yd).dy();  // div(f v)
  const int n = weight.n();
  if (n > 0 && weight.a != 0.0) {
    // v . grad w = -2 n a r^(2n-2) (x xdot + y ydot) w
    const FieldPoly x = FieldPoly::monomial(1, 0), y = FieldPoly::monomial(0, 1);
    const FieldPoly r2 = x * x + y * y;
    FieldPoly r2n2 = FieldPoly::constant(1.0);
    for (int i = 1; i < n; ++i) r2n2 = r2n2 * r2;
    g = g + (r2n2 * f * (x * xd + y * yd)) * (-2.0 * n * weight.a);
  }
  return g;
}

InteractionModel make_interaction_model(const Weight& weight, int moment_order) {
  if (moment_order < 0 || moment_order > kMaxOrder)
    throw std::invalid_argument("moment order out of range");
  InteractionModel im;
  im.weight = weight;
  im.moment_order = moment_order;
  im.l_order = moment_order - weight.extra_orders();
  const int count = im.l_count();
  im.begin.reserve(count * 6 + 1);
  // The integrand is linear in (A, B, C) with a plane-free part: four evaluations
  // separate the coefficient of each monomial into its A, B, C and constant parts.
  const Plane basis[4] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  for (int idx = 0; idx < count; ++idx) {
    int p, q;
    moment_pq(idx, &p, &q);
    for (int dof = 0; dof < 6; ++dof) {
      im.begin.push_back(static_cast<int>(im.terms.size()));
      FieldPoly g[4];
      for (int b = 0; b < 4; ++b) g[b] = interaction_integrand(p, q, dof, weight, basis[b]);
      for (int i = 0; i <= moment_order; ++i)
        for (int k = 0; i + k <= moment_order; ++k) {
          const double c1 = g[0].get(i, k);
          InteractionTerm t{moment_index(i, k),
                            {g[1].get(i, k) - c1, g[2].get(i, k) - c1, g[3].get(i, k) - c1, c1}};
          if (t.coef[0] != 0 || t.coef[1] != 0 || t.coef[2] != 0 || t.coef[3] != 0)
            im.terms.push_back(t);
        }
      // Everything the derivation produced must be covered by the moments we have.
      for (int b = 0; b < 4; ++b)
        if (g[b].degree() > moment_order)
          throw std::logic_error("interaction integrand exceeds the available moment order");
    }
  }
  im.begin.push_back(static_cast<int>(im.terms.size()));
  return im;
}

void evaluate_interaction(const InteractionModel& im, const double* m, const Plane& pl,
                          double* L) {
  const int rows = im.l_count() * 6;
  for (int r = 0; r < rows; ++r) {
    double s = 0.0;
    for (int t = im.begin[r]; t < im.begin[r + 1]; ++t) {
      const InteractionTerm& term = im.terms[t];
      const double c = term.coef[0] * pl.A + term.coef[1] * pl.B + term.coef[2] * pl.C + term.coef[3];
      s += c * m[term.src];
    }
    L[r] = s;
  }
}

}  // namespace phomo
