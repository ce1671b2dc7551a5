# Half the view (issue 20): taught 1.2 m above the astronaut (the default was tuned on it),
# parallel; each start sees 32-58 % of the taught pixels (the camera shifted by up to 0.8 m
# sideways, past the first frame's search range of 0.4 normalized units), turned about its
# axis, some 10 cm nearer or farther. The camera pose cMo of each start is given (a shift of
# the camera by +d is a target at -d). Converged: final SSD below 1, the pose within 1 mm, 0.1 deg.
scene: painting.scene.yml
desired: [0.0, 0.0, 1.2, 0.0, 0.0, 0.0]
starts:
  - [-0.660, -0.000, 1.200, 0.0, 0.0, 0.2618]  # x +0.66 m: 50 % of the taught pixels in view, +15 deg about the axis
  - [0.660, -0.000, 1.200, 0.0, 0.0, -0.2618]  # x -0.66 m: 50 % of the taught pixels in view, -15 deg about the axis
  - [-0.800, -0.000, 1.200, 0.0, 0.0, 0.2618]  # x +0.80 m: 40 % of the taught pixels in view, +15 deg about the axis
  - [0.800, -0.000, 1.200, 0.0, 0.0, -0.2618]  # x -0.80 m: 40 % of the taught pixels in view, -15 deg about the axis
  - [-0.000, -0.500, 1.200, 0.0, 0.0, -0.2618]  # y +0.50 m: 50 %, -15 deg about the axis
  - [-0.000, 0.500, 1.200, 0.0, 0.0, 0.2618]  # y -0.50 m: 50 %, +15 deg about the axis
  - [-0.000, -0.620, 1.200, 0.0, 0.0, -0.2618]  # y +0.62 m: 38 %, -15 deg about the axis
  - [-0.000, 0.620, 1.200, 0.0, 0.0, 0.2618]  # y -0.62 m: 38 %, +15 deg about the axis
  - [-0.420, -0.320, 1.200, 0.0, 0.0, 0.1745]  # diagonal: a third of the view off in x and in y: 46 %, +10 deg about the axis
  - [-0.420, 0.320, 1.200, 0.0, 0.0, -0.1745]  # diagonal: a third of the view off in x and in y: 46 %, -10 deg about the axis
  - [0.420, -0.320, 1.200, 0.0, 0.0, -0.1745]  # diagonal: a third of the view off in x and in y: 46 %, -10 deg about the axis
  - [0.420, 0.320, 1.200, 0.0, 0.0, 0.1745]  # diagonal: a third of the view off in x and in y: 46 %, +10 deg about the axis
  - [-0.600, -0.000, 1.300, 0.0, 0.0, 0.3491]  # x +0.60 m at 1.3 m, +20 deg about the axis
  - [0.600, -0.000, 1.100, 0.0, 0.0, -0.3491]  # x -0.60 m at 1.1 m, -20 deg about the axis
  - [-0.600, -0.000, 1.100, 0.0, 0.0, 0.3491]  # x +0.60 m at 1.1 m, +20 deg about the axis
  - [0.600, -0.000, 1.300, 0.0, 0.0, -0.3491]  # x -0.60 m at 1.3 m, -20 deg about the axis
control: {iterations: 400, dt: 0.04}
criteria: {error: 1.0e-10, ssd: 1.0, pose_m: 1.0e-3, pose_deg: 0.1}
methods:
  - {name: default, config: default}
# kind patch: the moment law on the taught patch's moments (docs/method.md); not tuned here
  - {name: patch, config: default, kind: patch, lhat: current}
# the first frame's shift search widened from 0.4 to 0.7 normalized units (the starts 0.5-0.67
# off; its grid 2.6 times larger)
  - {name: range_0.7, config: default, homography_range: 0.7}
