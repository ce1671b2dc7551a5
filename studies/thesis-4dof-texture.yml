# Thesis 4.4.5 protocol: desired pose 1.8 m above the target, parallel, rotated 10 deg
# about the optical axis; starts on a 9 x 9 lateral grid (+-0.2 m: the thesis does not
# give its extent) at depths 1.8, 1.9, 2.0 m, each rotated 25 deg about the optical axis;
# L at the desired pose with Z*; lambda = 2; 300 iterations; dt = 0.04 s.
scene: painting.scene.yml
desired: [0.0, 0.0, 1.8, 0.0, 0.0, 0.1745]
grid:
  depths: [1.8, 1.9, 2.0]
  half_extent: 0.2
  lateral: 9
  rotation_z_deg: 25
  tilts_deg: [0]
control: {iterations: 300, dt: 0.04}
# converged: the final per-pixel SSD (0-255) below 1 and the pose within 1 mm and 1 deg
# (the accuracy the thesis reports for its converged runs); the thesis's 1e-10 feature
# error is below the 8-bit quantization floor of these images and is not required
criteria: {error: 1.0e-10, ssd: 1.0, pose_m: 1.0e-3, pose_deg: 1.0}
methods:
# the shipped controller configuration (homography) restricted to 4 DOF
  - {name: default, config: default, dof: 4}
# the moment law on the taught patch's moments (kind patch) in 4 DOF: xn, yn, an, alpha of the
# taught image carried into the frame by the default's alignment, current L; not tuned here
  - {name: patch, config: default, kind: patch, dof: 4, lhat: current}
# the default before (the partitioned hybrid) restricted to 4 DOF
  - {name: partitioned, config: default, kind: hybrid, features: 4dof, dof: 4}
  - {name: plain_moments, kind: moments, weight: none, features: 4dof, lhat: desired, gain: 2.0}
  - {name: gauss_moments, kind: moments, weight: gauss, border: 0.01, features: 4dof, lhat: desired, gain: 2.0}
  - {name: quartic_moments, kind: moments, weight: quartic, border: 0.01, features: 4dof, lhat: desired, gain: 2.0}
  - {name: luminance_gn, kind: luminance, law: gauss_newton, features: 4dof, gain: 2.0}
  - {name: luminance_lm, kind: luminance, law: levenberg_marquardt, mu: 0.01, features: 4dof, gain: 2.0}
  - {name: hybrid, kind: hybrid, weight: quartic, border: 0.01, features: 4dof, lhat: desired, gain: 2.0, luminance_gain: 1.0}
# beyond the thesis's protocol: wider weights (0.1 and 0.03 at the inscribed border radius
# instead of 0.01), Lhat = (L + L*) / 2 with the current L at the parallel plane Z*, and
# the hybrid on the Gaussian weight
  - {name: quartic_b01, kind: moments, weight: quartic, border: 0.1, features: 4dof, lhat: desired, gain: 2.0}
  - {name: hybrid_b01, kind: hybrid, weight: quartic, border: 0.1, features: 4dof, lhat: desired, gain: 2.0, luminance_gain: 1.0}
  - {name: quartic_lmean, kind: moments, weight: quartic, border: 0.01, features: 4dof, lhat: mean, gain: 2.0}
  - {name: hybrid_gauss, kind: hybrid, weight: gauss, border: 0.01, features: 4dof, lhat: desired, gain: 2.0, luminance_gain: 1.0}
  - {name: gauss_lmean, kind: moments, weight: gauss, border: 0.01, features: 4dof, lhat: mean, gain: 2.0}
  - {name: quartic_b003, kind: moments, weight: quartic, border: 0.03, features: 4dof, lhat: desired, gain: 2.0}
