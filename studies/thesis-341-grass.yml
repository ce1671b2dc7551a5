# The thesis's 3.4.1 tasks (its Fig. 3.3-3.7), on a 0.6 m grass target (held out: never run
# before its figures) on black seen from 1.2 m, parallel (the thesis does not give its desired
# pose or target size): the displacement [1, 1, 1] m and [25, 10, 55] deg, in every sign
# combination that keeps the whole target in view at the start (displacement.in_view: 1, the
# thesis's zero border assumption; the others are left out and keep their numbers in the map).
# Its "large motions" ([2, 1, 1] m, [25, 30, 55] deg): studies/thesis-341-large-grass.yml.
# Converged: final SSD below 1, the pose within 1 mm and 0.1 deg.
scene: target-grass.scene.yml
desired: [0.0, 0.0, 1.2, 0.0, 0.0, 0.0]
displacement: {translation: [1.0, 1.0, 1.0], rotation_deg: [25, 10, 55], in_view: 1.0}
control: {iterations: 600, dt: 0.04}  # 2.45 m at the default's 0.2 m/s: 300 frames at least
criteria: {error: 1.0e-10, ssd: 1.0, pose_m: 1.0e-3, pose_deg: 0.1}
methods:
# the shipped controller configuration, exactly as phomo-ctl runs it
  - {name: default, config: default}
# the default without the first frame's moment candidates (the grid of rotations, scales and
# shifts alone)
  - {name: no_moment_starts, config: default, homography_moment_starts: 0}
# the moment law on the taught patch's moments (kind patch), current L; not tuned here
  - {name: patch, config: default, kind: patch, lhat: current}
# the thesis's law for the task: plain photometric moments (no weight: the zero border
# assumption), xn yn an rs3(0 deg) rs3(90 deg) alpha, current L at the true depth, lambda 1
  - {name: thesis_341, kind: moments, weight: none, features: 6dof, lhat: current, plane: true, gain: 1.0}
