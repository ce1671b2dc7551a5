# Beyond the thesis: where the six-DOF basin is. The 6dof-texture grid scaled down: desired
# pose 1.8 m above the painting, parallel, rotated 10 deg about the optical axis; 243
# starts on a 9 x 9 lateral grid of +-0.05 m at depths 1.8, 1.85, 1.9 m, each rotated 10 deg
# about the optical axis and tilted about x and y by one of the 9 combinations of
# {-5, 0, 5} deg (cell (gx, gy): rx = tilts[gy % 3], ry = tilts[gx % 3]); six-DOF features
# and laws; L at the desired pose with Z*; lambda = 2; 300 iterations; dt = 0.04 s.
scene: painting.scene.yml
desired: [0.0, 0.0, 1.8, 0.0, 0.0, 0.1745]
grid:
  depths: [1.8, 1.85, 1.9]
  half_extent: 0.05
  lateral: 9
  rotation_z_deg: 10
  tilts_deg: [-5, 0, 5]
control: {iterations: 300, dt: 0.04}
# converged: the final per-pixel SSD (0-255) below 1 and the pose within 1 mm and 1 deg
criteria: {error: 1.0e-10, ssd: 1.0, pose_m: 1.0e-3, pose_deg: 1.0}
methods:
# the shipped controller configuration, exactly as phomo-ctl runs it
  - {name: default, config: default}
# the default before (the partitioned hybrid)
  - {name: partitioned, config: default, kind: hybrid}
  - {name: gauss_moments, kind: moments, weight: gauss, border: 0.01, features: 6dof, lhat: desired, gain: 2.0}
  - {name: quartic_moments, kind: moments, weight: quartic, border: 0.01, features: 6dof, lhat: desired, gain: 2.0}
  - {name: luminance_lm, kind: luminance, law: levenberg_marquardt, mu: 0.01, features: 6dof, gain: 2.0}
  - {name: hybrid, kind: hybrid, weight: quartic, border: 0.01, features: 6dof, lhat: desired, gain: 2.0, luminance_gain: 1.0}
