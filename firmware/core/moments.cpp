#include "moments.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <sys/mman.h>
#include <stdexcept>
#include <type_traits>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace phomo {

void* allocate_table(std::size_t bytes) {
  // a table of 1 MiB or more: huge-page aligned and advised (fewer TLB misses on a frame's
  // pass); a smaller one only cache-line aligned: rounded up to 2 MiB it would cost that
  // much locked memory for a few pages of data (mlockall)
  constexpr std::size_t kHuge = 2u << 20, kLine = 64;
  void* p = nullptr;
  if (bytes < (1u << 20)) {
    if (posix_memalign(&p, kLine, std::max<std::size_t>(kLine, (bytes + kLine - 1) / kLine * kLine)) != 0)
      throw std::bad_alloc();
    return p;
  }
  const std::size_t size = (bytes + kHuge - 1) / kHuge * kHuge;
  if (posix_memalign(&p, kHuge, size) != 0) throw std::bad_alloc();
  madvise(p, size, MADV_HUGEPAGE);  // advisory: ignored where THP is off
  return p;
}

void moment_pq(int index, int* p, int* q) {
  int k = 0;
  while (moment_count(k) <= index) ++k;
  *q = index - moment_index(k, 0);
  *p = k - *q;
}

const char* moment_status_name(MomentStatus s) {
  switch (s) {
    case MomentStatus::ok:
      return "ok";
    case MomentStatus::size_mismatch:
      return "image size does not match the camera";
    case MomentStatus::bad_image:
      return "inconsistent image (null data, size or stride)";
    case MomentStatus::bad_roi:
      return "region of interest outside the image";
  }
  return "?";
}

MomentModel make_moment_model(const Intrinsics& camera, const Weight& weight, int order) {
  if (!camera.valid()) throw std::invalid_argument("invalid camera intrinsics");
  if (order < 0 || order > kMaxOrder)
    throw std::invalid_argument("moment order must be in [0, " + std::to_string(kMaxOrder) + "]");
  MomentModel m;
  m.camera = camera;
  m.weight = weight;
  m.order = order;
  const int W = camera.width, H = camera.height;
  m.padded_width = ((W + kLanes - 1) / kLanes + 1) * kLanes;
  m.x.assign(m.padded_width, 0.0);
  for (int u = 0; u < W; ++u) m.x[u] = camera.x_of_u(u);
  m.xp.assign(static_cast<std::size_t>(order + 1) * m.padded_width, 0.0);
  for (int u = 0; u < W; ++u) {
    double xk = 1.0;
    for (int p = 0; p <= order; ++p, xk *= m.x[u]) m.xp[static_cast<std::size_t>(p) * m.padded_width + u] = xk;
  }
  m.y.resize(H);
  for (int v = 0; v < H; ++v) m.y[v] = camera.y_of_v(v);
  if (weight.kind != WeightKind::none) {
    // The weight is radial, so rows with the same |y| share one table row: with the
    // principal point at the image centre the table halves (640x480: 1.2 MB, which stays
    // in L2 next to the image). Rows are matched only when y^2 is bit-identical.
    m.w_row.resize(H);
    std::vector<double> y2_of_row;
    for (int v = 0; v < H; ++v) {
      const double y2 = m.y[v] * m.y[v];
      int found = -1;
      for (int k = 0; k < static_cast<int>(y2_of_row.size()); ++k)
        if (y2_of_row[k] == y2) found = k;
      if (found < 0) {
        found = static_cast<int>(y2_of_row.size());
        y2_of_row.push_back(y2);
      }
      m.w_row[v] = found;
    }
    m.w.assign(static_cast<std::size_t>(m.padded_width) * y2_of_row.size(), 0.0);
    for (int v = 0; v < H; ++v)
      for (int u = 0; u < W; ++u)
        m.w[static_cast<std::size_t>(m.w_row[v]) * m.padded_width + u] = weight.eval(m.x[u], m.y[v]);
  }
  // Row schedule: pairs of rows that go through the kernel together. Rows sharing a
  // weight row are paired (v with H-1-v for a centred principal point) so the weights are
  // fetched once for both; the rest pair in order.
  std::vector<int> single;
  if (m.w_row.empty()) {
    for (int v = 0; v < H; ++v) single.push_back(v);
  } else {
    std::vector<int> first_of(H, -1);  // table row -> an unpaired image row using it
    for (int v = 0; v < H; ++v) {
      int& f = first_of[m.w_row[v]];
      if (f < 0) {
        f = v;
      } else {
        m.row_pairs.push_back({f, v});
        f = -1;
      }
    }
    for (int v = 0; v < H; ++v)
      if (first_of[m.w_row[v]] == v) single.push_back(v);
    std::sort(single.begin(), single.end());
  }
  for (std::size_t i = 0; i < single.size(); i += 2)
    m.row_pairs.push_back({single[i], i + 1 < single.size() ? single[i + 1] : -1});
  m.scale = camera.pixel_area();
  return m;
}

MomentData make_moment_data(const MomentModel& model) {
  MomentData d;
  d.m.assign(moment_count(model.order), 0.0);
  d.row.assign(2 * (model.order + 1), 0.0);
  return d;
}

namespace {

// The kernel for the build's own target, and (PHOMO_DISPATCH) for x86-64-v3 and -v4 as well,
// picked at run time by the CPU present (simd.hpp). A C++ front end reads the whole file
// before it applies a target pragma, so the ISA macros (__AVX2__) do not follow the pragma:
// the kernel is told by PHOMO_KERNEL_* which intrinsics its target has.
namespace isa_base {
#if defined(__AVX2__)
#define PHOMO_KERNEL_AVX2 1
#else
#define PHOMO_KERNEL_AVX2 0
#endif
#if defined(__AVX512F__)
#define PHOMO_KERNEL_AVX512 1
#else
#define PHOMO_KERNEL_AVX512 0
#endif
#include "moments_kernel.inc"
#undef PHOMO_KERNEL_AVX2
#undef PHOMO_KERNEL_AVX512
}  // namespace isa_base
#if defined(PHOMO_DISPATCH) && defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#pragma GCC push_options
#pragma GCC target("arch=x86-64-v3")
namespace isa_v3 {
#define PHOMO_KERNEL_AVX2 1
#define PHOMO_KERNEL_AVX512 0
#define PHOMO_KERNEL_SPLIT_ROWS 1
#include "moments_kernel.inc"
#undef PHOMO_KERNEL_SPLIT_ROWS
#undef PHOMO_KERNEL_AVX2
#undef PHOMO_KERNEL_AVX512
}  // namespace isa_v3
#pragma GCC pop_options
#pragma GCC push_options
#pragma GCC target("arch=x86-64-v4")
namespace isa_v4 {
#define PHOMO_KERNEL_AVX2 1
#define PHOMO_KERNEL_AVX512 1
#include "moments_kernel.inc"
#undef PHOMO_KERNEL_AVX2
#undef PHOMO_KERNEL_AVX512
}  // namespace isa_v4
#pragma GCC pop_options
#define PHOMO_MOMENTS_DISPATCH 1
#endif
using isa_base::RowSumsFn;

// The kernel of the best instruction set this CPU has.
template <int ROWS>
RowSumsFn pick_kernel(int order, PixelType t, bool weighted) {
  const auto orders = std::make_integer_sequence<int, kMaxOrder + 1>{};
#if PHOMO_MOMENTS_DISPATCH
  static const int isa = __builtin_cpu_supports("x86-64-v4") ? 4 : __builtin_cpu_supports("x86-64-v3") ? 3 : 2;
  if (isa == 4) return isa_v4::pick<ROWS>(order, t, weighted, orders);
  if (isa == 3) return isa_v3::pick<ROWS>(order, t, weighted, orders);
#endif
  return isa_base::pick<ROWS>(order, t, weighted, orders);
}

// Accumulate one row's x-sums into the moments: m_pq += y^q R_p.
inline void add_row(double* m, const double* R, double y, int N) {
  double yq = 1.0;
  for (int q = 0; q <= N; ++q) {
    for (int p = 0; p + q <= N; ++p) m[moment_index(p, q)] += yq * R[p];
    yq *= y;
  }
}

}  // namespace

MomentStatus compute_moments_roi(const MomentModel& model, MomentData& data,
                                 const ImageView& image, const Roi& roi) {
  if (!image.consistent()) return MomentStatus::bad_image;
  if (image.width != model.camera.width || image.height != model.camera.height)
    return MomentStatus::size_mismatch;
  if (roi.u0 < 0 || roi.v0 < 0 || roi.u1 > image.width || roi.v1 > image.height ||
      roi.u0 > roi.u1 || roi.v0 > roi.v1)
    return MomentStatus::bad_roi;

  const int N = model.order;
  const bool weighted = !model.w.empty();
  const RowSumsFn two = pick_kernel<2>(N, image.type, weighted);
  const RowSumsFn one = pick_kernel<1>(N, image.type, weighted);
  const int n = roi.width();
  const std::size_t off = roi.u0 * pixel_bytes(image.type);
  const int pw = model.padded_width;
  const double* xp = model.xp.data() + roi.u0;
  double* m = data.m.data();
  const int count = moment_count(N);
  for (int i = 0; i < count; ++i) m[i] = 0.0;
  auto wrow = [&](int v) {
    return weighted ? model.w.data() + static_cast<std::size_t>(model.w_row[v]) * pw + roi.u0
                    : nullptr;
  };
  double* R[2] = {data.row.data(), data.row.data() + (N + 1)};
  auto inside = [&](int v) { return v >= roi.v0 && v < roi.v1; };
  for (const auto& pair : model.row_pairs) {
    const int a = pair[0], b = pair[1];
    const bool ia = inside(a), ib = b >= 0 && inside(b);
    if (ia && ib) {
      const std::uint8_t* raw[2] = {image.row(a) + off, image.row(b) + off};
      const double* w[2] = {wrow(a), wrow(b)};
      two(raw, w, xp, pw, n, R);
      add_row(m, R[0], model.y[a], N);
      add_row(m, R[1], model.y[b], N);
    } else if (ia || ib) {
      const int v = ia ? a : b;
      const std::uint8_t* raw[1] = {image.row(v) + off};
      const double* w[1] = {wrow(v)};
      one(raw, w, xp, pw, n, R);
      add_row(m, R[0], model.y[v], N);
    }
  }
  const double s = model.scale * pixel_scale(image.type);
  for (int i = 0; i < count; ++i) m[i] *= s;
  return MomentStatus::ok;
}

MomentStatus compute_moments(const MomentModel& model, MomentData& data, const ImageView& image) {
  return compute_moments_roi(model, data, image, Roi{0, 0, image.width, image.height});
}

namespace {
void reference_impl(const Intrinsics& k, const Weight& weight, int order,
                    const ImageView& image, const Roi& roi, double* m, bool absolute) {
  const int count = moment_count(order);
  for (int i = 0; i < count; ++i) m[i] = 0.0;
  const double scale = k.pixel_area() * pixel_scale(image.type);
  for (int v = roi.v0; v < roi.v1; ++v) {
    for (int u = roi.u0; u < roi.u1; ++u) {
      const double x = k.x_of_u(u), y = k.y_of_v(v);
      const double wi = weight.eval(x, y) * image.at(u, v) * scale;
      // Direct monomials x^p y^q, not the separable factorisation being checked.
      double xp = 1.0;
      for (int p = 0; p <= order; ++p) {
        double mono = xp;
        for (int q = 0; p + q <= order; ++q) {
          m[moment_index(p, q)] += (absolute ? std::fabs(mono) : mono) * wi;
          mono *= y;
        }
        xp *= x;
      }
    }
  }
}
}  // namespace

void reference_moments(const Intrinsics& k, const Weight& weight, int order,
                       const ImageView& image, const Roi& roi, double* m) {
  reference_impl(k, weight, order, image, roi, m, false);
}

void reference_abs_moments(const Intrinsics& k, const Weight& weight, int order,
                           const ImageView& image, const Roi& roi, double* m) {
  reference_impl(k, weight, order, image, roi, m, true);
}

}  // namespace phomo

namespace phomo {

MomentIntegral make_moment_integral(const MomentModel& model) {
  MomentIntegral I;
  I.order = model.order;
  I.width = model.camera.width;
  I.height = model.camera.height;
  I.prefix.assign(static_cast<std::size_t>(I.height) * (I.order + 1) * (I.width + 1), 0.0);
  return I;
}

MomentStatus build_moment_integral(const MomentModel& model, MomentIntegral& I,
                                   const ImageView& image) {
  if (!image.consistent()) return MomentStatus::bad_image;
  if (image.width != I.width || image.height != I.height) return MomentStatus::size_mismatch;
  const int N = I.order, W = I.width, pw = model.padded_width;
  const bool weighted = !model.w.empty();
  for (int v = 0; v < I.height; ++v) {
    const double* w = weighted ? model.w.data() + static_cast<std::size_t>(model.w_row[v]) * pw : nullptr;
    // u outer, p inner: the N + 1 running sums are independent chains, so the adds
    // overlap instead of waiting on one another.
    double* P = I.prefix.data() + static_cast<std::size_t>(v) * (N + 1) * (W + 1);
    double s[kMaxOrder + 1];
    for (int p = 0; p <= N; ++p) s[p] = P[p * (W + 1)] = 0.0;
    for (int u = 0; u < W; ++u) {
      const double J = (w ? w[u] : 1.0) * image.at(u, v);
      for (int p = 0; p <= N; ++p) {
        s[p] += model.xp[static_cast<std::size_t>(p) * pw + u] * J;
        P[p * (W + 1) + u + 1] = s[p];
      }
    }
  }
  I.scale = model.scale * pixel_scale(image.type);
  return MomentStatus::ok;
}

MomentStatus integral_moments(const MomentModel& model, const MomentIntegral& I, const Roi& roi,
                              double* m) {
  if (roi.u0 < 0 || roi.v0 < 0 || roi.u1 > I.width || roi.v1 > I.height || roi.u0 > roi.u1 ||
      roi.v0 > roi.v1)
    return MomentStatus::bad_roi;
  const int N = I.order;
  const int count = moment_count(N);
  for (int i = 0; i < count; ++i) m[i] = 0.0;
  double R[kMaxOrder + 1];
  for (int v = roi.v0; v < roi.v1; ++v) {
    for (int p = 0; p <= N; ++p) {
      const double* P = I.row(v, p);
      R[p] = P[roi.u1] - P[roi.u0];
    }
    add_row(m, R, model.y[v], N);
  }
  for (int i = 0; i < count; ++i) m[i] *= I.scale;
  return MomentStatus::ok;
}

}  // namespace phomo
