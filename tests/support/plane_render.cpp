#include "plane_render.hpp"

#include <cmath>
#include <cstring>
#include <vector>

namespace phomo::test {

Rendered render_plane(const Intrinsics& cam, const Pose& cMo, const Texture& tex, int samples,
                      double background) {
  Rendered out;
  out.width = cam.width;
  out.height = cam.height;
  out.pixels.assign(static_cast<std::size_t>(cam.width) * cam.height, background);
  const Pose oMc = cMo.inverse();
  const Eigen::Vector3d n = cMo.R.col(2);
  const double d = n.dot(cMo.t);
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      double sum = 0.0;
      for (int sv = 0; sv < samples; ++sv)
        for (int su = 0; su < samples; ++su) {
          // sub-pixel sample offsets centred on the pixel centre
          const double uu = u + (su + 0.5) / samples - 0.5;
          const double vv = v + (sv + 0.5) / samples - 0.5;
          const Eigen::Vector3d ray(cam.x_of_u(uu), cam.y_of_v(vv), 1.0);
          const double den = n.dot(ray);
          const double lambda = den != 0.0 ? d / den : -1.0;
          if (!(lambda > 0.0)) {
            sum += background;
            continue;
          }
          const Eigen::Vector3d Xo = oMc * (lambda * ray);
          sum += tex(Xo.x(), Xo.y());
        }
      out.pixels[static_cast<std::size_t>(v) * cam.width + u] = sum / (samples * samples);
    }
  return out;
}

std::vector<std::uint8_t> quantize(const Rendered& img, PixelType type, std::size_t stride) {
  std::vector<std::uint8_t> buf(stride * img.height, 0xAB);
  const double full = type == PixelType::u8 ? 255.0 : 65535.0;
  for (int v = 0; v < img.height; ++v)
    for (int u = 0; u < img.width; ++u) {
      double val = std::round(img.pixels[static_cast<std::size_t>(v) * img.width + u] * full);
      val = std::fmin(std::fmax(val, 0.0), full);
      if (type == PixelType::u8) {
        buf[v * stride + u] = static_cast<std::uint8_t>(val);
      } else {
        const std::uint16_t w = static_cast<std::uint16_t>(val);
        std::memcpy(&buf[v * stride + 2 * u], &w, 2);
      }
    }
  return buf;
}

Texture dense_texture() {
  return [](double X, double Y) {
    double s = 0.5 + 0.12 * std::sin(7.0 * X + 0.3) * std::cos(5.0 * Y - 0.7) +
               0.08 * std::cos(11.0 * X - 9.0 * Y + 1.1) + 0.05 * std::sin(17.0 * Y + 3.0 * X);
    // asymmetric blobs so no moment vanishes by symmetry
    s += 0.15 * std::exp(-((X - 0.12) * (X - 0.12) + (Y + 0.05) * (Y + 0.05)) / 0.004);
    s -= 0.12 * std::exp(-((X + 0.15) * (X + 0.15) + (Y - 0.1) * (Y - 0.1)) / 0.006);
    return s;
  };
}

Texture structured_texture() {
  const Texture base = dense_texture();
  return [base](double X, double Y) {
    // an elongated bright ellipse, tilted, a little off the optic axis
    const double c = std::cos(0.5), s = std::sin(0.5);
    const double a = c * (X - 0.03) + s * (Y + 0.02), b = -s * (X - 0.03) + c * (Y + 0.02);
    double v = 0.5 * base(X, Y) + 0.45 * std::exp(-(a * a / (2 * 0.12 * 0.12) + b * b / (2 * 0.045 * 0.045)));
    // and a dark blob to one side, so nothing is symmetric
    v -= 0.2 * std::exp(-((X + 0.11) * (X + 0.11) + (Y - 0.09) * (Y - 0.09)) / (2 * 0.04 * 0.04));
    return v + 0.1;
  };
}

Texture blob_texture(unsigned seed) {
  struct Blob {
    double x, y, s2, a;
  };
  std::vector<Blob> blobs;
  unsigned st = seed;
  auto rnd = [&st]() {  // deterministic LCG in [0, 1)
    st = st * 1664525u + 1013904223u;
    return (st >> 8) / 16777216.0;
  };
  for (int i = 0; i < 150; ++i) {
    const double size = 0.015 + 0.07 * rnd() * rnd();
    blobs.push_back({-1.2 + 2.4 * rnd(), -1.2 + 2.4 * rnd(), 2 * size * size, (rnd() < 0.5 ? -1 : 1) * (0.15 + 0.3 * rnd())});
  }
  return [blobs](double X, double Y) {
    double v = 0.5;
    for (const Blob& b : blobs) {
      const double d2 = (X - b.x) * (X - b.x) + (Y - b.y) * (Y - b.y);
      if (d2 < 12 * b.s2) v += b.a * std::exp(-d2 / b.s2);
    }
    return std::fmin(std::fmax(v, 0.02), 0.98) * 0.9 + 0.05;
  };
}

Texture target_on_black(double half_size) {
  const Texture inner = dense_texture();
  return [inner, half_size](double X, double Y) {
    auto bump = [](double t) {  // C-infinity, 1 at 0, 0 for |t| >= 1
      const double a = 1.0 - t * t;
      return a > 0.0 ? std::exp(1.0 - 1.0 / a) : 0.0;
    };
    return inner(X, Y) * bump(X / half_size) * bump(Y / half_size);
  };
}

}  // namespace phomo::test
