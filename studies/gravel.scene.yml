# A statistically homogeneous natural texture (CC0 gravel, 512 x 512, as photographed), 3.5 x 3.5 m,
# larger than the view at every start: the hard case for weighted moments, whose
# weighted centroid barely moves when a texture without large-scale structure slides
# under the fixed weight (docs/results.md measures it).
camera: {width: 320, height: 240, fovy: 45}
target: {generator: gravel, width: 3.5, height: 3.5}
