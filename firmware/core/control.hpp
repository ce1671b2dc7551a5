// The control law v = -lambda Lhat^-1 (s - s*) (thesis 1.20) over the DOF a feature set
// controls, with a solve that stays defined when Lhat is ill-conditioned, and velocity
// saturation that keeps the direction of the twist.
#pragma once

#include <array>

#include "features.hpp"
#include "pose.hpp"

namespace phomo {

enum class LhatMode { current = 0, desired = 1, mean = 2 };
const char* lhat_mode_name(LhatMode m);
bool parse_lhat_mode(const std::string& s, LhatMode* out);

struct ControlParams {
  double gain = 2.0;           // lambda
  LhatMode lhat = LhatMode::desired;
  double max_condition = 1e6;  // above it the solve is damped and the step flagged
  // Damped steps in a row (neither Lhat nor L* conditioned) before the final hold: a zero
  // twist until a conditioned frame comes (the operator moves the robot, or re-teaches).
  int max_damped_frames = 50;
  // Speed limits, always applied: 0 (or a negative or NaN limit) holds the camera still; only
  // an infinite limit (a kinematic study's) lets any speed through.
  double max_linear = 0.2;     // m/s
  double max_angular = 0.5;    // rad/s
};

struct ControlResult {
  Vector6d twist = Vector6d::Zero();
  double condition = 0;     // of the square Lhat actually solved
  bool damped = false;      // condition exceeded max_condition: damped least squares used
  bool saturated = false;   // twist scaled down to the limits
  bool finite = true;
};

// Lhat from the current and desired matrices by mode.
void lhat_from(LhatMode mode, const FeatureMatrix& L, const FeatureMatrix& L_star, FeatureMatrix* Lhat);

// v = -gain Lhat^-1 e on the controlled columns (others zero). n = number of features.
ControlResult control_step(const ControlParams& c, const FeatureParams& f, const FeatureMatrix& Lhat,
                           const FeatureVector& e);

// Scale v so that |v_lin| <= max_linear and |w| <= max_angular (0, negative or NaN: v becomes
// zero; INFINITY: no limit).
bool saturate(Vector6d* v, double max_linear, double max_angular);
// Acceleration limits a robot driver expects: the change from the previous twist to the
// next over dt is scaled down whole (its direction kept) so that |dv|/dt <= max_linear_accel
// and |dw|/dt <= max_angular_accel (0, negative or NaN: no change at all; INFINITY: no limit).
// Returns true when it limited.
bool limit_acceleration(const Vector6d& previous, Vector6d* next, double dt, double max_linear_accel,
                        double max_angular_accel);

// Condition number (largest / smallest singular value) of the n x n block.
double condition_number(const Eigen::Matrix<double, 6, 6>& M, int n);
// Condition number of the square block of Lhat that control_step solves for feature set f.
double lhat_condition(const FeatureParams& f, const FeatureMatrix& Lhat);

}  // namespace phomo
