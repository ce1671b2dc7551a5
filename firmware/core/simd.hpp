// Fixed-width blocks of doubles as GCC/Clang vector types: one AVX-512 register, two AVX2
// or four SSE2 registers, whatever the target ISA, with no intrinsics. Lanes are
// independent accumulators, so the order of additions is fixed by the code and results
// are bit-identical for identical input.
#pragma once

#include <cstring>

namespace phomo {

constexpr int kLanes = 8;
typedef double Block __attribute__((vector_size(kLanes * sizeof(double))));

inline Block load(const double* p) {
  Block b;
  std::memcpy(&b, p, sizeof b);
  return b;
}

inline Block splat(double x) { return Block{} + x; }

inline double hsum(const Block& b) {
  double s = 0.0;
  for (int l = 0; l < kLanes; ++l) s += b[l];
  return s;
}

}  // namespace phomo
