# Held out (issue 11): no setting was chosen on this texture.
# Thesis 4.5.1 in six DOF: desired pose 1.2 m above the target,
# parallel; the 64 starts are every sign combination of the displacement [5, 12.5, 10] cm
# and [5, 5, 25] deg (theta-u) of the camera from the desired pose; 300 iterations of
# 0.04 s. Converged: final SSD below 1 and the pose within 1 mm and 0.1 deg.
scene: brick.scene.yml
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
