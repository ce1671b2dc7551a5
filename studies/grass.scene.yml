# Held out (issue 11): a natural texture no setting was chosen on (CC0 grass via scikit-image's
# data: linolafett, Grass 01), 3.5 x 3.5 m, larger than the view at every start.
camera: {width: 320, height: 240, fovy: 45}
target: {generator: grass, width: 3.5, height: 3.5}
