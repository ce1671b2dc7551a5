# Thesis 4.5.1 in six DOF on rocket: HELD OUT: no setting was chosen on this texture. Desired pose 1.2 m above the target,
# parallel; the 64 starts are every sign combination of the displacement [5, 12.5, 10] cm
# and [5, 5, 25] deg (theta-u) of the camera from the desired pose; 300 iterations of
# 0.04 s. Converged: final SSD below 1 and the pose within 1 mm and 0.1 deg.
scene: rocket.scene.yml
desired: [0.0, 0.0, 1.2, 0.0, 0.0, 0.0]
displacement: {translation: [0.05, 0.125, 0.10], rotation_deg: [5, 5, 25]}
control: {iterations: 300, dt: 0.04}
criteria: {error: 1.0e-10, ssd: 1.0, pose_m: 1.0e-3, pose_deg: 0.1}
methods:
# the shipped controller configuration, exactly as phomo-ctl runs it
  - {name: default, config: default}
# the thesis's law for this task: 6-DOF quartic moments, current L (the plane estimated
# online), lambda 1.5
  - {name: thesis_current, kind: moments, weight: quartic, border: 0.01, features: 6dof, lhat: current, plane: estimated, gain: 1.5}
# the hybrid on the six-DOF moment features
  - {name: hybrid6, kind: hybrid, weight: quartic, border: 0.01, features: 6dof, lhat: desired, gain: 2.0, luminance_gain: 1.0}
# partitioned: 4-DOF moments (vx vy vz wz), then the luminance over all six DOF on images
# averaged over 8 x 8 blocks; the luminance keeps the hand until its SSD grows
  - {name: partitioned, kind: hybrid, weight: quartic, border: 0.01, features: 4dof, dof: 6, lhat: desired, gain: 2.0, luminance_gain: 1.0, luminance_scale: 8, to_moments: 0.2, max_linear: 0.2, max_angular: 0.5}
  - {name: partitioned_mean, kind: hybrid, weight: quartic, border: 0.01, features: 4dof, dof: 6, lhat: mean, gain: 2.0, luminance_gain: 1.0, luminance_scale: 8, to_moments: 0.2, max_linear: 0.2, max_angular: 0.5}
