// A fixed geometric remap of every frame, for lens undistortion: each pixel (u, v) of the
// output (the pinhole image the camera's K describes, integer pixel centres) samples the
// input bilinearly at a source position given once, at start, by maps (OpenCV's
// initUndistortRectifyMap convention: map_x(u, v), map_y(u, v) in input pixels). Taps
// outside the input read 0, as OpenCV's BORDER_CONSTANT does.
//
// Model/data split: RemapModel holds the taps and weights (fixed point, 14 bits), built
// once; RemapData the output buffer. remap() allocates nothing, runs the same loop whatever
// the content, and is bit-exact and deterministic (integer arithmetic for 8/16-bit).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "camera.hpp"
#include "image.hpp"

namespace phomo {

struct RemapModel {
  int width = 0, height = 0;
  std::vector<std::int32_t> x0, y0;            // top-left tap of each output pixel, clamped into the input
  std::vector<std::array<std::uint16_t, 4>> w; // weights of taps (x0,y0) (x0+1,y0) (x0,y0+1) (x0+1,y0+1), sum 2^14
  bool empty() const { return width == 0; }
};

struct RemapData {
  std::vector<std::uint8_t> buffer;  // width * height pixels of the largest type (f64)
};

constexpr int kRemapBits = 14;

// map_x, map_y: width * height floats, row-major. Throws std::invalid_argument on a bad size
// or a non-finite position (a position far outside the input is fine: it reads 0).
RemapModel make_remap_model(int width, int height, const float* map_x, const float* map_y);
RemapData make_remap_data(const RemapModel& model);

// OpenCV's lens model (the one calibrateCamera fits): for each pixel of the pinhole image of
// K, where the lens puts it, as initUndistortRectifyMap(K, D, I, K) gives it. dist: k1 k2 p1
// p2 [k3 [k4 k5 k6]] (count 0, 4, 5 or 8); map_x, map_y: width * height floats, row-major.
// Throws std::invalid_argument on another count.
void undistort_maps(const Intrinsics& camera, const double* dist, int count, float* map_x, float* map_y);

// *out views data.buffer: the remapped image, of in's pixel type, stride width * pixel size.
// false (and *out untouched) when in is not the model's size or not consistent.
bool remap(const RemapModel& model, RemapData& data, const ImageView& in, ImageView* out);

}  // namespace phomo
