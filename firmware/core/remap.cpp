#include "remap.hpp"

#include "simd.hpp"  // PHOMO_HOT

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace phomo {

RemapModel make_remap_model(int width, int height, const float* map_x, const float* map_y) {
  if (width <= 0 || height <= 0 || !map_x || !map_y) throw std::invalid_argument("remap: bad size or maps");
  RemapModel m;
  m.width = width;
  m.height = height;
  const std::size_t n = static_cast<std::size_t>(width) * height;
  m.x0.resize(n);
  m.y0.resize(n);
  m.w.resize(n);
  const int one = 1 << kRemapBits;
  for (std::size_t i = 0; i < n; ++i) {
    const double sx = map_x[i], sy = map_y[i];
    if (!std::isfinite(sx) || !std::isfinite(sy)) throw std::invalid_argument("remap: non-finite map position");
    // far outside: a tap well away from the input, every weight on taps that read 0
    const double cx = std::fmin(std::fmax(sx, -4.0), width + 4.0), cy = std::fmin(std::fmax(sy, -4.0), height + 4.0);
    const int ix = static_cast<int>(std::floor(cx)), iy = static_cast<int>(std::floor(cy));
    const double fx = cx - ix, fy = cy - iy;
    // weights in fixed point that sum to exactly 2^14: the rounding remainder goes to the largest
    int w[4] = {static_cast<int>(std::lround((1 - fx) * (1 - fy) * one)), static_cast<int>(std::lround(fx * (1 - fy) * one)),
                static_cast<int>(std::lround((1 - fx) * fy * one)), static_cast<int>(std::lround(fx * fy * one))};
    int largest = 0;
    for (int k = 1; k < 4; ++k)
      if (w[k] > w[largest]) largest = k;
    w[largest] += one - (w[0] + w[1] + w[2] + w[3]);
    // taps outside the input read 0: their weight is dropped, and the tap is clamped inside
    // so the loop reads memory it owns (the weight makes the value irrelevant)
    const int tx[4] = {ix, ix + 1, ix, ix + 1}, ty[4] = {iy, iy, iy + 1, iy + 1};
    for (int k = 0; k < 4; ++k)
      if (tx[k] < 0 || tx[k] >= width || ty[k] < 0 || ty[k] >= height) w[k] = 0;
    // the top-left tap clamped so that its 2 x 2 block lies inside the input; each remaining
    // weight is re-seated on the slot of the pixel it samples (an in-range tap is always
    // within that block)
    const int x0 = width == 1 ? 0 : std::min(std::max(ix, 0), width - 2);
    const int y0 = height == 1 ? 0 : std::min(std::max(iy, 0), height - 2);
    int ws[4] = {0, 0, 0, 0};
    for (int k = 0; k < 4; ++k) {
      if (w[k] == 0) continue;
      const int dx = tx[k] - x0, dy = ty[k] - y0;  // 0 or 1 for an in-range tap
      ws[dy * 2 + dx] += w[k];
    }
    m.x0[i] = x0;
    m.y0[i] = y0;
    for (int k = 0; k < 4; ++k) m.w[i][k] = static_cast<std::uint16_t>(ws[k]);
  }
  return m;
}

void undistort_maps(const Intrinsics& k, const double* dist, int count, float* map_x, float* map_y) {
  if (count != 0 && count != 4 && count != 5 && count != 8)
    throw std::invalid_argument("distortion: 4, 5 or 8 coefficients (k1 k2 p1 p2 [k3 [k4 k5 k6]])");
  double c[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  for (int i = 0; i < count; ++i) c[i] = dist[i];
  const double k1 = c[0], k2 = c[1], p1 = c[2], p2 = c[3], k3 = c[4], k4 = c[5], k5 = c[6], k6 = c[7];
  std::size_t i = 0;
  for (int v = 0; v < k.height; ++v) {
    const double y = (v - k.cy) / k.fy;
    for (int u = 0; u < k.width; ++u, ++i) {
      const double x = (u - k.cx) / k.fx;
      const double x2 = x * x, y2 = y * y, r2 = x2 + y2, xy2 = 2 * x * y;
      const double radial = (1 + ((k3 * r2 + k2) * r2 + k1) * r2) / (1 + ((k6 * r2 + k5) * r2 + k4) * r2);
      const double xd = x * radial + p1 * xy2 + p2 * (r2 + 2 * x2);
      const double yd = y * radial + p1 * (r2 + 2 * y2) + p2 * xy2;
      map_x[i] = static_cast<float>(k.fx * xd + k.cx);
      map_y[i] = static_cast<float>(k.fy * yd + k.cy);
    }
  }
}

RemapData make_remap_data(const RemapModel& model) {
  RemapData d;
  d.buffer.assign(static_cast<std::size_t>(model.width) * model.height * sizeof(double), 0);
  return d;
}

namespace {

template <typename T>
PHOMO_HOT void remap_rows(const RemapModel& m, const ImageView& in, T* out) {
  const int W = m.width, H = m.height;
  const std::size_t stride = in.stride;
  const bool two_x = W > 1, two_y = H > 1;
  const std::size_t dx = two_x ? sizeof(T) : 0, dy = two_y ? stride : 0;
  std::size_t i = 0;
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u, ++i) {
      const std::uint8_t* p = in.data + static_cast<std::size_t>(m.y0[i]) * stride + static_cast<std::size_t>(m.x0[i]) * sizeof(T);
      const auto& w = m.w[i];
      const T a = *reinterpret_cast<const T*>(p), b = *reinterpret_cast<const T*>(p + dx);
      const T c = *reinterpret_cast<const T*>(p + dy), d = *reinterpret_cast<const T*>(p + dy + dx);
      if constexpr (sizeof(T) <= 2) {
        const std::uint32_t s = w[0] * std::uint32_t(a) + w[1] * std::uint32_t(b) + w[2] * std::uint32_t(c) +
                                w[3] * std::uint32_t(d) + (1u << (kRemapBits - 1));
        out[i] = static_cast<T>(s >> kRemapBits);
      } else {
        constexpr double k = 1.0 / (1 << kRemapBits);
        out[i] = static_cast<T>((w[0] * double(a) + w[1] * double(b) + w[2] * double(c) + w[3] * double(d)) * k);
      }
    }
}

}  // namespace

bool remap(const RemapModel& m, RemapData& data, const ImageView& in, ImageView* out) {
  if (in.width != m.width || in.height != m.height || !in.consistent()) return false;
  const std::size_t pb = pixel_bytes(in.type);
  if (data.buffer.size() < static_cast<std::size_t>(m.width) * m.height * pb) return false;
  std::uint8_t* buf = data.buffer.data();
  switch (in.type) {
    case PixelType::u8: remap_rows(m, in, reinterpret_cast<std::uint8_t*>(buf)); break;
    case PixelType::u16: remap_rows(m, in, reinterpret_cast<std::uint16_t*>(buf)); break;
    case PixelType::f32: remap_rows(m, in, reinterpret_cast<float*>(buf)); break;
    case PixelType::f64: remap_rows(m, in, reinterpret_cast<double*>(buf)); break;
  }
  *out = ImageView{buf, m.width, m.height, static_cast<std::size_t>(m.width) * pb, in.type};
  return true;
}

}  // namespace phomo
