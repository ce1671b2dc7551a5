// A smooth, non-periodic gray pattern shifted by `shift` pixels, for the controller's tests.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

namespace phomo::test {

inline std::vector<std::uint8_t> pattern(int W, int H, double shift) {
  std::vector<std::uint8_t> p(static_cast<std::size_t>(W) * H);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u)
      p[static_cast<std::size_t>(v) * W + u] = static_cast<std::uint8_t>(
          std::lround(120 + 60 * std::sin(0.19 * (u + shift)) * std::cos(0.13 * v) + 40 * std::cos(0.07 * (u + v + shift))));
  return p;
}

}  // namespace phomo::test
