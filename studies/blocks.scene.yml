# The thesis's synthetic target (Fig. 4.19): polygonal blocks in a band along the border,
# sized so the band sits at the image borders seen from the desired pose (1.8 m).
camera: {width: 320, height: 240, fovy: 45}
target: {generator: blocks, width: 2.0, height: 1.5, black_surround: true}
