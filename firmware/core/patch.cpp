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
  // A row's taught pixels in groups of kOct, in float lanes: the warp, the view test, the bilinear
  // sample of the frame's single-precision level (the passes' copy), the light undone, the occluder
  // test, the density and every sum, in per-lane accumulators over a half row added to double row
  // by row: a fixed order, the same bits on every instruction set (the double four-lane kernel
  // before: 0.50 -> 0.37 ms a call at 640 x 480 on a loaded machine, 36 -> 28 instructions a sample).
  // Single precision: places to 3e-5 pixel (the view test differs from a double one only within that
  // of the frame's edge), samples and densities to 6e-8 relative, a half row's sums (at most 20 terms
  // a lane at 320 pixels) to about 1e-6 of their size before they are added in double; the moments
  // match the plain double definition to 1e-7 of m00 (Patch.SumsMatchThePlainDefinition).
  PatchSums out;
  const HomographyLevel& L = model.levels[static_cast<std::size_t>(level)];
  const float* I = homography_pass_level(model, data, level);
  const float* clip = homography_pass_clip(model, data, level);
  const float lim = static_cast<float>(L.index == 0 ? kMaxClippedFinest : kMaxClippedCoarse);
  const Intrinsics& c = L.camera;
  const int W = c.width, H = c.height;
  const float umax = static_cast<float>(W - 1), vmax = static_cast<float>(H - 1);
  const float k = static_cast<float>(G.determinant() * c.pixel_area());
  const float g00 = static_cast<float>(G(0, 0)), g10 = static_cast<float>(G(1, 0)), g20 = static_cast<float>(G(2, 0));
  const float cx = static_cast<float>(c.cx), cy = static_cast<float>(c.cy), fx = static_cast<float>(c.fx),
              fy = static_cast<float>(c.fy);
  const float c1 = static_cast<float>(photo[1]), c3f = static_cast<float>(photo[3]),
              ic0f = static_cast<float>(1.0 / photo[0]), cutf = static_cast<float>(cut);
  const IOct lane = {0, 1, 2, 3, 4, 5, 6, 7};
  IOct behind = {}, seenq = {}, occq = {};
  // order 2 and 3 of the whole patch: x^2, xy, y^2, x^3, x^2 y, x y^2, y^3
  double hi[7] = {};
  // the first column of the patch's right half (u_x >= 0): each row runs its left columns, then its
  // right ones, so that a group of lanes lies in one half (no blend, fewer live accumulators)
  int ucut = 0;
  while (ucut < W && L.x[ucut] < 0) ++ucut;
  for (int v = 0; v < H; ++v) {
    const double y = L.y[v];
    const float* T = L.desired_f.data() + static_cast<std::size_t>(v) * W;  // (padded: 8 can be read)
    const float* Tc = L.clipped.data() + static_cast<std::size_t>(v) * W;
    const float wy = static_cast<float>(G(2, 1) * y + G(2, 2)), ny = static_cast<float>(G(0, 1) * y + G(0, 2)),
                my = static_cast<float>(G(1, 1) * y + G(1, 2)), gy = static_cast<float>(photo[0] + photo[2] * y);
    const int top = y >= 0 ? 2 : 0;
    FOct hr[7] = {};
    // columns [u_begin, u_end) of the row into quarter (m00, m10, m01 of that half) and hr
    auto half = [&](int u_begin, int u_end, double* quarter) __attribute__((always_inline)) {
      FOct lo[3] = {};
      for (int u = u_begin; u < u_end; u += kOct) {
        const int n = std::min(kOct, u_end - u);
        const FOct x = load8f(L.xf.data() + u);
        const IOct live = lane < n;
        const FOct w = g20 * x + wy;
        const IOct front = live & (w > 1e-9f);
        behind |= live & ~front;
        const FOct gain = gy + c1 * x;
        // one division for both reciprocals: 1 / w and 1 / gain from 1 / (w gain)
        const FOct r = 1.0f / (front ? w * gain : oct(1.0f));
        const FOct iw = r * gain, igain = r * w;
        const FOct xc0 = (g00 * x + ny) * iw, yc0 = (g10 * x + my) * iw;
        const FOct ucr = cx + fx * xc0, vcr = cy + fy * yc0;
        const IOct view = front & (ucr >= 0) & (ucr <= umax) & (vcr >= 0) & (vcr <= vmax);
        seenq -= view;
        const FOct uc = view ? ucr : oct(0.0f), vc = view ? vcr : oct(0.0f);
        const FOct xc = front ? xc0 : oct(0.0f), yc = front ? yc0 : oct(0.0f);
        const FOct t = load8f(T + u), tc = load8f(Tc + u);
        // bilinear samples of the frame's level (each lane's 2 x 2 neighbourhood: its top-left
        // pixel clamped so that the neighbourhood is inside; a lane out of view samples (0, 0))
        IOct u0 = __builtin_convertvector(uc, IOct), v0 = __builtin_convertvector(vc, IOct);
        u0 = u0 >= W - 1 ? IOct{} + (W - 2) : u0;
        v0 = v0 >= H - 1 ? IOct{} + (H - 2) : v0;
        const FOct fu = uc - __builtin_convertvector(u0, FOct), fv = vc - __builtin_convertvector(v0, FOct);
        const IOct at = v0 * W + u0;
        const float *p0 = I + at[0], *p1 = I + at[1], *p2 = I + at[2], *p3 = I + at[3], *p4 = I + at[4],
                    *p5 = I + at[5], *p6 = I + at[6], *p7 = I + at[7];
        auto corner = [&](int off) {
          return FOct{p0[off], p1[off], p2[off], p3[off], p4[off], p5[off], p6[off], p7[off]};
        };
        const FOct Ib = (1 - fv) * ((1 - fu) * corner(0) + fu * corner(1)) + fv * ((1 - fu) * corner(W) + fu * corner(W + 1));
        const FOct cl = clip ? FOct{clip[at[0]], clip[at[1]], clip[at[2]], clip[at[3]], clip[at[4]], clip[at[5]],
                                    clip[at[6]], clip[at[7]]}
                             : FOct{};
        const FOct e = (Ib - gain * t - c3f) * ic0f;
        // beyond the cut (an occluder), or clipped in the frame or the taught image: T
        const IOct occ = view & (((e < 0 ? -e : e) >= cutf) | (tc > lim) | (cl > lim));
        occq -= occ;
        const FOct In = view & ~occ ? (Ib - c3f) * igain : t;
        const FOct j = front ? In * (k * (iw * iw * iw)) : oct(0.0f);
        const FOct jx = j * xc, jy = j * yc;
        lo[0] += j;
        lo[1] += jx;
        lo[2] += jy;
        hr[0] += jx * xc;
        hr[1] += jx * yc;
        hr[2] += jy * yc;
        hr[3] += jx * xc * xc;
        hr[4] += jx * xc * yc;
        hr[5] += jx * yc * yc;
        hr[6] += jy * yc * yc;
      }
      for (int i = 0; i < 3; ++i) quarter[i] += hsum(lo[i]);
    };
    half(0, ucut, out.quarter[top]);
    half(ucut, W, out.quarter[top + 1]);
    for (int i = 0; i < 7; ++i) hi[i] += hsum(hr[i]);
  }
  for (int i = 0; i < 3; ++i)
    out.m[i] = (out.quarter[0][i] + out.quarter[1][i]) + (out.quarter[2][i] + out.quarter[3][i]);
  for (int i = 0; i < 7; ++i) out.m[3 + i] = hi[i];
  out.in_view = hsum(seenq);
  out.occluded = hsum(occq);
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
