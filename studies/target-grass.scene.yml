# The thesis's 3.4.1 setting (its Fig. 3.3): a small target on a black floor, wholly in view
# at the desired pose, so that the zero border assumption holds there. Here the grass texture,
# 0.6 x 0.6 m on black, seen from 1.2 m (the view is 1.33 x 0.99 m there).
camera: {width: 320, height: 240, fovy: 45}
target: {generator: grass, width: 0.6, height: 0.6, black_surround: true}
