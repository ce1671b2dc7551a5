# Held out (issue 11): the generated texture with a seed no setting was chosen on.
camera: {width: 320, height: 240, fovy: 45}
target: {generator: texture, seed: 9, width: 3.5, height: 3.5, pixels: 2048}
