// Fixed-width blocks of doubles as GCC/Clang vector types: one AVX-512 register, two AVX2
// or four SSE2 registers, whatever the target ISA, with no intrinsics. Lanes are
// independent accumulators, so the order of additions is fixed by the code and results
// are bit-identical for identical input.
#pragma once

#include <cstring>

// PHOMO_HOT: a hot kernel compiled for several instruction sets and picked at load time by
// the CPU it runs on (GCC's function multiversioning: an ifunc resolver). The build's
// baseline (PHOMO_ARCH, x86-64-v2 by default: any x86-64 CPU since 2009) runs everywhere;
// the x86-64-v3 (AVX2, FMA) and x86-64-v4 (AVX-512) clones run where the CPU has them.
// A build for one CPU (PHOMO_ARCH=native) or by a compiler without clones of templates
// (Clang 14: the fuzz build) compiles the kernel once.
#if defined(PHOMO_DISPATCH) && defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define PHOMO_HOT __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#else
#define PHOMO_HOT
#endif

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
