#include "moments.hpp"

#include <cmath>
#include <cstdint>
#include <stdexcept>

namespace phomo {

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
  m.y.resize(H);
  for (int v = 0; v < H; ++v) m.y[v] = camera.y_of_v(v);
  if (weight.kind != WeightKind::none) {
    m.w.assign(static_cast<std::size_t>(m.padded_width) * H, 0.0);
    for (int v = 0; v < H; ++v)
      for (int u = 0; u < W; ++u)
        m.w[static_cast<std::size_t>(v) * m.padded_width + u] = weight.eval(m.x[u], m.y[v]);
  }
  m.scale = camera.pixel_area();
  return m;
}

MomentData make_moment_data(const MomentModel& model) {
  MomentData d;
  d.J.assign(model.padded_width, 0.0);
  d.m.assign(moment_count(model.order), 0.0);
  d.row.assign(model.order + 1, 0.0);
  return d;
}

namespace {

// J[i] = w[i] * src[i] for i < n, zero up to the next lane block.
template <typename T>
void load_row(const std::uint8_t* raw, const double* w, int n, double* J) {
  const T* src = reinterpret_cast<const T*>(raw);
  if (w) {
    for (int i = 0; i < n; ++i) J[i] = w[i] * static_cast<double>(src[i]);
  } else {
    for (int i = 0; i < n; ++i) J[i] = static_cast<double>(src[i]);
  }
  const int end = (n + kLanes - 1) / kLanes * kLanes;
  for (int i = n; i < end; ++i) J[i] = 0.0;
}

// R_p = sum_i x_i^p J_i for p = 0..N over n values (n padded with zeros to kLanes).
// Each lane accumulates independently, so the order of additions is fixed by the code
// (bit-identical results for identical input) and the compiler can map lanes onto SIMD.
template <int N>
void row_sums(const double* J, const double* X, int n, double* R) {
  double acc[N + 1][kLanes] = {};
  for (int b = 0; b < n; b += kLanes) {
    for (int l = 0; l < kLanes; ++l) {
      const double x = X[b + l];
      double t = J[b + l];
      acc[0][l] += t;
      for (int p = 1; p <= N; ++p) {
        t *= x;
        acc[p][l] += t;
      }
    }
  }
  for (int p = 0; p <= N; ++p) {
    double s = 0.0;
    for (int l = 0; l < kLanes; ++l) s += acc[p][l];
    R[p] = s;
  }
}

using RowSumsFn = void (*)(const double*, const double*, int, double*);

template <int... Ns>
constexpr RowSumsFn row_sums_for(int order, std::integer_sequence<int, Ns...>) {
  RowSumsFn table[] = {&row_sums<Ns>...};
  return table[order];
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
  const RowSumsFn sums = row_sums_for(N, std::make_integer_sequence<int, kMaxOrder + 1>{});
  const int n = roi.width();
  const int padded = (n + kLanes - 1) / kLanes * kLanes;
  double* m = data.m.data();
  double* R = data.row.data();
  const int count = moment_count(N);
  for (int i = 0; i < count; ++i) m[i] = 0.0;

  const bool weighted = !model.w.empty();
  for (int v = roi.v0; v < roi.v1; ++v) {
    const std::uint8_t* raw = image.row(v) + roi.u0 * pixel_bytes(image.type);
    const double* w =
        weighted ? model.w.data() + static_cast<std::size_t>(v) * model.padded_width + roi.u0
                 : nullptr;
    switch (image.type) {
      case PixelType::u8:
        load_row<std::uint8_t>(raw, w, n, data.J.data());
        break;
      case PixelType::u16:
        load_row<std::uint16_t>(raw, w, n, data.J.data());
        break;
      case PixelType::f32:
        load_row<float>(raw, w, n, data.J.data());
        break;
      case PixelType::f64:
        load_row<double>(raw, w, n, data.J.data());
        break;
    }
    // x is zero past the image and J is zero past the window: the padded tail adds 0.
    sums(data.J.data(), model.x.data() + roi.u0, padded, R);
    const double y = model.y[v];
    double yq = 1.0;
    for (int q = 0; q <= N; ++q) {
      for (int p = 0; p + q <= N; ++p) m[moment_index(p, q)] += yq * R[p];
      yq *= y;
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
