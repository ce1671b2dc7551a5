// Moments of a small image through the installed core, checked against the definition
// m_pq = sum x^p y^q I D computed here by brute force. Prints "ok" and exits 0 when they agree.
#include <phomo/moments.hpp>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <vector>

int main() {
  phomo::Intrinsics cam;
  cam.width = 40;
  cam.height = 30;
  cam.fx = cam.fy = 50;
  cam.cx = 19.5;
  cam.cy = 14.5;
  std::vector<std::uint8_t> pixels(cam.width * cam.height);
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) pixels[v * cam.width + u] = static_cast<std::uint8_t>((u * 7 + v * v * 3) % 256);
  phomo::ImageView img;
  img.data = pixels.data();
  img.width = cam.width;
  img.height = cam.height;
  img.stride = cam.width;
  const phomo::MomentModel model = phomo::make_moment_model(cam, phomo::Weight{}, 3);
  phomo::MomentData data = phomo::make_moment_data(model);
  if (phomo::compute_moments(model, data, img) != phomo::MomentStatus::ok) return 1;
  double worst = 0;
  for (int p = 0; p <= 3; ++p)
    for (int q = 0; p + q <= 3; ++q) {
      double m = 0;
      for (int v = 0; v < cam.height; ++v)
        for (int u = 0; u < cam.width; ++u)
          m += std::pow(cam.x_of_u(u), p) * std::pow(cam.y_of_v(v), q) * pixels[v * cam.width + u] / 255.0 *
               cam.pixel_area();
      const double got = data.m[phomo::moment_index(p, q)];
      worst = std::fmax(worst, std::fabs(got - m) / std::fmax(1e-12, std::fabs(m)));
    }
  std::printf("m00 %.9g, worst relative difference %.3g\n", data.m[0], worst);
  if (!(worst < 1e-9)) return 1;
  std::printf("ok\n");
  return 0;
}
