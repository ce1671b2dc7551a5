# At the goal, part of the view hidden (issue 20): the camera starts at the taught pose and a
# flat grey card covers a quarter or half of the view, still, or one crosses it. The card
# is not the taught scene: the camera must not move (final pose within 1 mm and 0.1 deg of
# the goal; the SSD criterion compares with the goal's view with the card).
scene: painting.scene.yml
desired: [0.0, 0.0, 1.2, 0.0, 0.0, 0.0]
starts: [[0.0, 0.0, 1.2, 0.0, 0.0, 0.0]]
control: {iterations: 200, dt: 0.04, settle: 0}
criteria: {error: 1.0e-300, ssd: 1.0, pose_m: 1.0e-3, pose_deg: 0.1}  # every frame runs: no early stop on an exact fit
conditions:
  - {name: clean}
  - {name: quarter, faults: {occluder: {size: 1.0, speed: 0.0, x0: 0.83, gray: 0.5}}}
  - {name: half, faults: {occluder: {size: 1.0, speed: 0.0, x0: 0.5, gray: 0.5}}}
  - {name: crossing, faults: {occluder: {size: 1.0, speed: 0.2, x0: 1.5, gray: 0.5}}}
methods:
  - {name: default, config: default}
# kind patch: the moment law on the taught patch's moments (docs/method.md); not tuned here
  - {name: patch, config: default, kind: patch, lhat: current}
  - {name: no_light_model, config: default, homography_photometric: 0, homography_verify_cells: 0}
