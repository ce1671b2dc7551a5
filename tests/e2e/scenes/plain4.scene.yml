# 4 DOF, plain moments: a small target on black, fully in view (the zero-border assumption)
camera: {width: 320, height: 240, fovy: 45}
target: {generator: texture, seed: 3, width: 0.5, height: 0.4, pixels: 1024, black_surround: true}
poses:
  desired: [0.0, 0.0, 1.0, 0.0, 0.0, 0.2]
  start: [0.04, -0.03, 1.15, 0.0, 0.0, 0.55]
