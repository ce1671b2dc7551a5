# The tilted 4.4.5 grid of 6dof-texture.yml (1.8-2.0 m, +-0.2 m laterally, 25 deg about
# the optical axis, tilts of 0 and +-15 deg about x and y: 243 starts) on a second dense
# texture, gravel (homogeneous: no large-scale structure), for the shipped default.
# Converged: final SSD below 1 and the pose within 1 mm and 0.1 deg.
scene: gravel.scene.yml
desired: [0.0, 0.0, 1.8, 0.0, 0.0, 0.1745]
grid:
  depths: [1.8, 1.9, 2.0]
  half_extent: 0.2
  lateral: 9
  rotation_z_deg: 25
  tilts_deg: [-15, 0, 15]
control: {iterations: 300, dt: 0.04}
criteria: {error: 1.0e-10, ssd: 1.0, pose_m: 1.0e-3, pose_deg: 0.1}
methods:
# the shipped controller configuration, exactly as phomo-ctl runs it (homography)
  - {name: default, config: default}
