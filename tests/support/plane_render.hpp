// A renderer that needs no OpenGL: a textured plane (the target's z = 0 plane) seen by a
// pinhole camera at pose cMo, by exact ray-plane intersection through each pixel centre
// (or an s x s grid of sub-pixel samples averaged, for textures with hard edges).
// Textures are analytic functions of the target coordinates (X, Y) in metres, so images
// of nearby poses differ only by the geometry: the basis of finite-difference checks.
#pragma once

#include <functional>
#include <vector>

#include "camera.hpp"
#include "image.hpp"
#include "pose.hpp"

namespace phomo::test {

using Texture = std::function<double(double X, double Y)>;

struct Rendered {
  int width = 0, height = 0;
  std::vector<double> pixels;  // row-major, normalized intensity
  ImageView view() const {
    return ImageView{reinterpret_cast<const std::uint8_t*>(pixels.data()), width, height,
                     width * sizeof(double), PixelType::f64};
  }
};

// The camera of the finite-difference checks: 320x240, fx = fy = 300, centred.
inline Intrinsics fd_camera() {
  Intrinsics k;
  k.width = 320;
  k.height = 240;
  k.fx = k.fy = 300.0;
  k.cx = 159.5;
  k.cy = 119.5;
  return k;
}

// Pixels whose ray misses the plane (or hits it behind the camera) get `background`.
Rendered render_plane(const Intrinsics& cam, const Pose& cMo, const Texture& tex,
                      int samples = 1, double background = 0.0);

// Quantize a rendered image to 8 or 16 bits with an arbitrary row stride (padding bytes
// filled with 0xAB so a kernel that reads them is caught).
std::vector<std::uint8_t> quantize(const Rendered& img, PixelType type, std::size_t stride);

// A smooth texture that fills the plane (for weighted moments): sums of sinusoids and
// Gaussian blobs, values in about [0.1, 0.9].
Texture dense_texture();
// The dense texture with an elongated, tilted bright ellipse and a dark blob near the
// centre: under a weight that favours the centre, its orientation and shape are well
// defined (a nearly isotropic texture leaves alpha and rs3 ill-conditioned).
Texture structured_texture();
// A non-periodic texture like a natural scene: 150 Gaussian blobs of random sizes,
// signs and places over [-1.2, 1.2]^2 m (deterministic for a seed), clipped smoothly.
Texture blob_texture(unsigned seed = 1);
// The same kind of texture multiplied by a C-infinity bump that vanishes outside the
// square |X|, |Y| < half_size: a target on black (for plain moments).
Texture target_on_black(double half_size);

}  // namespace phomo::test
