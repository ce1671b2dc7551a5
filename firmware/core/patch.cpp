#include "patch.hpp"

#include <algorithm>
#include <cmath>

namespace phomo {

namespace {

bool finish(PatchSums* s) {
  bool finite = true;
  for (double x : s->m) finite = finite && std::isfinite(x);
  for (auto& q : s->quarter)
    for (double x : q) finite = finite && std::isfinite(x);
  return finite && s->m[0] > 0;
}

}  // namespace

PHOMO_HOT PatchSums patch_sums(const HomographyModel& model, const HomographyData& data, int level,
                               const Eigen::Matrix3d& G, const double photo[4], double cut) {
  // A row's taught pixels in groups of kQuad, every operation lane by lane (the warp, the view
  // test, the bilinear sample, the light undone, the density, each sum in per-lane
  // accumulators in a fixed order: the same bits on every instruction set).
  PatchSums out;
  const HomographyLevel& L = model.levels[static_cast<std::size_t>(level)];
  const double* I = data.current[static_cast<std::size_t>(level)].data();
  const double* clip = data.unclipped ? nullptr : data.clipped[static_cast<std::size_t>(level)].data();
  const double lim = L.index == 0 ? kMaxClippedFinest : kMaxClippedCoarse;
  const Intrinsics& c = L.camera;
  const int W = c.width, H = c.height;
  const double umax = W - 1, vmax = H - 1;
  const double k = G.determinant() * c.pixel_area();
  const double g00 = G(0, 0), g10 = G(1, 0), g20 = G(2, 0);
  const double c1 = photo[1], c3 = photo[3], ic0 = 1.0 / photo[0];
  const LQuad lane = {0, 1, 2, 3};
  LQuad behind = {}, seenq = {}, occq = {};
  // order 2 and 3 of the whole patch: x^2, xy, y^2, x^3, x^2 y, x y^2, y^3
  Quad hi[7] = {};
  // the first column of the patch's right half (u_x >= 0): each row runs its left columns, then its
  // right ones, so that a group of lanes lies in one half (no blend, fewer live accumulators)
  int ucut = 0;
  while (ucut < W && L.x[ucut] < 0) ++ucut;
  for (int v = 0; v < H; ++v) {
    const double y = L.y[v];
    const double* T = L.desired.data() + static_cast<std::size_t>(v) * W;
    const float* Tc = L.clipped.data() + static_cast<std::size_t>(v) * W;  // (padded: 4 can be read)
    const double wy = G(2, 1) * y + G(2, 2), ny = G(0, 1) * y + G(0, 2), my = G(1, 1) * y + G(1, 2);
    const double gy = photo[0] + photo[2] * y;
    const int top = y >= 0 ? 2 : 0;
    // columns [u_begin, u_end) of the row into lo (m00, m10, m01 of that half) and hi
    auto half = [&](int u_begin, int u_end, double* quarter) __attribute__((always_inline)) {
      Quad lo[3] = {};
      for (int u = u_begin; u < u_end; u += kQuad) {
        const int n = std::min(kQuad, u_end - u);
        const Quad x = load_lanes(L.x.data() + u, n), t = load_lanes(T + u, n), tc = to_quad(load4f(Tc + u));
        const LQuad live = lane < n;
        const Quad w = g20 * x + wy;
        const LQuad front = live & (w > 1e-9);
        behind |= live & ~front;
        const Quad gain = gy + c1 * x;
        // one division for both reciprocals: 1 / w and 1 / gain from 1 / (w gain)
        const Quad r = 1.0 / (front ? w * gain : quad(1.0));
        const Quad iw = r * gain, igain = r * w;
        const Quad xc = (g00 * x + ny) * iw, yc = (g10 * x + my) * iw;
        const Quad ucr = c.cx + c.fx * xc, vcr = c.cy + c.fy * yc;
        const LQuad view = front & (ucr >= 0) & (ucr <= umax) & (vcr >= 0) & (vcr <= vmax);
        seenq -= view;
        const Quad uc = view ? ucr : quad(0.0), vc = view ? vcr : quad(0.0);
        IQuad at;
        const Quad Ib = bilinear_lanes(I, W, H, uc, vc, &at);
        const Quad cl = clip ? worst_of_four(clip, W, at) : Quad{};
        const Quad e = (Ib - gain * t - c3) * ic0;
        // beyond the cut (an occluder), or clipped in the frame or the taught image: T
        const LQuad occ = view & (((e < 0 ? -e : e) >= cut) | (tc > lim) | (cl > lim));
        occq -= occ;
        const Quad In = view & ~occ ? (Ib - c3) * igain : t;
        const Quad j = front ? In * (k * (iw * iw * iw)) : quad(0.0);
        const Quad jx = j * xc, jy = j * yc;
        lo[0] += j;
        lo[1] += jx;
        lo[2] += jy;
        hi[0] += jx * xc;
        hi[1] += jx * yc;
        hi[2] += jy * yc;
        hi[3] += jx * xc * xc;
        hi[4] += jx * xc * yc;
        hi[5] += jx * yc * yc;
        hi[6] += jy * yc * yc;
      }
      for (int i = 0; i < 3; ++i) quarter[i] += hsum(lo[i]);
    };
    half(0, ucut, out.quarter[top]);
    half(ucut, W, out.quarter[top + 1]);
  }
  for (int i = 0; i < 3; ++i)
    out.m[i] = (out.quarter[0][i] + out.quarter[1][i]) + (out.quarter[2][i] + out.quarter[3][i]);
  for (int i = 0; i < 7; ++i) out.m[3 + i] = hsum(hi[i]);
  for (int l = 0; l < kQuad; ++l) {
    out.in_view += seenq[l];
    out.occluded += occq[l];
  }
  out.samples = static_cast<long>(W) * H;
  out.ok = !any(behind) && finish(&out);
  return out;
}

PatchSums reference_patch_sums(const HomographyModel& model, const HomographyData& data, int level,
                               const Eigen::Matrix3d& G, const double photo[4], double cut) {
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
        const double gain = photo[0] + photo[1] * L.x[u] + photo[2] * L.y[v];
        const double t = L.desired[static_cast<std::size_t>(v) * W + u];
        const double lim = L.index == 0 ? kMaxClippedFinest : kMaxClippedCoarse;
        bool clipped = L.clipped[static_cast<std::size_t>(v) * W + u] > lim;
        if (!data.unclipped) {
          const std::vector<double>& cf = data.clipped[static_cast<std::size_t>(level)];
          for (int dv = 0; dv < 2; ++dv)
            for (int du = 0; du < 2; ++du) clipped = clipped || cf[static_cast<std::size_t>(v0 + dv) * W + u0 + du] > lim;
        }
        const bool occluded = clipped || std::abs((Ib - gain * t - photo[3]) / photo[0]) >= cut;
        In = occluded ? t : (Ib - photo[3]) / gain;
        ++out.in_view;
        out.occluded += occluded;
      } else {
        In = L.desired[static_cast<std::size_t>(v) * W + u];
      }
      const double jd = In * std::abs(J.determinant()) * L.camera.pixel_area();
      const int k = (L.x[u] >= 0 ? 1 : 0) + (L.y[v] >= 0 ? 2 : 0);
      for (int i = 0; i < kPatchMoments; ++i) {
        int pp, qq;
        moment_pq(i, &pp, &qq);
        const double mi = std::pow(x, pp) * std::pow(y, qq) * jd;
        out.m[i] += mi;
        if (i < 3) out.quarter[k][i] += mi;
      }
    }
  out.samples = static_cast<long>(W) * H;
  out.ok = front && finish(&out);
  return out;
}

PatchModel make_patch_model(double z_star, int level) {
  PatchModel m;
  m.interaction = make_interaction_model(Weight{}, kPatchOrder);
  m.area = make_interaction_model(Weight{}, 1);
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
  // the halves' m00, m10, m01: left, right, top, bottom
  const auto& q = sums.quarter;
  double half[4][3];
  for (int i = 0; i < 3; ++i) {
    half[0][i] = q[0][i] + q[2][i];
    half[1][i] = q[1][i] + q[3][i];
    half[2][i] = q[0][i] + q[1][i];
    half[3][i] = q[2][i] + q[3][i];
  }
  // L of the whole patch's moments of order <= 2; the order-3 rows are not formed (they would need
  // order 4) and are NaN, so that a feature that came to use them would show it in every test
  double Lm[kPatchMoments * 6];
  evaluate_interaction(model.interaction, sums.m, plane, Lm);
  for (int i = moment_count(kPatchOrder - 1) * 6; i < kPatchMoments * 6; ++i) Lm[i] = NAN;
  double Lh[4][6];
  for (int h = 0; h < 4; ++h) evaluate_interaction(model.area, half[h], plane, Lh[h]);
  FeatureVector s4;
  FeatureMatrix L4;
  compute_features_and_interaction(model.params, sums.m, Lm, &s4, &L4);
  s->setZero();
  L->setZero();
  for (int i = 0; i < 3; ++i) {
    (*s)[i] = s4[i];
    L->row(i) = L4.row(i);
  }
  (*s)[5] = s4[3];
  L->row(5) = L4.row(3);
  const double a = sums.m[0];
  Eigen::Map<const Eigen::Matrix<double, 1, 6>> La(Lm), Ll(Lh[0]), Lr(Lh[1]), Lt(Lh[2]), Lb(Lh[3]);
  // t = (a_1 - a_0) / a: L_t = (L_1 - L_0) / a - t L_a / a
  (*s)[3] = (half[1][0] - half[0][0]) / a;
  L->row(3) = (Lr - Ll) / a - (*s)[3] * La / a;
  (*s)[4] = (half[3][0] - half[2][0]) / a;
  L->row(4) = (Lb - Lt) / a - (*s)[4] * La / a;
}

void patch_rows_4dof(FeatureVector* s, FeatureMatrix* L) {
  (*s)[3] = (*s)[5];
  L->row(3) = L->row(5);
  (*s)[4] = (*s)[5] = 0;
  L->row(4).setZero();
  L->row(5).setZero();
}

Plane plane_of(const Pose& cMc_star, double z_star) {
  const Eigen::Vector3d n = cMc_star.R.col(2);
  const double d = z_star + n.dot(cMc_star.t);
  return Plane{n.x() / d, n.y() / d, n.z() / d};
}

}  // namespace phomo
