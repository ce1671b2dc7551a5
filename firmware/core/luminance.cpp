#include "luminance.hpp"


#include <Eigen/Cholesky>
#include <Eigen/SVD>
#include <cmath>
#include <stdexcept>
#include <type_traits>

#include "simd.hpp"

namespace phomo {

namespace {

// Image into a dense [0, 1] buffer (vectorizable per row).
PHOMO_HOT void to_unit(const ImageView& img, double* out) {
  const double s = pixel_scale(img.type);
  for (int v = 0; v < img.height; ++v) {
    const std::uint8_t* r = img.row(v);
    double* o = out + static_cast<std::size_t>(v) * img.width;
    switch (img.type) {
      case PixelType::u8:
        for (int u = 0; u < img.width; ++u) o[u] = s * r[u];
        break;
      case PixelType::u16: {
        const std::uint16_t* p = reinterpret_cast<const std::uint16_t*>(r);
        for (int u = 0; u < img.width; ++u) o[u] = s * p[u];
        break;
      }
      case PixelType::f32: {
        const float* p = reinterpret_cast<const float*>(r);
        for (int u = 0; u < img.width; ++u) o[u] = p[u];
        break;
      }
      case PixelType::f64: {
        const double* p = reinterpret_cast<const double*>(r);
        for (int u = 0; u < img.width; ++u) o[u] = p[u];
        break;
      }
    }
  }
}

// Image into [0, 1], averaged over k x k blocks into a (width / k) x (height / k) buffer.
// k = 1 is to_unit. Fixed work per frame: every full-resolution pixel of the used blocks
// is read once, a row at a time.
template <typename P>
PHOMO_HOT void block_average(const ImageView& img, int k, double scale, double* out, int W, int H) {
  if constexpr (std::is_integral_v<P>) {
    if (k == 2) {  // the pyramids' common case, in integers: the same exact sums, in a loop that vectorizes
      for (int v = 0; v < H; ++v) {
        double* o = out + static_cast<std::size_t>(v) * W;
        const P* a = reinterpret_cast<const P*>(img.row(2 * v));
        const P* b = reinterpret_cast<const P*>(img.row(2 * v + 1));
        for (int u = 0; u < W; ++u) {
          const int sum = (static_cast<int>(a[2 * u]) + a[2 * u + 1]) + (static_cast<int>(b[2 * u]) + b[2 * u + 1]);
          o[u] = static_cast<double>(sum) * scale;
        }
      }
      return;
    }
    if (k == 4) {  // a camera twice the default's size (1280 x 960 to 320): the same exact sums, in integers
      for (int v = 0; v < H; ++v) {
        double* o = out + static_cast<std::size_t>(v) * W;
        const P* a = reinterpret_cast<const P*>(img.row(4 * v));
        const P* b = reinterpret_cast<const P*>(img.row(4 * v + 1));
        const P* cr = reinterpret_cast<const P*>(img.row(4 * v + 2));
        const P* d = reinterpret_cast<const P*>(img.row(4 * v + 3));
        for (int u = 0; u < W; ++u) {
          int sum = 0;
          for (int i = 0; i < 4; ++i) sum += static_cast<int>(a[4 * u + i]) + b[4 * u + i] + cr[4 * u + i] + d[4 * u + i];
          o[u] = static_cast<double>(sum) * scale;
        }
      }
      return;
    }
  }
  for (int v = 0; v < H; ++v) {
    double* o = out + static_cast<std::size_t>(v) * W;
    for (int u = 0; u < W; ++u) o[u] = 0.0;
    for (int j = 0; j < k; ++j) {
      const P* r = reinterpret_cast<const P*>(img.row(k * v + j));
      for (int u = 0; u < W; ++u) {
        double acc = 0;
        for (int i = 0; i < k; ++i) acc += r[k * u + i];
        o[u] += acc;
      }
    }
    for (int u = 0; u < W; ++u) o[u] *= scale;
  }
}


constexpr int kH = 21;  // upper triangle of the 6x6 H

// Accumulates H (if with_H) and L^T e over the used pixels, a block of kLanes pixels at
// a time. G supplies the gradients (current or desired image), I and Is the error.
// Unit-stride rows load blocks directly; subsampled ones gather into a block first; the
// last partial block is zero-padded (zero gradient and error add nothing).
PHOMO_HOT void accumulate(const LuminanceModel& m, const double* G, const double* I, const double* Is,
                const Plane& pl, bool with_H, LuminanceResult* out) {
  const int W = m.camera.width, H = m.camera.height, st = m.params.step;
  const Block hfx = splat(0.5 * m.camera.fx), hfy = splat(0.5 * m.camera.fy);
  Block accH[kH], accg[6], accs = Block{};
  for (int i = 0; i < kH; ++i) accH[i] = Block{};
  for (int i = 0; i < 6; ++i) accg[i] = Block{};
  const int count = (W - 2 + st - 1) / st;  // pixels u = 1, 1+st, ... < W-1 of a row
  for (int v = 1; v < H - 1; v += st) {
    const double yv = m.y[v];
    const Block y = splat(yv), one_y2 = splat(1.0 + yv * yv);
    const double* g0 = G + static_cast<std::size_t>(v) * W;
    const double* gm = g0 - W;
    const double* gp = g0 + W;
    const double* i0 = I + static_cast<std::size_t>(v) * W;
    const double* s0 = Is + static_cast<std::size_t>(v) * W;
    for (int b = 0; b < count; b += kLanes) {
      Block x, gl, gr, gu, gd, cur, des;
      const int u0 = 1 + b * st;
      if (st == 1 && b + kLanes <= count) {
        x = load(m.x.data() + u0);
        gl = load(g0 + u0 - 1);
        gr = load(g0 + u0 + 1);
        gu = load(gm + u0);
        gd = load(gp + u0);
        cur = load(i0 + u0);
        des = load(s0 + u0);
      } else {
        x = gl = gr = gu = gd = cur = des = Block{};
        for (int l = 0; l < kLanes && b + l < count; ++l) {
          const int u = u0 + l * st;
          x[l] = m.x[u];
          gl[l] = g0[u - 1];
          gr[l] = g0[u + 1];
          gu[l] = gm[u];
          gd[l] = gp[u];
          cur[l] = i0[u];
          des[l] = s0[u];
        }
      }
      const Block Ix = hfx * (gr - gl), Iy = hfy * (gd - gu), e = cur - des;
      const Block iz = pl.A * x + pl.B * y + pl.C;
      Block L[6];
      L[0] = Ix * iz;
      L[1] = Iy * iz;
      L[2] = -(x * Ix + y * Iy) * iz;
      L[3] = -(Ix * x * y + Iy * one_y2);
      L[4] = Ix * (1.0 + x * x) + Iy * x * y;
      L[5] = Iy * x - Ix * y;
      for (int i = 0; i < 6; ++i) accg[i] += L[i] * e;
      accs += e * e;
      if (with_H) {
        int t = 0;
        for (int i = 0; i < 6; ++i)
          for (int j = i; j < 6; ++j) accH[t++] += L[i] * L[j];
      }
    }
  }
  for (int i = 0; i < 6; ++i) out->gradient[i] = hsum(accg[i]);
  out->ssd = hsum(accs) * 255.0 * 255.0 / m.pixels;
  if (with_H) {
    int t = 0;
    for (int i = 0; i < 6; ++i)
      for (int j = i; j < 6; ++j, ++t) out->H(i, j) = out->H(j, i) = hsum(accH[t]);
  }
}

}  // namespace

Intrinsics coarse_camera(const Intrinsics& full, int k) {
  Intrinsics c = full;
  c.width = full.width / k;
  c.height = full.height / k;
  c.fx = full.fx / k;
  c.fy = full.fy / k;
  c.cx = (full.cx - 0.5 * (k - 1)) / k;
  c.cy = (full.cy - 0.5 * (k - 1)) / k;
  return c;
}

LuminanceModel make_luminance_model(const Intrinsics& camera, const LuminanceParams& params,
                                    const ImageView& desired, const Plane& desired_plane) {
  if (!camera.valid()) throw std::invalid_argument("invalid camera intrinsics");
  if (desired.width != camera.width || desired.height != camera.height || !desired.consistent())
    throw std::invalid_argument("desired image does not match the camera");
  if (params.step < 1) throw std::invalid_argument("luminance step must be >= 1");
  if (params.scale < 1 || camera.width / params.scale < 8 || camera.height / params.scale < 8)
    throw std::invalid_argument("luminance scale must be >= 1 and leave at least 8 x 8 pixels");
  LuminanceModel m;
  m.full = camera;
  m.camera = coarse_camera(camera, params.scale);
  m.params = params;
  m.desired_plane = desired_plane;
  const Intrinsics& lc = m.camera;
  m.desired.resize(static_cast<std::size_t>(lc.width) * lc.height);
  image_to_level(desired, params.scale, m.desired.data(), lc.width, lc.height);
  m.x.resize(lc.width);
  m.y.resize(lc.height);
  for (int u = 0; u < lc.width; ++u) m.x[u] = lc.x_of_u(u);
  for (int v = 0; v < lc.height; ++v) m.y[v] = lc.y_of_v(v);
  m.pixels = ((lc.height - 2 + params.step - 1) / params.step) * ((lc.width - 2 + params.step - 1) / params.step);
  LuminanceResult r;
  accumulate(m, m.desired.data(), m.desired.data(), m.desired.data(), desired_plane, true, &r);
  m.H_star = r.H;
  return m;
}

LuminanceData make_luminance_data(const LuminanceModel& model) {
  LuminanceData d;
  d.current.assign(static_cast<std::size_t>(model.camera.width) * model.camera.height, 0.0);
  return d;
}

MomentStatus luminance_terms(const LuminanceModel& m, LuminanceData& d, const ImageView& image,
                             const Plane& plane, LuminanceResult* out) {
  if (!image.consistent()) return MomentStatus::bad_image;
  if (image.width != m.full.width || image.height != m.full.height) return MomentStatus::size_mismatch;
  image_to_level(image, m.params.scale, d.current.data(), m.camera.width, m.camera.height);
  if (m.params.desired_L) {
    accumulate(m, m.desired.data(), d.current.data(), m.desired.data(), m.desired_plane, false, out);
    out->H = m.H_star;
  } else {
    accumulate(m, d.current.data(), d.current.data(), m.desired.data(), plane, true, out);
  }
  return MomentStatus::ok;
}

Eigen::Matrix<double, 6, 1> luminance_twist(const LuminanceModel& m, const LuminanceResult& r, double gain,
                                            const std::array<int, 6>& cols, int n, double* condition,
                                            double max_condition) {
  // The n x n block zero-padded to 6 x 6: one fixed-size SVD (no heap) for every DOF set;
  // the padding only adds zero singular values after the block's n.
  Matrix6d A = Matrix6d::Zero();
  Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
  for (int i = 0; i < n; ++i) {
    g[i] = r.gradient[cols[i]];
    for (int j = 0; j < n; ++j) A(i, j) = r.H(cols[i], cols[j]);
    if (m.params.law == LuminanceLaw::levenberg_marquardt) A(i, i) += m.params.mu * r.H(cols[i], cols[i]);
  }
  const Eigen::JacobiSVD<Matrix6d> svd(A, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const auto& sv = svd.singularValues();
  const double cond = sv[n - 1] > 0 ? sv[0] / sv[n - 1] : INFINITY;
  if (condition) *condition = cond;
  const double mu = cond <= max_condition ? 0.0 : sv[0] / max_condition;
  Eigen::Matrix<double, 6, 1> y = svd.matrixU().transpose() * g;
  for (int i = 0; i < 6; ++i) y[i] = i < n && sv[i] > 0 ? y[i] * sv[i] / (sv[i] * sv[i] + mu * mu) : 0.0;
  const Eigen::Matrix<double, 6, 1> sol = svd.matrixV() * y;
  Eigen::Matrix<double, 6, 1> v = Eigen::Matrix<double, 6, 1>::Zero();
  for (int j = 0; j < n; ++j) v[cols[j]] = -gain * sol[j];
  return v;
}

void luminance_terms_reference(const LuminanceModel& m, const ImageView& image, const Plane& pl,
                               LuminanceResult* out) {
  const int W = m.camera.width, H = m.camera.height, st = m.params.step;
  std::vector<double> I(static_cast<std::size_t>(W) * H);
  image_to_level(image, m.params.scale, I.data(), m.camera.width, m.camera.height);
  const std::vector<double>& G = m.params.desired_L ? m.desired : I;
  const Plane& plane = m.params.desired_L ? m.desired_plane : pl;
  out->H.setZero();
  out->gradient.setZero();
  double ssd = 0;
  for (int v = 1; v < H - 1; v += st)
    for (int u = 1; u < W - 1; u += st) {
      auto at = [&](const std::vector<double>& im, int uu, int vv) { return im[static_cast<std::size_t>(vv) * W + uu]; };
      const double x = m.camera.x_of_u(u), y = m.camera.y_of_v(v);
      const double dIdu = 0.5 * (at(G, u + 1, v) - at(G, u - 1, v));
      const double dIdv = 0.5 * (at(G, u, v + 1) - at(G, u, v - 1));
      const double iz = plane.A * x + plane.B * y + plane.C;
      // L_x rows of the point (thesis 1.50) and L_I = -[Ix Iy] L_x
      Eigen::Matrix<double, 2, 6> Lx;
      Lx << -iz, 0, x * iz, x * y, -(1 + x * x), y, 0, -iz, y * iz, 1 + y * y, -x * y, -x;
      const Eigen::Matrix<double, 1, 2> grad(m.camera.fx * dIdu, m.camera.fy * dIdv);
      const Eigen::Matrix<double, 1, 6> L = -grad * Lx;
      const double e = at(I, u, v) - at(m.desired, u, v);
      out->H += L.transpose() * L;
      out->gradient += L.transpose() * e;
      ssd += e * e;
    }
  if (m.params.desired_L) out->H = m.H_star;
  out->ssd = ssd * 255.0 * 255.0 / m.pixels;
}

void image_to_level(const ImageView& img, int k, double* out, int W, int H) {
  if (k == 1) return to_unit(img, out);
  const double s = pixel_scale(img.type) / (k * k);
  switch (img.type) {
    case PixelType::u8: return block_average<std::uint8_t>(img, k, s, out, W, H);
    case PixelType::u16: return block_average<std::uint16_t>(img, k, s, out, W, H);
    case PixelType::f32: return block_average<float>(img, k, s, out, W, H);
    case PixelType::f64: return block_average<double>(img, k, s, out, W, H);
  }
}

}  // namespace phomo
