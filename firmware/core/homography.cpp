#include "homography.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "luminance.hpp"  // coarse_camera, image_to_level

namespace phomo {

namespace {

using Vector8d = Eigen::Matrix<double, 8, 1>;
using Matrix8d = Eigen::Matrix<double, 8, 8>;

// 2 x 2 block averages of a W x H buffer into (W / 2) x (H / 2).
void halve(const double* in, int W, double* out, int w, int h) {
  for (int v = 0; v < h; ++v) {
    const double* a = in + static_cast<std::size_t>(2 * v) * W;
    const double* b = a + W;
    double* o = out + static_cast<std::size_t>(v) * w;
    for (int u = 0; u < w; ++u) o[u] = 0.25 * (a[2 * u] + a[2 * u + 1] + b[2 * u] + b[2 * u + 1]);
  }
}

// Separable [1 2 1] / 4 smoothing, the border replicated. tmp: W x H.
void smooth(const double* in, int W, int H, double* tmp, double* out) {
  for (int v = 0; v < H; ++v) {
    const double* r = in + static_cast<std::size_t>(v) * W;
    double* t = tmp + static_cast<std::size_t>(v) * W;
    for (int u = 0; u < W; ++u) {
      const double l = r[u > 0 ? u - 1 : 0], c = r[u], rr = r[u + 1 < W ? u + 1 : W - 1];
      t[u] = 0.25 * (l + 2.0 * c + rr);
    }
  }
  for (int v = 0; v < H; ++v) {
    const double* a = tmp + static_cast<std::size_t>(v > 0 ? v - 1 : 0) * W;
    const double* c = tmp + static_cast<std::size_t>(v) * W;
    const double* b = tmp + static_cast<std::size_t>(v + 1 < H ? v + 1 : H - 1) * W;
    double* o = out + static_cast<std::size_t>(v) * W;
    for (int u = 0; u < W; ++u) o[u] = 0.25 * (a[u] + 2.0 * c[u] + b[u]);
  }
}

std::size_t pixels(const Intrinsics& c) { return static_cast<std::size_t>(c.width) * c.height; }

// The levels' geometry: the finest at most finest_width wide, then halved down to the
// coarsest at most coarsest_width wide (and at least 8 x 8).
std::vector<std::pair<int, Intrinsics>> level_cameras(const Intrinsics& full, const HomographyParams& p) {
  int k = 1;
  if (p.finest_width > 0)
    while (full.width / k > p.finest_width && full.width / (2 * k) >= 8 && full.height / (2 * k) >= 8) k *= 2;
  std::vector<std::pair<int, Intrinsics>> out;
  out.push_back({k, k == 1 ? full : coarse_camera(full, k)});
  while (full.width / k > p.coarsest_width && full.width / (2 * k) >= 8 && full.height / (2 * k) >= 8) {
    k *= 2;
    out.push_back({k, coarse_camera(full, k)});
  }
  return out;
}

// The pyramid of an image into levels[i] (smoothed); raw and tmp hold the unsmoothed
// level and the filter's pass (sized for the finest level).
void build_pyramid(const HomographyModel& m, const ImageView& img, double* raw, double* raw2, double* tmp,
                   std::vector<double>* levels) {
  const Intrinsics& c0 = m.levels[0].camera;
  image_to_level(img, m.levels[0].k, raw, c0.width, c0.height);
  smooth(raw, c0.width, c0.height, tmp, levels[0].data());
  for (std::size_t l = 1; l < m.levels.size(); ++l) {
    const Intrinsics& p = m.levels[l - 1].camera;
    const Intrinsics& c = m.levels[l].camera;
    halve(raw, p.width, raw2, c.width, c.height);
    std::copy(raw2, raw2 + pixels(c), raw);
    smooth(raw, c.width, c.height, tmp, levels[l].data());
  }
}

struct Accum {
  Matrix8d H = Matrix8d::Zero();
  Vector8d b = Vector8d::Zero();
  double ssd = 0;
  long count = 0;
};

// One pass over the level's interior taught pixels at G: H, b = sum SD^T (I(G x) - T(x)).
void accumulate(const HomographyLevel& L, const double* I, const Eigen::Matrix3d& G, bool with_H, Accum* a) {
  const Intrinsics& c = L.camera;
  const int W = c.width, Hh = c.height;
  const double umax = W - 1, vmax = Hh - 1;
  double h[36] = {};
  double b[8] = {};
  double ssd = 0;
  long count = 0;
  const double* sd = L.sd.data();
  for (int v = 1; v < Hh - 1; ++v) {
    const double y = L.y[v];
    const double* T = L.desired.data() + static_cast<std::size_t>(v) * W;
    const double wy = G(2, 1) * y + G(2, 2), ny = G(0, 1) * y + G(0, 2), my = G(1, 1) * y + G(1, 2);
    for (int u = 1; u < W - 1; ++u, sd += 8) {
      const double x = L.x[u];
      const double w = G(2, 0) * x + wy;
      if (!(w > 1e-9)) continue;
      const double iw = 1.0 / w;
      const double uc = c.cx + c.fx * (G(0, 0) * x + ny) * iw;
      const double vc = c.cy + c.fy * (G(1, 0) * x + my) * iw;
      if (!(uc >= 0 && uc <= umax && vc >= 0 && vc <= vmax)) continue;
      int u0 = static_cast<int>(uc), v0 = static_cast<int>(vc);
      if (u0 >= W - 1) u0 = W - 2;
      if (v0 >= Hh - 1) v0 = Hh - 2;
      const double fu = uc - u0, fv = vc - v0;
      const double* r0 = I + static_cast<std::size_t>(v0) * W + u0;
      const double* r1 = r0 + W;
      const double Iw = (1 - fv) * ((1 - fu) * r0[0] + fu * r0[1]) + fv * ((1 - fu) * r1[0] + fu * r1[1]);
      const double e = Iw - T[u];
      ssd += e * e;
      ++count;
      for (int i = 0; i < 8; ++i) b[i] += sd[i] * e;
      if (with_H) {
        int t = 0;
        for (int i = 0; i < 8; ++i)
          for (int j = i; j < 8; ++j) h[t++] += sd[i] * sd[j];
      }
    }
  }
  int t = 0;
  for (int i = 0; i < 8; ++i) {
    a->b[i] = b[i];
    if (with_H)
      for (int j = i; j < 8; ++j) a->H(i, j) = a->H(j, i) = h[t++];
  }
  a->ssd = ssd;
  a->count = count;
}

Eigen::Matrix3d normalized(const Eigen::Matrix3d& G) {
  const double d = G.determinant();
  return d > 0 ? Eigen::Matrix3d(G / std::cbrt(d)) : G;
}

// The largest motion (level pixels) of the level's image corners under the update
// D = I + [p0 p1 p2; p3 p4 p5; p6 p7 0], to first order.
double corner_motion(const Intrinsics& c, const Vector8d& p) {
  double m = 0;
  for (double x : {c.x_of_u(0), c.x_of_u(c.width - 1)})
    for (double y : {c.y_of_v(0), c.y_of_v(c.height - 1)}) {
      const double q = p[6] * x + p[7] * y;
      m = std::max(m, c.fx * std::abs(p[0] * x + p[1] * y + p[2] - x * q));
      m = std::max(m, c.fy * std::abs(p[3] * x + p[4] * y + p[5] - y * q));
    }
  return m;
}

// Cholesky factor of the 8 x 8 SPD Gauss-Newton matrix (lower triangle, in place of a copy),
// and the solve. Written out: Eigen's fixed-size LDLT under -march with AVX-512 trips a GCC
// 12 false positive (-Wmaybe-uninitialized inside its packet reduction).
struct Cholesky8 {
  double l[8][8] = {};
  bool ok = false;
  void compute(const Matrix8d& A) {
    ok = true;
    for (int j = 0; j < 8; ++j) {
      double d = A(j, j);
      for (int k = 0; k < j; ++k) d -= l[j][k] * l[j][k];
      if (!(d > 0)) {
        ok = false;
        return;
      }
      l[j][j] = std::sqrt(d);
      for (int i = j + 1; i < 8; ++i) {
        double v = A(i, j);
        for (int k = 0; k < j; ++k) v -= l[i][k] * l[j][k];
        l[i][j] = v / l[j][j];
      }
    }
  }
  Vector8d solve(const Vector8d& b) const {
    Vector8d y, x;
    for (int i = 0; i < 8; ++i) {
      double v = b[i];
      for (int k = 0; k < i; ++k) v -= l[i][k] * y[k];
      y[i] = v / l[i][i];
    }
    for (int i = 7; i >= 0; --i) {
      double v = y[i];
      for (int k = i + 1; k < 8; ++k) v -= l[k][i] * x[k];
      x[i] = v / l[i][i];
    }
    return x;
  }
};

// Gauss-Newton at one level from G; returns the iterations run. a: the last pass. The
// Hessian of the pixels in view is summed on the first iteration and kept for the others
// (the set in view barely changes once the steps are small; the residual is exact).
int align_level(const HomographyModel& m, const HomographyLevel& L, const double* I, int iterations,
                Eigen::Matrix3d* G, Accum* a) {
  const long interior = static_cast<long>(L.camera.width - 2) * (L.camera.height - 2);
  int it = 0;
  Cholesky8 solver;
  for (; it < iterations; ++it) {
    accumulate(L, I, *G, it == 0, a);
    if (a->count < 16 || a->count < m.params.min_overlap * interior) return it + 1;
    if (it == 0) solver.compute(a->H);
    if (!solver.ok) return it + 1;  // no texture in view to fix the eight parameters
    const Vector8d dp = solver.solve(a->b);
    if (!dp.allFinite()) return it + 1;
    Eigen::Matrix3d D;
    D << 1 + dp[0], dp[1], dp[2], dp[3], 1 + dp[4], dp[5], dp[6], dp[7], 1;
    const Eigen::Matrix3d Gn = normalized(*G * D.inverse());
    if (!Gn.allFinite()) return it + 1;
    *G = Gn;
    if (corner_motion(L.camera, dp) < m.params.tolerance) return it + 1;
  }
  return it;
}

}  // namespace

HomographyModel make_homography_model(const Intrinsics& camera, const HomographyParams& params,
                                      const ImageView& desired, double z_star) {
  if (!camera.valid()) throw std::invalid_argument("homography: invalid camera");
  if (!desired.consistent() || desired.width != camera.width || desired.height != camera.height)
    throw std::invalid_argument("homography: the desired image does not match the camera");
  if (camera.width < 8 || camera.height < 8) throw std::invalid_argument("homography: image smaller than 8 x 8");
  if (!(params.coarsest_width >= 8) || params.finest_width < 0 || params.iterations < 1 || params.acquisition_starts < 1 ||
      !(params.tolerance > 0) || !(params.acquisition_range >= 0 && params.acquisition_range <= 2) ||
      !(params.acquisition_max_rotation >= 0 && params.acquisition_max_rotation <= M_PI) || !(params.min_overlap > 0 && params.min_overlap <= 1) || !(params.max_residual > 0))
    throw std::invalid_argument("homography: parameters out of range");
  if (!(z_star > 0)) throw std::invalid_argument("homography: z_star must be positive");
  HomographyModel m;
  m.full = camera;
  m.params = params;
  m.z_star = z_star;
  for (const auto& [k, c] : level_cameras(camera, params)) {
    HomographyLevel L;
    L.k = k;
    L.camera = c;
    L.desired.assign(pixels(c), 0.0);
    L.x.resize(c.width);
    L.y.resize(c.height);
    for (int u = 0; u < c.width; ++u) L.x[u] = c.x_of_u(u);
    for (int v = 0; v < c.height; ++v) L.y[v] = c.y_of_v(v);
    m.levels.push_back(std::move(L));
  }
  const std::size_t n0 = pixels(m.levels[0].camera);
  std::vector<double> raw(n0), raw2(n0), tmp(n0);
  std::vector<std::vector<double>> lv;
  for (const auto& L : m.levels) lv.emplace_back(L.desired.size());
  build_pyramid(m, desired, raw.data(), raw2.data(), tmp.data(), lv.data());
  for (std::size_t l = 0; l < m.levels.size(); ++l) {
    HomographyLevel& L = m.levels[l];
    L.desired = lv[l];
    const int W = L.camera.width, H = L.camera.height;
    L.sd.reserve(static_cast<std::size_t>(W - 2) * (H - 2) * 8);
    for (int v = 1; v < H - 1; ++v)
      for (int u = 1; u < W - 1; ++u) {
        const double* T = L.desired.data() + static_cast<std::size_t>(v) * W + u;
        const double gx = 0.5 * L.camera.fx * (T[1] - T[-1]);
        const double gy = 0.5 * L.camera.fy * (T[W] - T[-W]);
        const double x = L.x[u], y = L.y[v], r = gx * x + gy * y;
        // d(x', y') / dp at p = 0 for G = I + [p0 p1 p2; p3 p4 p5; p6 p7 0]
        const double s[8] = {gx * x, gx * y, gx, gy * x, gy * y, gy, -x * r, -y * r};
        L.sd.insert(L.sd.end(), s, s + 8);
      }
  }
  return m;
}

HomographyData make_homography_data(const HomographyModel& model) {
  HomographyData d;
  for (const auto& L : model.levels) d.current.emplace_back(L.desired.size(), 0.0);
  d.scratch.assign(3 * model.levels[0].desired.size(), 0.0);
  return d;
}

MomentStatus align_homography(const HomographyModel& m, HomographyData& d, const ImageView& image,
                              HomographyResult* out) {
  *out = HomographyResult{};
  if (!image.consistent()) return MomentStatus::bad_image;
  if (image.width != m.full.width || image.height != m.full.height) return MomentStatus::size_mismatch;
  const std::size_t n0 = m.levels[0].desired.size();
  build_pyramid(m, image, d.scratch.data(), d.scratch.data() + n0, d.scratch.data() + 2 * n0, d.current.data());
  Accum a;
  Eigen::Matrix3d G = d.G;
  const int top = static_cast<int>(m.levels.size()) - 1;
  // coarse to fine from G at level `from`; the finest level's residual (mean square) and overlap
  auto refine = [&](Eigen::Matrix3d* Gc, int from, double* ms, long* count) {
    for (int l = from; l >= 0; --l)
      out->iterations += align_level(m, m.levels[l], d.current[l].data(), m.params.iterations, Gc, &a);
    accumulate(m.levels[0], d.current[0].data(), *Gc, false, &a);
    *count = a.count;
    *ms = a.count > 0 && Gc->allFinite() ? a.ssd / a.count : INFINITY;
  };
  double ms = INFINITY;
  long count = 0;
  if (d.valid) {
    refine(&G, top, &ms, &count);
  } else {
    // acquisition: every start at the coarsest level; the candidates with the smallest
    // residuals there refined in turn, the first that fits at the finest level kept (a
    // wrong alignment on a few blurred pixels can fit the coarsest level best)
    out->acquired = true;
    const HomographyLevel& L = m.levels[top];
    const long interior = static_cast<long>(L.camera.width - 2) * (L.camera.height - 2);
    // a grid of rotations about the optical axis and shifts of whole coarsest pixels,
    // scored by the residual alone; the best few refined by Gauss-Newton there
    constexpr int kCandidates = 6;
    Eigen::Matrix3d cand[kCandidates];
    double cres[kCandidates];
    int nc = 0;
    auto keep = [&](const Eigen::Matrix3d& Gs, double r) {  // sorted insertion, the kCandidates best
      int pos = nc < kCandidates ? nc++ : kCandidates;
      while (pos > 0 && cres[pos - 1] > r) {
        if (pos < kCandidates) {
          cand[pos] = cand[pos - 1];
          cres[pos] = cres[pos - 1];
        }
        --pos;
      }
      if (pos < kCandidates) {
        cand[pos] = Gs;
        cres[pos] = r;
      }
    };
    const int shu = static_cast<int>(std::ceil(m.params.acquisition_range * L.camera.fx));
    const int shv = static_cast<int>(std::ceil(m.params.acquisition_range * L.camera.fy));
    for (int s = 0; s < m.params.acquisition_starts; ++s) {
      // 0, +-step, +-2 step, ... within the largest rotation allowed
      const int k = (s + 1) / 2 * (s % 2 ? 1 : -1);
      const double th = 2.0 * M_PI * k / m.params.acquisition_starts;
      if (std::abs(th) > m.params.acquisition_max_rotation + 1e-12 || (s > 0 && std::abs(th) > M_PI - 1e-12 && k < 0))
        continue;
      for (int j = -shv; j <= shv; ++j)
        for (int i = -shu; i <= shu; ++i) {
          Eigen::Matrix3d Gs;
          Gs << std::cos(th), -std::sin(th), i / L.camera.fx, std::sin(th), std::cos(th), j / L.camera.fy, 0, 0, 1;
          accumulate(L, d.current[top].data(), Gs, false, &a);
          if (a.count < m.params.min_overlap * interior) continue;
          keep(Gs, a.ssd / a.count);
        }
    }
    const int ng = nc;
    Eigen::Matrix3d grid[kCandidates];
    for (int i = 0; i < ng; ++i) grid[i] = cand[i];
    nc = 0;
    for (int i = 0; i < ng; ++i) {
      Eigen::Matrix3d Gs = grid[i];
      out->iterations += align_level(m, L, d.current[top].data(), 2 * m.params.iterations, &Gs, &a);
      accumulate(L, d.current[top].data(), Gs, false, &a);
      if (a.count < m.params.min_overlap * interior || !Gs.allFinite()) continue;
      keep(Gs, a.ssd / a.count);
    }
    const double accept = m.params.accept_residual / 255.0;
    for (int i = 0; i < nc; ++i) {
      Eigen::Matrix3d Gc = cand[i];
      double msc = INFINITY;
      long cc = 0;
      refine(&Gc, top - 1, &msc, &cc);
      if (msc < ms) {
        ms = msc;
        count = cc;
        G = Gc;
      }
      if (ms <= accept * accept) break;
    }
  }
  const long interior = static_cast<long>(m.levels[0].camera.width - 2) * (m.levels[0].camera.height - 2);
  out->G = G;
  out->overlap = static_cast<double>(count) / interior;
  out->residual = 255.0 * std::sqrt(ms);
  out->ok = G.allFinite() && out->overlap >= m.params.min_overlap && out->residual <= m.params.max_residual;
  d.valid = out->ok;
  if (out->ok) d.G = G;
  return MomentStatus::ok;
}

Pose decompose_homography(const Eigen::Matrix3d& G, double z_star) {
  // The polar factor of C = [G e1, G e2] in closed form, C (C^T C)^(-1/2): for the 2 x 2
  // SPD M = C^T C, sqrt(M) = (M + sqrt(det M) I) / s with s = sqrt(tr M + 2 sqrt(det M)),
  // and s = sigma1 + sigma2 (so lambda, their mean, is s / 2).
  const Eigen::Matrix<double, 3, 2> C = G.leftCols<2>();
  const Eigen::Matrix2d M = C.transpose() * C;
  const double rd = std::sqrt(std::max(0.0, M.determinant()));
  const double sum = std::sqrt(M.trace() + 2.0 * rd);
  const Eigen::Matrix2d sqrtM = (M + rd * Eigen::Matrix2d::Identity()) / sum;
  Eigen::Matrix<double, 3, 2> R12 = C * sqrtM.inverse();
  double lambda = 0.5 * sum;
  const Eigen::Vector3d r3 = R12.col(0).cross(R12.col(1));
  // the sign: the desired image centre (on the plane at z_star) in front of the camera
  Eigen::Vector3d g3 = G.col(2) / lambda;
  if (z_star * g3.z() < 0) {  // -G: flip R's first two columns (r3 unchanged) and lambda
    lambda = -lambda;
    R12 = -R12;
    g3 = -g3;
  }
  Pose p;
  p.R.col(0) = R12.col(0);
  p.R.col(1) = R12.col(1);
  p.R.col(2) = r3;
  p.t = z_star * (g3 - r3);
  return p;
}

Eigen::Matrix3d homography_of(const Pose& T, double z_star) {
  Eigen::Matrix3d G = T.R;
  G.col(2) += T.t / z_star;
  return G;
}

}  // namespace phomo
