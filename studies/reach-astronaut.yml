# Scale and reach (issue 20), on the astronaut: taught at 1.2 m, starts at depths from 0.6 to
# 2.4 m (0.5-2x the taught scale), shifted by up to 10 cm and turned 25 deg about the optical
# axis, and tilted by 0 or +-15 deg; converged within 1 mm and 0.1 deg.
scene: painting.scene.yml
desired: [0.0, 0.0, 1.2, 0.0, 0.0, 0.0]
grid: {depths: [0.6, 0.8, 1.8, 2.4], half_extent: 0.1, lateral: 3, rotation_z_deg: 25, tilts_deg: [0, 15, -15]}
control: {iterations: 300, dt: 0.04}
criteria: {error: 1.0e-10, ssd: 1.0, pose_m: 1.0e-3, pose_deg: 0.1}
methods:
  - {name: default, config: default}
# kind patch: the moment law on the taught patch's moments (docs/method.md); not tuned here
  - {name: patch, config: default, kind: patch, lhat: current}
# the default without the scale search (as landed before issue 20)
  - {name: no_scale_search, config: default, homography_max_scale: 1}
