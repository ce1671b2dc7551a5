// Interaction matrices L_mpq (1x6, columns vx vy vz wx wy wz) of raw weighted
// photometric moments, derived mechanically from the divergence form
//
//   L_mpq[j] = integral of I div( x^p y^q w (xdot_j, ydot_j) )       (boundary term dropped)
//            = integral of w I [ div(x^p y^q v_j) - 2 n a r^(2n-2) x^p y^q (x xdot_j + y ydot_j) ]
//
// for w = K exp(-a r^(2n)) and the image-point velocity field v_j of a planar scene
// 1/Z = A x + B y + C. The bracket is a polynomial in (x, y); replacing each monomial
// x^i y^k by m_ik gives L as a linear combination of the same weighted moments. The
// polynomials are built once (model) with the coefficient of each monomial split into its
// A, B, C and constant parts, so the per-frame evaluation is a short dot product for any
// plane and allocates nothing.
#pragma once

#include <vector>

#include "moments.hpp"
#include "poly.hpp"
#include "weights.hpp"

namespace phomo {

// 1/Z = A x + B y + C in normalized coordinates. A fronto-parallel plane at depth Z:
// A = B = 0, C = 1/Z. From the plane's unit normal n and distance d in the camera frame
// (n.X = d): A = n_x/d, B = n_y/d, C = n_z/d.
struct Plane {
  double A = 0, B = 0, C = 1;
  static Plane parallel(double Z) { return Plane{0, 0, 1.0 / Z}; }
};

enum Dof { kVx = 0, kVy, kVz, kWx, kWy, kWz };
constexpr const char* kDofNames[6] = {"vx", "vy", "vz", "wx", "wy", "wz"};

// Degree bound of every polynomial the derivation forms for moments up to kMaxOrder.
constexpr int kPolyDegree = kMaxOrder + 2;
using FieldPoly = Poly<kPolyDegree>;

// Image-point velocity (xdot, ydot) of DOF `dof` as polynomials in (x, y) (thesis 1.50).
void point_velocity_field(int dof, const Plane& plane, FieldPoly* xdot, FieldPoly* ydot);

// The integrand polynomial of L_mpq[dof] for one plane (see the header comment).
FieldPoly interaction_integrand(int p, int q, int dof, const Weight& weight, const Plane& plane);

struct InteractionTerm {
  int src;       // moment index whose value the term multiplies
  double coef[4];  // coefficient = coef[0] A + coef[1] B + coef[2] C + coef[3]
};

struct InteractionModel {
  Weight weight;
  int moment_order = 0;  // order of the moments available
  int l_order = -1;      // highest moment order whose L can be formed (order - extra)
  std::vector<int> begin;               // (l_count*6 + 1) offsets into terms
  std::vector<InteractionTerm> terms;
  int l_count() const { return l_order < 0 ? 0 : moment_count(l_order); }
};

InteractionModel make_interaction_model(const Weight& weight, int moment_order);

// L for every moment of order <= l_order, row-major l_count x 6, from the moments m
// (moment_count(moment_order) values computed with the same weight).
void evaluate_interaction(const InteractionModel& model, const double* m, const Plane& plane,
                          double* L);

}  // namespace phomo
