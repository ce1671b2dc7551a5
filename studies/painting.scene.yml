# The thesis's dense texture is a painting (Klimt) filling the view: structure at every
# scale. Ours is a public-domain photograph with the same property (NASA's astronaut
# portrait, gray), 3.5 x 3.5 m, larger than the view at every start of the 4.4.5 grid:
# parts of it enter and leave the view as the camera moves.
camera: {width: 320, height: 240, fovy: 45}
target: {generator: astronaut, width: 3.5, height: 3.5}
