# Held out of every tuning: a public-domain photograph (SpaceX's DSCOVR launch, 640 x
# 427: sky, smoke, the pad), 5.0 x 3.33 m (its aspect), larger than the view at every start.
camera: {width: 320, height: 240, fovy: 45}
target: {generator: rocket, width: 5.0, height: 3.33}
