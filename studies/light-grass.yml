# A changed light between teach and servo (issue 20), on grass (held out: never run in a
# changed light before its figures; the light model, the verification and the rules since were
# chosen on the astronaut, gravel and rocket): taught in the clean scene, servoed from every
# 4.5.1 sign combination under each condition (gain, bias, a left-to-right gain gradient of
# +-20 %, and the clean scene as the reference).
# Converged: final SSD (against the goal's view in the same light) below 1 and the pose
# within 1 mm and 0.1 deg; claimed_converged / false_converged: the runs the controller
# would have reported CONVERGED, and those it would have farther than that from the goal.
scene: grass.scene.yml
desired: [0.0, 0.0, 1.2, 0.0, 0.0, 0.0]
displacement: {translation: [0.05, 0.125, 0.10], rotation_deg: [5, 5, 25]}
control: {iterations: 300, dt: 0.04}
criteria: {error: 1.0e-10, ssd: 1.0, pose_m: 1.0e-4, pose_deg: 0.01}  # the goal of issue 20: 0.1 mm, 0.01 deg
conditions:
  - {name: clean}
  - {name: gain0.6, faults: {gain: 0.6}}
  - {name: gain0.8, faults: {gain: 0.8}}
  - {name: gain1.25, faults: {gain: 1.25}}
  - {name: gain1.5, faults: {gain: 1.5}}
  - {name: bias-30, faults: {bias: -30}}
  - {name: bias+30, faults: {bias: 30}}
  - {name: gradient+20, faults: {gradient: 0.2}}
  - {name: gradient-20, faults: {gradient: -0.2}}
methods:
  - {name: default, config: default}
# kind patch: the moment law on the taught patch's moments (docs/method.md); not tuned here
  - {name: patch, config: default, kind: patch, lhat: current}
