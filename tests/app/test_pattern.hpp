// Images for the controller's tests: a smooth, non-periodic gray pattern shifted by
// `shift` pixels, and the GRAY8 message that carries it.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "bot_core/image_t.hpp"
#include "image_stamp.hpp"

namespace phomo::test {

// A GRAY8 image message of W x H pixels, unpadded, no metadata.
inline bot_core::image_t gray_message(int W, int H, const std::vector<std::uint8_t>& p, std::int64_t utime) {
  return gray8_message(W, H, p, utime);
}

inline std::vector<std::uint8_t> pattern(int W, int H, double shift) {
  std::vector<std::uint8_t> p(static_cast<std::size_t>(W) * H);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u)
      p[static_cast<std::size_t>(v) * W + u] = static_cast<std::uint8_t>(
          std::lround(120 + 60 * std::sin(0.19 * (u + shift)) * std::cos(0.13 * v) + 40 * std::cos(0.07 * (u + v + shift))));
  return p;
}

}  // namespace phomo::test
