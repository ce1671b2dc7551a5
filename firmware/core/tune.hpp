// Shift-angle selection for the 6-DOF features (thesis 2.4.3), on the desired image:
//   responsiveness (2.123)  F1(D1) = ||(L_p1^wx, L_p1^wy)||, D1* = argmax F1
//   orthogonality  (2.127)  F2(D2) = L_p1 . L_p2 / ||L_p2|| (wx, wy parts) with D1 = D1*;
//                           D2* = the zero of F2 closest to 0 degrees
//   conditioning   (2.128)  J(D1, D2) = 1 / cond(L_s), (D1, D2)* = argmax J
// over a grid of `steps` angles in [0, 360) degrees. Build-time work, not per frame.
#pragma once

#include <vector>

#include "features.hpp"

namespace phomo {

struct TuneResult {
  int steps = 360;
  double step_deg = 1.0;
  std::vector<double> responsiveness;   // F1 per D1
  std::vector<double> orthogonality;    // F2 per D2 (at D1*)
  std::vector<double> inv_condition;    // J, row-major [D1][D2]
  std::vector<int> responsiveness_maxima;  // grid indices within 1e-6 of the maximum
  std::vector<int> orthogonal_zeros;       // sign changes / exact zeros of F2
  int d1_responsive = 0, d2_orthogonal = 0;  // chosen by 2.123 + 2.127
  int d1_joint = 0, d2_joint = 0;            // chosen by 2.128
  double condition_joint = 0, condition_orthogonal = 0, condition_default = 0;  // default: 0, 90
};

// m: moments of the desired image (order >= 3), Lm: rows of its order <= 3 moments at Z*.
TuneResult tune_shift_angles(const FeatureParams& base, const double* m, const double* Lm, int steps = 360);

}  // namespace phomo
