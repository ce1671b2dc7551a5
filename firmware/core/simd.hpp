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

// Lane-wise conversions between the four-lane types, written lane by lane: GCC 12 lowers
// __builtin_convertvector of these in a target_clones function piecewise (two 2-lane conversions
// through the stack: 4-6 instructions a call, 40 a group of the alignment's pass for its eight
// steepest-descent rows), while this form compiles to the one instruction (vcvtps2pd, vcvtdq2pd,
// vcvttpd2dq) the target has. The same conversions: the same bits.
inline Quad to_quad(const FQuad& f) { return Quad{double(f[0]), double(f[1]), double(f[2]), double(f[3])}; }
inline Quad to_quad(const IQuad& i) { return Quad{double(i[0]), double(i[1]), double(i[2]), double(i[3])}; }
inline IQuad to_iquad(const Quad& d) { return IQuad{int(d[0]), int(d[1]), int(d[2]), int(d[3])}; }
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
// Eight float lanes (one AVX2 register, two SSE2, half an AVX-512 one) and their masks and ints.
constexpr int kOct = 8;
typedef float FOct __attribute__((vector_size(kOct * sizeof(float))));
typedef int IOct __attribute__((vector_size(kOct * sizeof(int))));
inline FOct oct(float x) { return FOct{} + x; }
inline FOct load8f(const float* p) {
  FOct b;
  std::memcpy(&b, p, sizeof b);
  return b;
}
// two four-lane halves as eight lanes (the doubles rounded to float; the masks' 64-bit lanes as ints)
inline FOct to_foct(const Quad& lo, const Quad& hi) {
  return FOct{float(lo[0]), float(lo[1]), float(lo[2]), float(lo[3]), float(hi[0]), float(hi[1]), float(hi[2]), float(hi[3])};
}
inline IOct to_ioct(const LQuad& lo, const LQuad& hi) {
  return IOct{int(lo[0]), int(lo[1]), int(lo[2]), int(lo[3]), int(hi[0]), int(hi[1]), int(hi[2]), int(hi[3])};
}
inline IOct to_ioct(const IQuad& lo, const IQuad& hi) {
  return IOct{lo[0], lo[1], lo[2], lo[3], hi[0], hi[1], hi[2], hi[3]};
}
inline Quad low_half(const FOct& f) { return Quad{double(f[0]), double(f[1]), double(f[2]), double(f[3])}; }
inline Quad high_half(const FOct& f) { return Quad{double(f[4]), double(f[5]), double(f[6]), double(f[7])}; }
inline IOct to_ioct(const FOct& f) {
  return IOct{int(f[0]), int(f[1]), int(f[2]), int(f[3]), int(f[4]), int(f[5]), int(f[6]), int(f[7])};
}
// the sum of the lanes in double, in a fixed order
inline double hsum(const FOct& f) {
  const Quad s = low_half(f) + high_half(f);
  return (s[0] + s[1]) + (s[2] + s[3]);
}
inline long hsum(const IOct& i) {
  long s = 0;
  for (int l = 0; l < kOct; ++l) s += i[l];
  return s;
}
inline bool any(const IOct& m) {
  IOct h = m | __builtin_shufflevector(m, m, 4, 5, 6, 7, 0, 1, 2, 3);
  h = h | __builtin_shufflevector(h, h, 2, 3, 0, 1, 6, 7, 4, 5);
  return (h[0] | h[1]) != 0;
}

// whether any lane is set, by halving the vector (two ors of shuffled vectors): the lanes read one
// by one cost 22 instructions a call (callgrind), a third of them in the cells' loop of every pass
inline bool any(const LQuad& m) {
  const LQuad h = m | __builtin_shufflevector(m, m, 2, 3, 0, 1);
  return (h[0] | h[1]) != 0;
}

// The first n (1 to kQuad) values from p as a vector built whole (a load, or an initializer
// whose missing lanes repeat p[0]): never lane by lane, since a vector written a lane at a time
// through memory is read back only after the stores drain.
__attribute__((always_inline)) inline Quad load_lanes(const double* p, int n) {
  if (n == kQuad) return load4(p);
  return Quad{p[0], p[n > 1 ? 1 : 0], p[n > 2 ? 2 : 0], p[n > 3 ? 3 : 0]};
}

// Bilinear samples of a row-major W x H image (W, H >= 2) at (u, v) in [0, W-1] x [0, H-1]
// lane by lane (a lane not to be sampled passes 0, 0), and each lane's top-left pixel index.
__attribute__((always_inline)) inline Quad bilinear_lanes(const double* I, int W, int H, const Quad& u, const Quad& v,
                                                          IQuad* at_out) {
  IQuad u0 = to_iquad(u), v0 = to_iquad(v);
  u0 = u0 >= W - 1 ? IQuad{} + (W - 2) : u0;
  v0 = v0 >= H - 1 ? IQuad{} + (H - 2) : v0;
  const Quad fu = u - to_quad(u0), fv = v - to_quad(v0);
  const IQuad at = v0 * W + u0;
  const double *p0 = I + at[0], *p1 = I + at[1], *p2 = I + at[2], *p3 = I + at[3];
  const Quad i00 = {p0[0], p1[0], p2[0], p3[0]}, i01 = {p0[1], p1[1], p2[1], p3[1]};
  const Quad i10 = {p0[W], p1[W], p2[W], p3[W]}, i11 = {p0[W + 1], p1[W + 1], p2[W + 1], p3[W + 1]};
  *at_out = at;
  return (1 - fv) * ((1 - fu) * i00 + fu * i01) + fv * ((1 - fu) * i10 + fu * i11);
}

// The largest of the 2 x 2 values of a row-major image of width W at each lane's index at.
__attribute__((always_inline)) inline Quad worst_of_four(const double* c, int W, const IQuad& at) {
  auto worst = [&](int k) {
    const double* q = c + k;
    const double a = q[0] > q[1] ? q[0] : q[1], b = q[W] > q[W + 1] ? q[W] : q[W + 1];
    return a > b ? a : b;
  };
  return Quad{worst(at[0]), worst(at[1]), worst(at[2]), worst(at[3])};
}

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
