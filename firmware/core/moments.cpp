#include "moments.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <sys/mman.h>
#include <stdexcept>
#include <type_traits>

#if defined(__AVX2__)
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

static_assert(kLanes == 8, "the AVX2 loads below widen 8 values");

// Widen kLanes stored values to doubles. GCC 12 does not vectorize the integer widening
// of __builtin_convertvector well, so where AVX2 is available the two integer types use
// its zero-extension instructions; everything else (and every type without AVX2) is the
// portable conversion.
template <typename T>
inline Block load_block(const T* p) {
  typedef T Raw __attribute__((vector_size(kLanes * sizeof(T))));
  Raw r;
  std::memcpy(&r, p, sizeof r);
  if constexpr (std::is_integral_v<T>) {
    typedef std::int32_t Wide __attribute__((vector_size(kLanes * sizeof(std::int32_t))));
    return __builtin_convertvector(__builtin_convertvector(r, Wide), Block);
  } else {
    return __builtin_convertvector(r, Block);
  }
}

#if defined(__AVX2__)
inline Block widen_i32(__m256i i32) {
#if defined(__AVX512F__)
  return _mm512_maskz_cvtepi32_pd(0xFF, i32);  // the unmasked form trips GCC 12 -Wmaybe-uninitialized
#else
  const __m256d lo = _mm256_cvtepi32_pd(_mm256_castsi256_si128(i32));
  const __m256d hi = _mm256_cvtepi32_pd(_mm256_extracti128_si256(i32, 1));
  Block b;
  std::memcpy(&b, &lo, sizeof lo);
  std::memcpy(reinterpret_cast<char*>(&b) + sizeof lo, &hi, sizeof hi);
  return b;
#endif
}
template <>
inline Block load_block<std::uint8_t>(const std::uint8_t* p) {
  return widen_i32(_mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p))));
}
template <>
inline Block load_block<std::uint16_t>(const std::uint16_t* p) {
  return widen_i32(_mm256_cvtepu16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p))));
}
#endif

// R_r[p] = sum_i x_i^p w_r[i] src_r[i] for p = 0..N over n pixels of ROWS rows at once.
// Rows share the loads of the x-power table; each lane accumulates independently, so the
// order of additions is fixed by the code (bit-identical results for identical input).
// The last partial block is copied into a zero-padded buffer, never read past the row.
template <int N, typename T, bool Weighted, int ROWS>
void row_sums(const std::uint8_t* const* raw, const double* const* w, const double* xp,
              int xp_stride, int n, double* const* R) {
  Block acc[ROWS][N + 1];
  for (int r = 0; r < ROWS; ++r)
    for (int p = 0; p <= N; ++p) acc[r][p] = Block{};
  const T* src[ROWS];
  for (int r = 0; r < ROWS; ++r) src[r] = reinterpret_cast<const T*>(raw[r]);
  auto block = [&](int b, const T* const* s, const double* const* wr) {
    Block J[ROWS];
    for (int r = 0; r < ROWS; ++r) {
      J[r] = load_block(s[r]);
      if (Weighted) {
        Block wb;
        std::memcpy(&wb, wr[r], sizeof wb);
        J[r] *= wb;
      }
    }
#pragma GCC unroll 16
    for (int p = 0; p <= N; ++p) {
      Block x;
      std::memcpy(&x, xp + p * xp_stride + b, sizeof x);
      for (int r = 0; r < ROWS; ++r) acc[r][p] += x * J[r];
    }
  };
  const int full = n / kLanes * kLanes;
  for (int b = 0; b < full; b += kLanes) {
    const T* s[ROWS];
    const double* wr[ROWS];
    for (int r = 0; r < ROWS; ++r) {
      s[r] = src[r] + b;
      wr[r] = Weighted ? w[r] + b : nullptr;
    }
    block(b, s, wr);
  }
  if (full < n) {
    T tail[ROWS][kLanes] = {};
    double wtail[ROWS][kLanes] = {};
    const T* s[ROWS];
    const double* wr[ROWS];
    for (int r = 0; r < ROWS; ++r) {
      for (int l = 0; full + l < n; ++l) {
        tail[r][l] = src[r][full + l];
        if (Weighted) wtail[r][l] = w[r][full + l];
      }
      s[r] = tail[r];
      wr[r] = wtail[r];
    }
    block(full, s, wr);
  }
  for (int r = 0; r < ROWS; ++r)
    for (int p = 0; p <= N; ++p) {
      double sum = 0.0;
      for (int l = 0; l < kLanes; ++l) sum += acc[r][p][l];
      R[r][p] = sum;
    }
}

using RowSumsFn = void (*)(const std::uint8_t* const*, const double* const*, const double*, int,
                           int, double* const*);

template <int N, int ROWS>
RowSumsFn pick_type(PixelType t, bool weighted) {
  switch (t) {
    case PixelType::u8:
      return weighted ? &row_sums<N, std::uint8_t, true, ROWS> : &row_sums<N, std::uint8_t, false, ROWS>;
    case PixelType::u16:
      return weighted ? &row_sums<N, std::uint16_t, true, ROWS> : &row_sums<N, std::uint16_t, false, ROWS>;
    case PixelType::f32:
      return weighted ? &row_sums<N, float, true, ROWS> : &row_sums<N, float, false, ROWS>;
    case PixelType::f64:
      return weighted ? &row_sums<N, double, true, ROWS> : &row_sums<N, double, false, ROWS>;
  }
  return nullptr;
}

template <int ROWS, int... Ns>
RowSumsFn pick(int order, PixelType t, bool weighted, std::integer_sequence<int, Ns...>) {
  RowSumsFn found = nullptr;
  ((Ns == order ? (found = pick_type<Ns, ROWS>(t, weighted), 0) : 0), ...);
  return found;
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
  const auto orders = std::make_integer_sequence<int, kMaxOrder + 1>{};
  const RowSumsFn two = pick<2>(N, image.type, weighted, orders);
  const RowSumsFn one = pick<1>(N, image.type, weighted, orders);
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
