# The 6-DOF demo task (phomo-sim's default scene: its texture, desired and start poses)
# on the six-joint arm plant, driven through its Jacobian, with the shipped controller
# configuration.
camera: {width: 640, height: 480, fovy: 45}
target: {generator: texture, seed: 1, width: 3.0, height: 2.25, pixels: 2048, black_surround: true}
plant: {type: arm}
poses:
  desired: [0.0, 0.0, 1.2, 0.0, 0.0, 0.1745]
  start: [0.05, -0.12, 1.3, 0.0873, -0.0873, 0.5236]
