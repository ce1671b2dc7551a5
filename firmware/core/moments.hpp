// Raw (weighted) photometric moments m_pq = sum_pixels x^p y^q w(x,y) I(u,v) D for all
// p + q <= N (thesis 3.1, 4.10), computed with the separable kernel
//   m_pq = sum_v y_v^q * ( sum_u x_u^p J(u,v) ),  J = w I,
// over the whole image or an axis-aligned window.
//
// Shape (MuJoCo's model/data split): MomentModel holds everything static and is built once
// from the camera, weight and order; MomentData holds the per-frame buffers and is
// allocated once from the model. compute_moments() allocates nothing, reads no clock and
// runs the same loops whatever the image content.
#pragma once

#include <array>
#include <cstddef>
#include <cstdlib>
#include <vector>

#include "camera.hpp"
#include "simd.hpp"
#include "image.hpp"
#include "weights.hpp"

namespace phomo {

// Allocator for the large per-model tables: 2 MiB aligned and advised for transparent
// huge pages, so a frame's pass over them costs few TLB misses. Used at build time only.
template <typename T>
struct TableAllocator {
  using value_type = T;
  TableAllocator() = default;
  template <typename U>
  TableAllocator(const TableAllocator<U>&) {}
  T* allocate(std::size_t n);
  void deallocate(T* p, std::size_t) { std::free(p); }
  bool operator==(const TableAllocator&) const { return true; }
  bool operator!=(const TableAllocator&) const { return false; }
};
void* allocate_table(std::size_t bytes);
template <typename T>
T* TableAllocator<T>::allocate(std::size_t n) {
  return static_cast<T*>(allocate_table(n * sizeof(T)));
}
using Table = std::vector<double, TableAllocator<double>>;

constexpr int kMaxOrder = 12;

// Moments are stored by order, then by q: m00 | m10 m01 | m20 m11 m02 | m30 m21 m12 m03 ...
constexpr int moment_count(int order) { return (order + 1) * (order + 2) / 2; }
constexpr int moment_index(int p, int q) { return (p + q) * (p + q + 1) / 2 + q; }
// Inverse of moment_index.
void moment_pq(int index, int* p, int* q);

struct MomentModel {
  Intrinsics camera;
  Weight weight;
  int order = 0;
  int padded_width = 0;       // width rounded up to kLanes, plus one block of slack
  std::vector<double> x;      // x_u of each column; zero past the image
  Table xp;                   // x_u^p, (order + 1) rows of padded_width; zero past the image
  std::vector<double> y;      // y_v of each row
  Table w;                    // w(x_u, y_v), padded_width per table row; empty when unweighted
  std::vector<int> w_row;     // image row -> table row (rows with equal |y| share one)
  std::vector<std::array<int, 2>> row_pairs;  // rows processed together; second -1 if alone
  double scale = 0;           // D = 1/(fx fy); the pixel type's full-scale factor is applied too
};

struct MomentData {
  std::vector<double> m;   // moment_count(order) results
  std::vector<double> row; // x-sums R_p of the two rows in flight, 2 (order + 1)
};

enum class MomentStatus { ok = 0, size_mismatch, bad_image, bad_roi };
const char* moment_status_name(MomentStatus s);

// Builds the static tables; throws std::invalid_argument for an invalid camera or order.
MomentModel make_moment_model(const Intrinsics& camera, const Weight& weight, int order);
MomentData make_moment_data(const MomentModel& model);

// Whole image. The image must have the model's size; any pixel type and stride.
MomentStatus compute_moments(const MomentModel& model, MomentData& data, const ImageView& image);
// Window [u0,u1) x [v0,v1) of the image (coordinates stay those of the full image).
MomentStatus compute_moments_roi(const MomentModel& model, MomentData& data,
                                 const ImageView& image, const Roi& roi);

// The definition, as a plain double loop with the weight evaluated per pixel: the
// independent reference the fast kernel is checked and benchmarked against.
void reference_moments(const Intrinsics& camera, const Weight& weight, int order,
                       const ImageView& image, const Roi& roi, double* m);
// Sum of |x^p y^q| w I D: the scale against which cancellation in m_pq is judged.
void reference_abs_moments(const Intrinsics& camera, const Weight& weight, int order,
                           const ImageView& image, const Roi& roi, double* m);

}  // namespace phomo

namespace phomo {

// Per-row prefix sums of the separable kernel, P_p(v, u) = sum_{u' < u} x_u'^p J(u', v):
// built once per frame (one pass, like the moments), after which the moments of any
// window cost O(window rows x moment count) instead of O(window area):
//   m_pq(window) = sum_{v in window} y_v^q (P_p(v, u1) - P_p(v, u0)).
// Memory: height x (order + 1) x (width + 1) doubles, allocated once with the model.
struct MomentIntegral {
  int order = 0, width = 0, height = 0;
  std::vector<double> prefix;  // [v][p][u], u in 0..width
  double scale = 0;            // D times the pixel type's full-scale factor of the last image
  const double* row(int v, int p) const {
    return prefix.data() + (static_cast<std::size_t>(v) * (order + 1) + p) * (width + 1);
  }
};

MomentIntegral make_moment_integral(const MomentModel& model);
MomentStatus build_moment_integral(const MomentModel& model, MomentIntegral& integral,
                                   const ImageView& image);
// Moments of the window from the last built integral (moment_count(order) values into m).
MomentStatus integral_moments(const MomentModel& model, const MomentIntegral& integral,
                              const Roi& roi, double* m);

}  // namespace phomo
