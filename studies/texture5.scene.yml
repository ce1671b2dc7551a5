# Held out of every tuning: the simulator's generated fractal texture with another seed
# than the demo's (5, not 1), 3.5 x 3.5 m, larger than the view at every start.
camera: {width: 320, height: 240, fovy: 45}
target: {generator: texture, seed: 5, width: 3.5, height: 3.5, pixels: 2048}
