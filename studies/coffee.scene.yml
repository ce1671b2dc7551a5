# Held out of every tuning: a CC0 photograph (a coffee cup on a wooden table, 600 x 400),
# 5.0 x 3.33 m (its aspect), larger than the view at every start.
camera: {width: 320, height: 240, fovy: 45}
target: {generator: coffee, width: 5.0, height: 3.33}
