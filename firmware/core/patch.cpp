#include "patch.hpp"

#include <cmath>

namespace phomo {

namespace {

// The frame's level sampled at (u, v) (inside [0, W-1] x [0, H-1]), bilinear.
inline double bilinear(const double* I, int W, int H, double u, double v) {
  int u0 = static_cast<int>(u), v0 = static_cast<int>(v);
  if (u0 >= W - 1) u0 = W - 2;
  if (v0 >= H - 1) v0 = H - 2;
  const double fu = u - u0, fv = v - v0;
  const double* r0 = I + static_cast<std::size_t>(v0) * W + u0;
  const double* r1 = r0 + W;
  const double a = r0[0] + fu * (r0[1] - r0[0]);
  const double b = r1[0] + fu * (r1[1] - r1[0]);
  return a + fv * (b - a);
}

// One taught pixel: its current coordinates, its normalized intensity times the Jacobian and
// the pixel area (the moment density), whether it was seen; false when behind the camera.
struct Sample {
  double x, y, j;
  bool seen;
};
inline bool sample(const HomographyLevel& L, const double* I, const Eigen::Matrix3d& G, double detG, double area,
                   const double* ph, int u, int v, Sample* s) {
  const double xt = L.x[u], yt = L.y[v];
  const double w = G(2, 0) * xt + G(2, 1) * yt + G(2, 2);
  if (!(w > 1e-9)) return false;
  const double iw = 1.0 / w;
  s->x = (G(0, 0) * xt + G(0, 1) * yt + G(0, 2)) * iw;
  s->y = (G(1, 0) * xt + G(1, 1) * yt + G(1, 2)) * iw;
  const Intrinsics& c = L.camera;
  const double uc = c.cx + c.fx * s->x, vc = c.cy + c.fy * s->y;
  const int W = c.width, H = c.height;
  s->seen = uc >= 0 && uc <= W - 1 && vc >= 0 && vc <= H - 1;
  const double In = s->seen ? (bilinear(I, W, H, uc, vc) - ph[3]) / (ph[0] + ph[1] * xt + ph[2] * yt)
                            : L.desired[static_cast<std::size_t>(v) * W + u];
  s->j = In * detG * iw * iw * iw * area;
  return true;
}

inline int quarter(const HomographyLevel& L, int u, int v) { return (L.x[u] >= 0 ? 1 : 0) + (L.y[v] >= 0 ? 2 : 0); }

bool finish(PatchSums* s) {
  bool finite = true;
  for (auto& q : s->m)
    for (double x : q) finite = finite && std::isfinite(x);
  const double a = s->m[0][0] + s->m[1][0] + s->m[2][0] + s->m[3][0];
  return finite && a > 0;
}

}  // namespace

PatchSums patch_sums(const HomographyModel& model, const HomographyData& data, int level, const Eigen::Matrix3d& G,
                     const double photo[4]) {
  PatchSums out;
  const HomographyLevel& L = model.levels[static_cast<std::size_t>(level)];
  const double* I = data.current[static_cast<std::size_t>(level)].data();
  const int W = L.camera.width, H = L.camera.height;
  const double detG = G.determinant(), area = L.camera.pixel_area();
  bool front = true;
  for (int v = 0; v < H; ++v) {
    // a row's sums by quarter: m_pq += x^p y^q j, the powers built up by products
    double row[2][kPatchMoments] = {};
    for (int u = 0; u < W; ++u) {
      Sample s;
      if (!sample(L, I, G, detG, area, photo, u, v, &s)) {
        front = false;
        continue;
      }
      out.in_view += s.seen;
      double* r = row[L.x[u] >= 0 ? 1 : 0];
      double xp[kPatchOrder + 1], yq[kPatchOrder + 1];
      xp[0] = s.j;
      yq[0] = 1.0;
      for (int k = 1; k <= kPatchOrder; ++k) {
        xp[k] = xp[k - 1] * s.x;
        yq[k] = yq[k - 1] * s.y;
      }
      for (int n = 0; n <= kPatchOrder; ++n)
        for (int q = 0; q <= n; ++q) r[moment_index(n - q, q)] += xp[n - q] * yq[q];
    }
    const int top = L.y[v] >= 0 ? 2 : 0;
    for (int h = 0; h < 2; ++h)
      for (int i = 0; i < kPatchMoments; ++i) out.m[top + h][i] += row[h][i];
  }
  out.samples = static_cast<long>(W) * H;
  out.ok = front && finish(&out);
  return out;
}

PatchSums reference_patch_sums(const HomographyModel& model, const HomographyData& data, int level,
                               const Eigen::Matrix3d& G, const double photo[4]) {
  PatchSums out;
  const HomographyLevel& L = model.levels[static_cast<std::size_t>(level)];
  const double* I = data.current[static_cast<std::size_t>(level)].data();
  const int W = L.camera.width, H = L.camera.height;
  bool front = true;
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      // the warp and its Jacobian determinant from G itself (not its closed form det G / w^3):
      // central differences of g at the taught pixel
      const Eigen::Vector3d p = G * Eigen::Vector3d(L.x[u], L.y[v], 1.0);
      if (!(p.z() > 1e-9)) {
        front = false;
        continue;
      }
      const double x = p.x() / p.z(), y = p.y() / p.z();
      const double h = 1e-6;
      auto g = [&](double dx, double dy) {
        const Eigen::Vector3d q = G * Eigen::Vector3d(L.x[u] + dx, L.y[v] + dy, 1.0);
        return Eigen::Vector2d(q.x() / q.z(), q.y() / q.z());
      };
      Eigen::Matrix2d J;
      J.col(0) = (g(h, 0) - g(-h, 0)) / (2 * h);
      J.col(1) = (g(0, h) - g(0, -h)) / (2 * h);
      const double uc = L.camera.u_of_x(x), vc = L.camera.v_of_y(y);
      double In;
      if (uc >= 0 && uc <= W - 1 && vc >= 0 && vc <= H - 1) {
        const int u0 = std::min(static_cast<int>(std::floor(uc)), W - 2), v0 = std::min(static_cast<int>(std::floor(vc)), H - 2);
        const double a = uc - u0, b = vc - v0;
        auto at = [&](int uu, int vv) { return I[static_cast<std::size_t>(vv) * W + uu]; };
        const double Ib = (1 - a) * (1 - b) * at(u0, v0) + a * (1 - b) * at(u0 + 1, v0) + (1 - a) * b * at(u0, v0 + 1) +
                          a * b * at(u0 + 1, v0 + 1);
        In = (Ib - photo[3]) / (photo[0] + photo[1] * L.x[u] + photo[2] * L.y[v]);
        ++out.in_view;
      } else {
        In = L.desired[static_cast<std::size_t>(v) * W + u];
      }
      const double jd = In * std::abs(J.determinant()) * L.camera.pixel_area();
      const int k = quarter(L, u, v);
      for (int i = 0; i < kPatchMoments; ++i) {
        int pp, qq;
        moment_pq(i, &pp, &qq);
        out.m[k][i] += std::pow(x, pp) * std::pow(y, qq) * jd;
      }
    }
  out.samples = static_cast<long>(W) * H;
  out.ok = front && finish(&out);
  return out;
}

PatchModel make_patch_model(double z_star, int level) {
  PatchModel m;
  m.interaction = make_interaction_model(Weight{}, kPatchOrder);
  m.params.set = FeatureSet::dof4;
  m.params.z_star = z_star;
  m.params.a_star = 1.0;
  m.level = level;
  return m;
}

const char* patch_feature_name(int i) {
  static const char* k[6] = {"xn", "yn", "an", "tx", "ty", "alpha"};
  return i >= 0 && i < 6 ? k[i] : "?";
}

void patch_features(const PatchModel& model, const PatchSums& sums, const Plane& plane, FeatureVector* s,
                    FeatureMatrix* L) {
  double m[kPatchMoments], half[4][kPatchMoments];  // half: left, right, top, bottom
  for (int i = 0; i < kPatchMoments; ++i) {
    const double* q0 = sums.m[0];
    const double* q1 = sums.m[1];
    const double* q2 = sums.m[2];
    const double* q3 = sums.m[3];
    m[i] = q0[i] + q1[i] + q2[i] + q3[i];
    half[0][i] = q0[i] + q2[i];
    half[1][i] = q1[i] + q3[i];
    half[2][i] = q0[i] + q1[i];
    half[3][i] = q2[i] + q3[i];
  }
  double Lm[moment_count(kPatchOrder - 1) * 6], Lh[4][moment_count(kPatchOrder - 1) * 6];
  evaluate_interaction(model.interaction, m, plane, Lm);
  for (int h = 0; h < 4; ++h) evaluate_interaction(model.interaction, half[h], plane, Lh[h]);
  FeatureVector s4;
  FeatureMatrix L4;
  compute_features_and_interaction(model.params, m, Lm, &s4, &L4);
  s->setZero();
  L->setZero();
  for (int i = 0; i < 3; ++i) {
    (*s)[i] = s4[i];
    L->row(i) = L4.row(i);
  }
  (*s)[5] = s4[3];
  L->row(5) = L4.row(3);
  const double a = m[0];
  Eigen::Map<const Eigen::Matrix<double, 1, 6>> La(Lm), Ll(Lh[0]), Lr(Lh[1]), Lt(Lh[2]), Lb(Lh[3]);
  // t = (a_1 - a_0) / a: L_t = (L_1 - L_0) / a - t L_a / a
  (*s)[3] = (half[1][0] - half[0][0]) / a;
  L->row(3) = (Lr - Ll) / a - (*s)[3] * La / a;
  (*s)[4] = (half[3][0] - half[2][0]) / a;
  L->row(4) = (Lb - Lt) / a - (*s)[4] * La / a;
}

Plane plane_of(const Pose& cMc_star, double z_star) {
  const Eigen::Vector3d n = cMc_star.R.col(2);
  const double d = z_star + n.dot(cMc_star.t);
  return Plane{n.x() / d, n.y() / d, n.z() / d};
}

}  // namespace phomo
