# Noise and an occluder between teach and servo (issue 20), on the astronaut: taught in the
# clean scene, servoed from the 4.5.1 sign combinations with Gaussian pixel noise, or with a
# grey card 0.4 m wide sliding across the target at 0.1 m/s from t = 1 s (it crosses the
# view while the camera moves: the controller holds while the view is not verified, and
# resumes).
scene: painting.scene.yml
desired: [0.0, 0.0, 1.2, 0.0, 0.0, 0.0]
displacement: {translation: [0.05, 0.125, 0.10], rotation_deg: [5, 5, 25]}
control: {iterations: 400, dt: 0.04}
criteria: {error: 1.0e-10, ssd: 1.0, pose_m: 1.0e-3, pose_deg: 0.1}
conditions:
  - {name: noise5, faults: {noise_sigma: 5}}
  - {name: noise10, faults: {noise_sigma: 10}}
  - {name: noise20, faults: {noise_sigma: 20}}
  - {name: occluder, faults: {occluder: {size: 0.4, speed: 0.1, start: 1.0, x0: 1.0, gray: 0.5}}}
methods:
  - {name: default, config: default}
# kind patch: the moment law on the taught patch's moments (docs/method.md); not tuned here
  - {name: patch, config: default, kind: patch, lhat: current}
