# Held out (issue 11): a brick wall (CC0 via scikit-image's data:
# CC0Textures, Bricks25): a periodic texture,
# the hard case for any alignment (shifts by one brick look alike), 3.5 x 3.5 m.
camera: {width: 320, height: 240, fovy: 45}
target: {generator: brick, width: 3.5, height: 3.5}
