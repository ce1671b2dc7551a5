# the 4-DOF plain-moments task on the arm plant: the camera on the flange, every twist
# through the driver (Jacobian, damped least squares, joint limits) at 1 kHz
camera: {width: 320, height: 240, fovy: 45}
target: {generator: texture, seed: 3, width: 0.5, height: 0.4, pixels: 1024, black_surround: true}
plant: {type: arm}
poses:
  desired: [0.0, 0.0, 1.0, 0.0, 0.0, 0.2]
  start: [0.04, -0.03, 1.15, 0.0, 0.0, 0.55]
