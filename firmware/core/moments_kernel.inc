// The moment kernel (row sums of x-powers times the pixels), included by moments.cpp once per
// instruction set it is compiled for, each time inside its own namespace: PHOMO_KERNEL_AVX2 and
// PHOMO_KERNEL_AVX512 say which intrinsics the enclosing target allows. Not a header.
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

#if PHOMO_KERNEL_AVX2
inline Block widen_i32(__m256i i32) {
#if PHOMO_KERNEL_AVX512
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

// Where the registers cannot hold a pair of rows' accumulators (AVX2's 16 ymm hold 8 blocks
// of 8 doubles; two rows at order 8 need 18), one row at a time: 1.6x faster on an AVX2 CPU
// (phomo-bench moments_none_o8 at 640x480: 0.97 ms against 1.54 ms; two passes of at most 5
// powers each over a row, 9 ymm of accumulators, were not faster: 1.06 ms). The same products
// are added in the same order in every lane: bit-identical to the two-row kernel.
template <int N, typename T, bool Weighted, int ROWS>
void row_sums_split(const std::uint8_t* const* raw, const double* const* w, const double* xp, int xp_stride, int n,
                    double* const* R) {
  for (int r = 0; r < ROWS; ++r) row_sums<N, T, Weighted, 1>(raw + r, w + r, xp, xp_stride, n, R + r);
}

template <int N, int ROWS>
RowSumsFn pick_type(PixelType t, bool weighted) {
#if PHOMO_KERNEL_SPLIT_ROWS
  switch (t) {
    case PixelType::u8:
      return weighted ? &row_sums_split<N, std::uint8_t, true, ROWS> : &row_sums_split<N, std::uint8_t, false, ROWS>;
    case PixelType::u16:
      return weighted ? &row_sums_split<N, std::uint16_t, true, ROWS> : &row_sums_split<N, std::uint16_t, false, ROWS>;
    case PixelType::f32:
      return weighted ? &row_sums_split<N, float, true, ROWS> : &row_sums_split<N, float, false, ROWS>;
    case PixelType::f64:
      return weighted ? &row_sums_split<N, double, true, ROWS> : &row_sums_split<N, double, false, ROWS>;
  }
  return nullptr;
#endif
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
