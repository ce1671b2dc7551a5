// A non-owning view of a grayscale image with an arbitrary row stride (in bytes).
// Intensities are normalized to I in [0, 1]: value/255 (8-bit), value/65535 (16-bit);
// float images (32 or 64 bit) are taken as already normalized (tests, averaged teach
// images, offline tools).
#pragma once

#include <cstddef>
#include <cstdint>

namespace phomo {

enum class PixelType { u8 = 0, u16 = 1, f32 = 2, f64 = 3 };

inline std::size_t pixel_bytes(PixelType t) {
  return t == PixelType::u8 ? 1 : t == PixelType::u16 ? 2 : t == PixelType::f32 ? 4 : 8;
}

// 1/value of full scale, the factor that takes stored values to I.
inline double pixel_scale(PixelType t) {
  return t == PixelType::u8 ? 1.0 / 255.0 : t == PixelType::u16 ? 1.0 / 65535.0 : 1.0;
}

struct ImageView {
  const std::uint8_t* data = nullptr;
  int width = 0;
  int height = 0;
  std::size_t stride = 0;  // bytes between the starts of consecutive rows
  PixelType type = PixelType::u8;

  const std::uint8_t* row(int v) const { return data + static_cast<std::size_t>(v) * stride; }
  // Rows are read as arrays of the pixel type: the data and the stride must be aligned to
  // it (a 16-bit stream with odd row padding is converted first, as the controller does).
  bool consistent() const {
    const std::size_t pb = pixel_bytes(type);
    return data != nullptr && width > 0 && height > 0 && stride >= static_cast<std::size_t>(width) * pb &&
           stride % pb == 0 && reinterpret_cast<std::uintptr_t>(data) % pb == 0;
  }
  // Stored value at (u, v), not normalized. For tests and tools, not for hot loops.
  double at(int u, int v) const {
    const std::uint8_t* r = row(v);
    switch (type) {
      case PixelType::u8:
        return r[u];
      case PixelType::u16:
        return reinterpret_cast<const std::uint16_t*>(r)[u];
      case PixelType::f32:
        return reinterpret_cast<const float*>(r)[u];
      case PixelType::f64:
        return reinterpret_cast<const double*>(r)[u];
    }
    return 0;
  }
};

// Axis-aligned window [u0, u1) x [v0, v1) in pixels.
struct Roi {
  int u0 = 0, v0 = 0, u1 = 0, v1 = 0;
  int width() const { return u1 - u0; }
  int height() const { return v1 - v0; }
};

}  // namespace phomo
