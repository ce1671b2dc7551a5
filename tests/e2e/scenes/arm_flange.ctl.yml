# plain4.ctl.yml, publishing the flange twist too (the same eMc as the scene's hand_eye)
method:
  kind: "moments"
  weight: "none"
  features: "4dof"
control:
  gain: 1.0
  lhat: "desired"
  zstar: 1.0
  max_linear_accel: 0.5
  max_angular_accel: 2.0
converged:
  error: 2.0e-4
  frames: 5
lcm:
  flange_twist: "PHOMO_FLANGE_TWIST"
robot:
  hand_eye: [0.01, 0.03, 0.05, 0.0, 0.0, 2.5]
