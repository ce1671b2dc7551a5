# Beyond the thesis: its 4.4.5 grid in six DOF. Desired pose 1.8 m above the painting,
# parallel, rotated 10 deg about the optical axis; 243 starts on a 9 x 9 lateral grid
# (+-0.2 m) at depths 1.8, 1.9, 2.0 m, each rotated 25 deg about the optical axis and
# tilted about x and y by one of the 9 combinations of {-15, 0, 15} deg (cell (gx, gy)
# takes rx = tilts[gy % 3], ry = tilts[gx % 3]: every 3 x 3 block holds all nine);
# six-DOF features and laws; L at the desired pose with Z*; lambda = 2; 300 iterations.
scene: painting.scene.yml
desired: [0.0, 0.0, 1.8, 0.0, 0.0, 0.1745]
grid:
  depths: [1.8, 1.9, 2.0]
  half_extent: 0.2
  lateral: 9
  rotation_z_deg: 25
  tilts_deg: [-15, 0, 15]
control: {iterations: 300, dt: 0.04}
# converged: the final per-pixel SSD (0-255) below 1 and the pose within 1 mm and 0.1 deg
# (the accuracy the thesis reports for its converged runs); the thesis's 1e-10 feature
# error is below the 8-bit quantization floor of these images and is not required
criteria: {error: 1.0e-10, ssd: 1.0, pose_m: 1.0e-3, pose_deg: 0.1}
methods:
# the shipped controller configuration, exactly as phomo-ctl runs it (homography)
  - {name: default, config: default}
# the same with the finest level 160 pixels wide (half resolution here)
  - {name: homography_160, config: default, homography_finest_width: 160}
# the default before (the partitioned hybrid)
  - {name: partitioned, config: default, kind: hybrid}
  - {name: plain_moments, kind: moments, weight: none, features: 6dof, lhat: desired, gain: 2.0}
  - {name: gauss_moments, kind: moments, weight: gauss, border: 0.01, features: 6dof, lhat: desired, gain: 2.0}
  - {name: quartic_moments, kind: moments, weight: quartic, border: 0.01, features: 6dof, lhat: desired, gain: 2.0}
  - {name: luminance_gn, kind: luminance, law: gauss_newton, features: 6dof, gain: 2.0}
  - {name: luminance_lm, kind: luminance, law: levenberg_marquardt, mu: 0.01, features: 6dof, gain: 2.0}
  - {name: hybrid, kind: hybrid, weight: quartic, border: 0.01, features: 6dof, lhat: desired, gain: 2.0, luminance_gain: 1.0}
# beyond the thesis's protocol: a wider weight (0.1 at the inscribed border radius instead
# of 0.01), and Lhat = (L + L*) / 2 with the current L at the parallel plane Z*
  - {name: quartic_b01, kind: moments, weight: quartic, border: 0.1, features: 6dof, lhat: desired, gain: 2.0}
  - {name: hybrid_b01, kind: hybrid, weight: quartic, border: 0.1, features: 6dof, lhat: desired, gain: 2.0, luminance_gain: 1.0}
  - {name: quartic_lmean, kind: moments, weight: quartic, border: 0.01, features: 6dof, lhat: mean, gain: 2.0}
