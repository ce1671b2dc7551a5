# A natural dense texture (CC0 gravel) larger than the view at every start: parts of it
# enter and leave the view as the camera moves.
camera: {width: 320, height: 240, fovy: 45}
target: {generator: gravel, width: 3.5, height: 3.5}
