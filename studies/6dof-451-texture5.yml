# Thesis 4.5.1 in six DOF on the generated texture, seed 5: HELD OUT: no setting was chosen on this texture. Desired pose 1.2 m above the target,
# parallel; the 64 starts are every sign combination of the displacement [5, 12.5, 10] cm
# and [5, 5, 25] deg (theta-u) of the camera from the desired pose; 300 iterations of
# 0.04 s. Converged: final SSD below 1 and the pose within 1 mm and 0.1 deg.
scene: texture5.scene.yml
desired: [0.0, 0.0, 1.2, 0.0, 0.0, 0.0]
displacement: {translation: [0.05, 0.125, 0.10], rotation_deg: [5, 5, 25]}
control: {iterations: 300, dt: 0.04}
criteria: {error: 1.0e-10, ssd: 1.0, pose_m: 1.0e-3, pose_deg: 0.1}
methods:
# the shipped controller configuration, exactly as phomo-ctl runs it: the taught image
# aligned by the plane's homography (finest level 320 pixels wide: full resolution here),
# the position-based law
  - {name: default, config: default}
# the moment law on the taught patch's moments (kind patch: xn, yn, an, tx, ty, alpha of the
# taught image carried into the frame by the default's alignment, their exact L at the
# alignment's plane, current L); nothing of it tuned on this texture
  - {name: patch, config: default, kind: patch, lhat: current}
# the same summed on the level above the finest (a quarter of the samples: 0.17 ms against 0.65)
  - {name: patch_level1, config: default, kind: patch, lhat: current, patch_level: 1}
# the same with the finest level 160 pixels wide (half resolution here)
  - {name: homography_160, config: default, homography_finest_width: 160}
# the default before (partitioned: 4-DOF moments on vx vy vz wz with Lhat mean, then the
# six-DOF luminance, coarse to fine)
  - {name: partitioned, config: default, kind: hybrid}
# the same with L*
  - {name: partitioned_lstar, config: default, kind: hybrid, lhat: desired}
# the six-DOF hybrid with the speed limits and the coarse-to-fine luminance
  - {name: hybrid6_levels, config: hybrid6.ctl.yml}
# the default before this study: the hybrid on the six-DOF moment features
  - {name: previous_default, config: default, kind: hybrid, features: 6dof, dof: 6, lhat: desired, gain: 1.0, luminance_level_width: 0, luminance_scale: 1, to_luminance: 2.0e-3, to_moments: 2.0e-2}
# the previous default with the coarse-to-fine luminance levels
  - {name: previous_levels, config: hybrid6.ctl.yml, gain: 1.0, to_luminance: 2.0e-3}
# the thesis's law for this task: 6-DOF quartic moments, current L (the plane estimated
# online), lambda 1.5
  - {name: thesis_current, kind: moments, weight: quartic, border: 0.01, features: 6dof, lhat: current, plane: estimated, gain: 1.5}
# the hybrid on the six-DOF moment features at lambda 2, no speed limit
  - {name: hybrid6, kind: hybrid, weight: quartic, border: 0.01, features: 6dof, lhat: desired, gain: 2.0, luminance_gain: 1.0}
