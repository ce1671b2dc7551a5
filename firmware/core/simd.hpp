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

// Four lanes (one AVX2 register, two SSE2, half an AVX-512 one), for kernels whose many
// accumulators would not fit in registers eight lanes wide: doubles, a comparison's result
// (all bits set or none, per lane), ints, floats.
constexpr int kQuad = 4;
typedef double Quad __attribute__((vector_size(kQuad * sizeof(double))));
typedef long LQuad __attribute__((vector_size(kQuad * sizeof(long))));
typedef int IQuad __attribute__((vector_size(kQuad * sizeof(int))));
typedef float FQuad __attribute__((vector_size(kQuad * sizeof(float))));

inline Quad quad(double x) { return Quad{} + x; }
inline Quad load4(const double* p) {
  Quad b;
  std::memcpy(&b, p, sizeof b);
  return b;
}
inline FQuad load4f(const float* p) {
  FQuad b;
  std::memcpy(&b, p, sizeof b);
  return b;
}
inline double hsum(const Quad& b) { return (b[0] + b[1]) + (b[2] + b[3]); }
inline bool any(const LQuad& m) { return (m[0] | m[1] | m[2] | m[3]) != 0; }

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
