// The plane homography: its decomposition against poses built independently, the dense
// alignment against the renderer's true displacement (acquired from nothing and warm
// started), and the position-based law in closed loop (exponential decrease of the pose
// error, the camera centre on the straight line).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>

#include "homography.hpp"
#include "plane_render.hpp"
#include "poses.hpp"
#include "servo.hpp"

using namespace phomo;
using namespace phomo::test;  // poses.hpp

namespace {

TEST(Homography, DecompositionRecoversThePose) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(-1, 1);
  for (int trial = 0; trial < 200; ++trial) {
    Vector6d p;
    p << 0.3 * U(rng), 0.3 * U(rng), 0.4 * U(rng), 0.5 * U(rng), 0.5 * U(rng), 2.5 * U(rng);
    const Pose T = pose_from_vector(p);
    const double z = 0.5 + std::abs(U(rng));
    // G by projecting the plane's points, not by the formula under test: x_c ~ G x_c*
    // G from four correspondences (DLT on exact points)
    Eigen::Matrix<double, 8, 8> M;
    Eigen::Matrix<double, 8, 1> rhs;
    const double q[4][2] = {{-0.2, -0.15}, {0.25, -0.1}, {0.2, 0.2}, {-0.15, 0.25}};
    for (int i = 0; i < 4; ++i) {
      const Eigen::Vector3d Xs(q[i][0] * z, q[i][1] * z, z);  // on the plane Z* = z
      const Eigen::Vector3d X = T * Xs;
      const double x = q[i][0], y = q[i][1], xc = X.x() / X.z(), yc = X.y() / X.z();
      M.row(2 * i) << x, y, 1, 0, 0, 0, -x * xc, -y * xc;
      M.row(2 * i + 1) << 0, 0, 0, x, y, 1, -x * yc, -y * yc;
      rhs[2 * i] = xc;
      rhs[2 * i + 1] = yc;
    }
    // Gaussian elimination with partial pivoting, written out (Eigen's 8 x 8 LU under
    // AVX-512 trips GCC 12's -Wuninitialized)
    double A[8][9];
    for (int i = 0; i < 8; ++i) {
      for (int j = 0; j < 8; ++j) A[i][j] = M(i, j);
      A[i][8] = rhs[i];
    }
    for (int c = 0; c < 8; ++c) {
      int p = c;
      for (int i = c + 1; i < 8; ++i)
        if (std::abs(A[i][c]) > std::abs(A[p][c])) p = i;
      for (int j = 0; j < 9; ++j) std::swap(A[c][j], A[p][j]);
      for (int i = c + 1; i < 8; ++i) {
        const double f = A[i][c] / A[c][c];
        for (int j = c; j < 9; ++j) A[i][j] -= f * A[c][j];
      }
    }
    Eigen::Matrix<double, 8, 1> h;
    for (int i = 7; i >= 0; --i) {
      double v = A[i][8];
      for (int j = i + 1; j < 8; ++j) v -= A[i][j] * h[j];
      h[i] = v / A[i][i];
    }
    Eigen::Matrix3d G;
    G << h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0;
    for (double scale : {1.0, -3.0, 0.2}) {
      const Pose D = decompose_homography(scale * G, z);
      EXPECT_LT((D.t - T.t).norm(), 1e-9) << trial;
      EXPECT_LT(angle_of(D.R.transpose() * T.R), 1e-9) << trial;
    }
    // and the forward formula agrees with the projected points up to scale
    const Eigen::Matrix3d F = homography_of(T, z);
    EXPECT_LT((F / F(2, 2) - G).norm(), 1e-9) << trial;
  }
}

struct Scene {
  Intrinsics cam = test::fd_camera();
  double z = 1.2;
  Pose desired = pose_from_vector((Vector6d() << 0, 0, 1.2, 0, 0, 0).finished());
  test::Texture tex = test::blob_texture(3);
};

// The alignment's model taught at the scene's desired pose (the default parameters, or p).
HomographyModel taught_model(const Scene& sc, const HomographyParams& p = HomographyParams{}) {
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, sc.tex);
  return make_homography_model(sc.cam, p, des.view(), sc.z);
}

// The homography servo taught at the scene's desired pose.
ServoConfig homography_config(const Scene& sc, int dof = 0, bool speed_limits = true) {
  ServoConfig cfg;
  cfg.method = Method::homography;
  cfg.z_star = sc.z;
  cfg.dof = dof;
  if (!speed_limits) cfg.control.max_linear = cfg.control.max_angular = INFINITY;
  return cfg;
}

// A camera whose levels' interior widths (201, 100, 49) are no multiple of the kernel's lanes.
Intrinsics odd_camera() {
  Intrinsics cam;
  cam.width = 203;
  cam.height = 151;
  cam.fx = cam.fy = 190.0;
  cam.cx = 101.3;
  cam.cy = 74.8;
  return cam;
}

// A render as 8-bit pixels at a gain (clipped to 0-255).
std::vector<std::uint8_t> to_u8(const test::Rendered& img, double gain = 1.0) {
  std::vector<std::uint8_t> out(img.pixels.size());
  for (std::size_t i = 0; i < img.pixels.size(); ++i)
    out[i] = static_cast<std::uint8_t>(std::clamp(std::round(255.0 * gain * img.pixels[i]), 0.0, 255.0));
  return out;
}

// The steepest-descent store: every interior pixel's 8 values at their own index (each index
// once, the padding zero), equal to the definition (the taught level's central differences
// through d(x', y')/dp of G = I + [p0 p1 p2; p3 p4 p5; p6 p7 0]) to single precision, on levels
// whose interior widths (201, 100, 49) are no multiple of the kernel's lanes.
TEST(Homography, SteepestDescentImagesAreStoredPixelByPixel) {
  const Intrinsics cam = odd_camera();
  const Scene sc;
  const std::vector<std::uint8_t> des8 = to_u8(test::render_plane(cam, sc.desired, sc.tex));
  const ImageView dv{des8.data(), cam.width, cam.height, static_cast<std::size_t>(cam.width), PixelType::u8};
  HomographyParams params;
  params.finest_width = 0;
  const HomographyModel m = make_homography_model(cam, params, dv, sc.z);
  ASSERT_GE(m.levels.size(), 3u);
  for (const HomographyLevel& L : m.levels) {
    const Intrinsics& c = L.camera;
    const int W = c.width, H = c.height;
    std::vector<int> hits(L.sd.size(), 0);
    double worst = 0;
    for (int v = 1; v < H - 1; ++v)
      for (int u = 1; u < W - 1; ++u) {
        auto T = [&](int uu, int vv) { return L.desired[static_cast<std::size_t>(vv) * W + uu]; };
        const double gx = 0.5 * c.fx * (T(u + 1, v) - T(u - 1, v)), gy = 0.5 * c.fy * (T(u, v + 1) - T(u, v - 1));
        const double x = c.x_of_u(u), y = c.y_of_v(v), r = gx * x + gy * y;
        const double want[8] = {gx * x, gx * y, gx, gy * x, gy * y, gy, -x * r, -y * r};
        for (int i = 0; i < 8; ++i) {
          const std::size_t at = L.sd_index(u, v, i);
          ASSERT_LT(at, L.sd.size()) << "level " << L.index << " (" << u << ", " << v << ") " << i;
          ++hits[at];
          const double err = std::abs(L.sd[at] - want[i]) / (std::abs(want[i]) + 1e-6);
          worst = std::max(worst, err);
        }
      }
    EXPECT_LT(worst, 2e-7) << "level " << L.index;  // float rounding (2^-24 = 6e-8) and an ulp of the gradient
    long once = 0, zero_pad = 0, pad = 0;
    for (std::size_t k = 0; k < L.sd.size(); ++k) {
      EXPECT_LE(hits[k], 1) << "level " << L.index << " index " << k;
      once += hits[k] == 1;
      if (hits[k] == 0) {
        ++pad;
        zero_pad += L.sd[k] == 0.0f;
      }
    }
    EXPECT_EQ(once, 8L * (W - 2) * (H - 2)) << "level " << L.index;
    EXPECT_EQ(zero_pad, pad) << "level " << L.index;
    EXPECT_EQ(pad, 8L * (H - 2) * (L.sd_stride - (W - 2))) << "level " << L.index;
  }
}

// The vectorized kernel (float lanes of pixels, the template Hessian less the pixels not used, the
// frame's clipped lookups skipped when nothing is clipped) against plain loops over the same
// level data: a frame size whose interior rows are no multiple of the lanes, part of the taught
// image out of view, clipped pixels or none, weighted and not, a light that is not the identity.
TEST(Homography, PassSumsMatchPlainLoops) {
  const Intrinsics cam = odd_camera();
  const Scene sc;
  const std::vector<std::uint8_t> des8 = to_u8(test::render_plane(cam, sc.desired, sc.tex), 1.0);
  const ImageView dv{des8.data(), cam.width, cam.height, static_cast<std::size_t>(cam.width), PixelType::u8};
  HomographyParams params;
  params.finest_width = 0;  // the full 203 x 151 as the finest level (interior 201 wide)
  const HomographyModel m = make_homography_model(cam, params, dv, sc.z);
  ASSERT_GE(m.levels.size(), 3u);
  const Pose start = start_from(sc.desired, disp(0.12, -0.05, 0.08, 4, -3, 20));
  const Eigen::Matrix3d G = homography_of(truth(start, sc.desired), sc.z);
  const double photo[4] = {1.1, 0.05, -0.03, 0.02};
  int cases = 0;
  for (double gain : {1.0, 1.8}) {  // 1.8: a part of the frame clipped white
    const std::vector<std::uint8_t> cur8 = to_u8(test::render_plane(cam, start, sc.tex), gain);
    const ImageView cv{cur8.data(), cam.width, cam.height, static_cast<std::size_t>(cam.width), PixelType::u8};
    HomographyData d = make_homography_data(m);
    ASSERT_EQ(prepare_homography_frame(m, d, cv), MomentStatus::ok);
    EXPECT_EQ(d.unclipped, gain == 1.0) << "gain " << gain;
    for (int level : {0, 1, 2})
      for (double cut : {static_cast<double>(INFINITY), 0.05}) {
        const HomographyLevel& L = m.levels[level];
        const Intrinsics& c = L.camera;
        const int W = c.width, Hh = c.height;
        const std::vector<double>& I = d.current[level];
        const std::vector<double>& clip = d.clipped[level];
        const double lim = level == 0 ? 0.0 : 0.5, probe = 0.03;
        Eigen::Matrix<double, 8, 8> H = Eigen::Matrix<double, 8, 8>::Zero();
        Eigen::Matrix<double, 8, 1> b = Eigen::Matrix<double, 8, 1>::Zero();
        Eigen::Matrix4d P = Eigen::Matrix4d::Zero();
        Eigen::Vector4d q = Eigen::Vector4d::Zero();
        double wsum = 0, ii = 0, area = 0;
        long count = 0, in_view = 0, outliers = 0, beyond = 0;
        for (int v = 1; v < Hh - 1; ++v)
          for (int u = 1; u < W - 1; ++u) {
            const double x = c.x_of_u(u), y = c.y_of_v(v);
            const double wz = G(2, 0) * x + (G(2, 1) * y + G(2, 2));
            const Eigen::Vector3d X(G(0, 0) * x + (G(0, 1) * y + G(0, 2)), G(1, 0) * x + (G(1, 1) * y + G(1, 2)), wz);
            if (!(X.z() > 1e-9)) continue;
            const double uc = c.cx + c.fx * X.x() * (1.0 / X.z()), vc = c.cy + c.fy * X.y() * (1.0 / X.z());
            if (!(uc >= 0 && uc <= W - 1 && vc >= 0 && vc <= Hh - 1)) continue;
            ++in_view;
            area += 1.0 / (X.z() * X.z() * X.z());
            const int u0 = std::min(static_cast<int>(std::floor(uc)), W - 2), v0 = std::min(static_cast<int>(std::floor(vc)), Hh - 2);
            auto at = [&](const auto& img, int uu, int vv) { return static_cast<double>(img[static_cast<std::size_t>(vv) * W + uu]); };
            const bool clipped = at(L.clipped, u, v) > lim ||
                                 (!d.unclipped && std::max({at(clip, u0, v0), at(clip, u0 + 1, v0), at(clip, u0, v0 + 1),
                                                            at(clip, u0 + 1, v0 + 1)}) > lim);
            if (clipped) continue;
            const double fu = uc - u0, fv = vc - v0;
            const double Iw = (1 - fv) * ((1 - fu) * at(I, u0, v0) + fu * at(I, u0 + 1, v0)) +
                              fv * ((1 - fu) * at(I, u0, v0 + 1) + fu * at(I, u0 + 1, v0 + 1));
            const double T = at(L.desired, u, v);
            const double e = (Iw - ((photo[0] + photo[2] * y) + photo[1] * x) * T - photo[3]) * (1.0 / photo[0]);
            ++count;
            beyond += std::abs(e) >= probe;
            double wt = 1;
            if (std::isfinite(cut)) {
              const double r = std::abs(e) / cut;
              if (r >= 1) {
                ++outliers;
                continue;
              }
              wt = (1 - r * r) * (1 - r * r);
            }
            // the steepest-descent image as the model stores it, found by its index (the layout's
            // own test checks the values against their definition)
            Eigen::Matrix<double, 8, 1> sd;
            for (int i = 0; i < 8; ++i) sd[i] = L.sd[L.sd_index(u, v, i)];
            H += wt * sd * sd.transpose();
            b += wt * e * sd;
            const Eigen::Vector4d phi(T, x * T, y * T, 1);
            P += wt * phi * phi.transpose();
            q += wt * Iw * phi;
            ii += wt * Iw * Iw;
            wsum += wt;
          }
        const HomographyPassSums k = homography_pass(m, d, level, G, photo, cut, probe);
        const std::string what = "gain " + std::to_string(gain) + " level " + std::to_string(level) + " cut " + std::to_string(cut);
        EXPECT_EQ(k.in_view, in_view) << what;
        EXPECT_EQ(k.count, count) << what;
        EXPECT_EQ(k.outliers, outliers) << what;
        EXPECT_EQ(k.beyond, beyond) << what;
        EXPECT_LT(in_view, static_cast<long>(W - 2) * (Hh - 2)) << what << ": a part must be out of view";
        EXPECT_GT(count, 100) << what;
        if (gain != 1.0) {
          EXPECT_LT(count, in_view) << what << ": some pixels in view must be clipped";
        }
        if (std::isfinite(cut)) {
          EXPECT_GT(outliers, 0) << what;
        }
        // the kernel's sums are single precision within a row (float lanes, added in double row by
        // row): 2e-5 of the largest element (measured here at most 6.6e-6, for b); the counts above
        // and the view are exact (the warp and the view test are double)
        auto close = [&](double got, double want, double scale, const char* name) {
          EXPECT_NEAR(got, want, 2e-5 * scale) << what << " " << name;
        };
        const double hs = H.cwiseAbs().maxCoeff(), bs = b.cwiseAbs().maxCoeff() + 1e-12;
        for (int i = 0; i < 8; ++i) {
          close(k.b[i], b[i], bs, "b");
          for (int j = 0; j < 8; ++j) close(k.H(i, j), H(i, j), hs, "H");
        }
        const int pi[10][2] = {{0, 0}, {0, 1}, {0, 2}, {0, 3}, {1, 1}, {1, 2}, {1, 3}, {2, 2}, {2, 3}, {3, 3}};
        for (int i = 0; i < 9; ++i) close(k.P[i], P(pi[i][0], pi[i][1]), P.cwiseAbs().maxCoeff(), "P");
        for (int i = 0; i < 4; ++i) close(k.q[i], q[i], q.cwiseAbs().maxCoeff(), "q");
        close(k.wsum, wsum, wsum, "wsum");
        close(k.ii, ii, ii, "ii");
        const double covered = std::abs(G.determinant()) * area / (static_cast<double>(W - 2) * (Hh - 2));
        close(k.covered, covered, covered, "covered");
        ++cases;
      }
  }
  EXPECT_EQ(cases, 12);
}

// The search scores a grid of shifts at once (rows of shifts in the lanes, the taught sums by
// differences): every shift's sums must be those of the pass at that shift's homography, the
// counts exactly (the same view test), on the level pairs the search uses, at the grid's own
// first point (scale 1, no rotation: places on whole pixels, the edge cases) and off it, a row
// longer than one chunk of lanes, in a frame with clipped pixels and in one without.
TEST(Homography, ShiftGridSumsAreThePassAtEachShift) {
  const Intrinsics cam = odd_camera();
  const Scene sc;
  const std::vector<std::uint8_t> des8 = to_u8(test::render_plane(cam, sc.desired, sc.tex), 1.0);
  const ImageView dv{des8.data(), cam.width, cam.height, static_cast<std::size_t>(cam.width), PixelType::u8};
  const HomographyModel m = make_homography_model(cam, HomographyParams{}, dv, sc.z);
  const int top = static_cast<int>(m.levels.size()) - 1;
  ASSERT_GE(top, 2);
  const Pose start = start_from(sc.desired, disp(0.05, -0.03, 0.1, 3, -2, 15));
  const double unit[4] = {1, 0, 0, 0};
  long shifts = 0, partial = 0, none = 0, clipped = 0, tied = 0, inside = 0, windowed = 0, windowed_none = 0,
       windowed_partial = 0;
  for (double gain : {1.0, 1.8}) {
    const std::vector<std::uint8_t> cur8 = to_u8(test::render_plane(cam, start, sc.tex), gain);
    const ImageView cv{cur8.data(), cam.width, cam.height, static_cast<std::size_t>(cam.width), PixelType::u8};
    HomographyData d = make_homography_data(m);
    ASSERT_EQ(prepare_homography_frame(m, d, cv), MomentStatus::ok);
    ASSERT_EQ(d.unclipped, gain == 1.0);
    struct Grid {
      int lt, lc;
      double scale, deg;
      int wu, wv;
      int ring_u = -1, ring_v = -1;  // the widened stage's: the shifts inside not summed
      int ou = 0, ov = 0;            // a window about that shift (the widened stage's second scoring)
    };
    const Grid grids[] = {{top, top, 1.0, 0.0, 9, 7},      {top, top, 0.93, 23.0, 9, 7},
                          {top - 1, top, 1.41, -40.0, 8, 6}, {top, top - 1, 0.71, 95.0, 17, 12},
                          {top - 1, top - 1, 1.0, 10.0, 70, 3},  // 141 shifts a row: two chunks
                          {top, top, 0.93, 23.0, 9, 7, 4, 3},  // rows of three segments, the middle one's skipped
                          {top - 1, top - 1, 1.0, 10.0, 70, 6, 20, 2},
                          // windows about a shift: inside the view, over its edge, wholly out of it
                          {top - 1, top - 1, 0.93, 23.0, 2, 2, -1, -1, 9, -6},
                          {top - 1, top, 1.41, -40.0, 2, 2, -1, -1, -9, 6},
                          {top, top, 1.0, 0.0, 3, 2, -1, -1, 40, 2}};
    for (const Grid& g : grids) {
      const double a = g.scale * std::cos(g.deg * M_PI / 180), b = g.scale * std::sin(g.deg * M_PI / 180);
      const std::vector<HomographyPassSums> got =
          homography_shift_sums(m, d, g.lt, g.lc, a, b, g.wu, g.wv, g.ring_u, g.ring_v, g.ou, g.ov);
      ASSERT_EQ(got.size(), static_cast<std::size_t>(2 * g.wu + 1) * (2 * g.wv + 1));
      const Intrinsics& c = m.levels[static_cast<std::size_t>(g.lc)].camera;
      const long interior = static_cast<long>(m.levels[static_cast<std::size_t>(g.lt)].camera.width - 2) *
                            (m.levels[static_cast<std::size_t>(g.lt)].camera.height - 2);
      double grid_scale = 0;
      for (const HomographyPassSums& s : got) grid_scale = std::max(grid_scale, std::abs(s.P[3]) + std::abs(s.P[0]));
      std::size_t k = 0;
      for (int j = g.ov - g.wv; j <= g.ov + g.wv; ++j)
        for (int i = g.ou - g.wu; i <= g.ou + g.wu; ++i, ++k) {
          Eigen::Matrix3d G;
          G << a, -b, i / c.fx, b, a, j / c.fy, 0, 0, 1;
          const HomographyPassSums want = homography_pass(m, d, g.lt, g.lc, G, unit, INFINITY, INFINITY);
          const HomographyPassSums& s = got[k];
          const bool skipped = g.ring_u >= 0 && std::abs(i) <= g.ring_u && std::abs(j) <= g.ring_v;
          ASSERT_EQ(s.outliers, skipped ? 0 : 1) << "shift " << i << "," << j << ": summed once, unless inside the ring";
          if (skipped) {
            ++inside;
            continue;
          }
          const std::string what = "gain " + std::to_string(gain) + " levels " + std::to_string(g.lt) + "/" +
                                   std::to_string(g.lc) + " deg " + std::to_string(g.deg) + " shift " +
                                   std::to_string(i) + "," + std::to_string(j);
          ASSERT_EQ(s.in_view, want.in_view) << what;
          // The frame's clipping is judged on the bilinear support's 2 x 2 (its worst pixel): the
          // grid takes one support for a taught pixel at every shift, the pass the floor of each
          // shift's place. A place within rounding of a pixel's column or row (scale 1, no
          // rotation: every place) can floor to the pixel before it at one shift and not at the
          // next, and then the two read supports a pixel apart (the weight of the pixel that differs:
          // zero). Such pixels in view, clipped frames only: the counts may differ by them.
          long ties = 0;
          if (!d.unclipped) {
            const HomographyLevel& Lt = m.levels[static_cast<std::size_t>(g.lt)];
            for (int v = 1; v < Lt.camera.height - 1; ++v)
              for (int u = 1; u < Lt.camera.width - 1; ++u) {
                const double x = Lt.x[u], y = Lt.y[v];
                const double uc = c.cx + c.fx * (G(0, 0) * x + G(0, 1) * y + G(0, 2));
                const double vc = c.cy + c.fy * (G(1, 0) * x + G(1, 1) * y + G(1, 2));
                const bool in = uc >= -1e-9 && uc <= c.width - 1 + 1e-9 && vc >= -1e-9 && vc <= c.height - 1 + 1e-9;
                ties += in && (std::abs(uc - std::round(uc)) < 1e-9 || std::abs(vc - std::round(vc)) < 1e-9);
              }
          }
          ASSERT_LE(std::abs(s.count - want.count), ties) << what;
          EXPECT_EQ(s.wsum, static_cast<double>(s.count)) << what;
          if (ties > 0) {
            ++tied;
            continue;  // the sums differ by the pixels counted differently
          }
          ++shifts;
          windowed += g.ou != 0 || g.ov != 0;
          windowed_none += (g.ou != 0 || g.ov != 0) && want.in_view == 0;
          windowed_partial += (g.ou != 0 || g.ov != 0) && want.in_view > 0 && want.in_view < interior;
          none += want.in_view == 0;
          partial += want.in_view > 0 && want.in_view < interior;
          clipped += want.count < want.in_view;
          // single precision within a taught row (float lanes), added in double row by row
          // (a shift with few pixels in view: its taught sums are differences of sums along the row
          // of shifts, exact to their rounding, 1e-16 of the row's)
          double ps = 1e-12 * grid_scale, qs = 1e-12;
          for (int f = 0; f < 9; ++f) ps = std::max(ps, std::abs(want.P[f]));
          for (int f = 0; f < 4; ++f) qs = std::max(qs, std::abs(want.q[f]));
          for (int f = 0; f < 9; ++f) EXPECT_NEAR(s.P[f], want.P[f], 2e-5 * ps) << what << " P" << f;
          for (int f = 0; f < 4; ++f) EXPECT_NEAR(s.q[f], want.q[f], 2e-5 * qs) << what << " q" << f;
          EXPECT_NEAR(s.ii, want.ii, 2e-5 * want.ii + 1e-12) << what;
          EXPECT_NEAR(s.covered, want.covered, 1e-12 * (1 + want.covered)) << what;
        }
    }
  }
  // the grid's cases were there: shifts out of view, partly in view, with clipped pixels
  EXPECT_GT(none, 100);
  EXPECT_GT(partial, 1000);
  EXPECT_GT(clipped, 100);
  EXPECT_GT(shifts, 3000);
  EXPECT_LT(tied, shifts / 10);  // the clipped frame at scale 1 only
  EXPECT_EQ(inside, 2 * (9 * 7 + 41 * 5));  // the two ring grids' inner shifts, in both frames
  EXPECT_GE(windowed_none, 2 * 7 * 5);        // the window wholly out of the view, in both frames
  EXPECT_GT(windowed - windowed_none, 2 * 25);  // and the windows' shifts with pixels in view,
  EXPECT_GT(windowed_partial, 10);               // some with part of the view only
  std::printf("windows: %ld shifts, %ld out of view, %ld partly in view\n", windowed, windowed_none, windowed_partial);
  // a window with a ring is no grid the search sums
  HomographyData d = make_homography_data(m);
  const std::vector<std::uint8_t> cur8 = to_u8(test::render_plane(cam, start, sc.tex), 1.0);
  const ImageView cv{cur8.data(), cam.width, cam.height, static_cast<std::size_t>(cam.width), PixelType::u8};
  ASSERT_EQ(prepare_homography_frame(m, d, cv), MomentStatus::ok);
  EXPECT_THROW(homography_shift_sums(m, d, top, top, 1.0, 0.0, 3, 3, 1, 1, 5, 0), std::invalid_argument);
}

TEST(Homography, AlignmentAcquiresTheThesisDisplacements) {
  Scene sc;
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, sc.tex);
  const HomographyModel m = make_homography_model(sc.cam, HomographyParams{}, des.view(), sc.z);
  ASSERT_GE(m.levels.size(), 4u);
  int n = 0;
  for (int sx : {-1, 1})
    for (int sy : {-1, 1})
      for (int sz : {-1, 1})
        for (int rz : {-1, 1}) {
          const Pose start = start_from(sc.desired, disp(0.05 * sx, 0.125 * sy, 0.10 * sz, 5 * sy, 5 * sx, 25 * rz));
          const test::Rendered cur = test::render_plane(sc.cam, start, sc.tex);
          HomographyData d = make_homography_data(m);
          HomographyResult r;
          ASSERT_EQ(align_homography(m, d, cur.view(), &r), MomentStatus::ok);
          ASSERT_TRUE(r.ok) << "start " << n << " residual " << r.residual << " overlap " << r.overlap;
          EXPECT_TRUE(r.acquired);
          const Pose est = decompose_homography(r.G, sc.z), tr = truth(start, sc.desired);
          EXPECT_LT((est.t - tr.t).norm(), 2e-3) << "start " << n;
          EXPECT_LT(angle_of(est.R.transpose() * tr.R), 0.1 * kDeg) << "start " << n;
          // a second frame warm-starts and stays
          HomographyResult r2;
          align_homography(m, d, cur.view(), &r2);
          EXPECT_TRUE(r2.ok);
          EXPECT_FALSE(r2.acquired);
          EXPECT_LT((r2.G - r.G).norm(), 1e-4);
          ++n;
        }
}

TEST(Homography, AlignmentRefusesAnotherScene) {
  Scene sc;
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, sc.tex);
  const HomographyModel m = make_homography_model(sc.cam, HomographyParams{}, des.view(), sc.z);
  HomographyData d = make_homography_data(m);
  HomographyResult r;
  // a black frame: nothing of the taught image
  std::vector<double> black(des.pixels.size(), 0.0);
  ImageView v = des.view();
  v.data = reinterpret_cast<const std::uint8_t*>(black.data());
  ASSERT_EQ(align_homography(m, d, v, &r), MomentStatus::ok);
  EXPECT_FALSE(r.ok);
  EXPECT_FALSE(d.valid);
  // flat: not searched (every stage would score every candidate of its grids to refuse it)
  EXPECT_TRUE(r.acquired && r.flat);
  EXPECT_EQ(r.iterations, 0);
  // a plain grey wall, and one with a faint ramp (0.6 grey levels end to end): flat too
  std::vector<double> grey(des.pixels.size(), 0.5);
  v.data = reinterpret_cast<const std::uint8_t*>(grey.data());
  ASSERT_EQ(align_homography(m, d, v, &r), MomentStatus::ok);
  EXPECT_TRUE(r.flat && !r.ok);
  for (std::size_t i = 0; i < grey.size(); ++i) grey[i] = 0.5 + 0.6 / 255.0 * static_cast<double>(i % des.width) / des.width;
  ASSERT_EQ(align_homography(m, d, v, &r), MomentStatus::ok);
  EXPECT_TRUE(r.flat && !r.ok);
  // the taught view in a dim light (a gain of 0.3 and a bias: within max_gain) is no flat frame
  std::vector<double> dim(des.pixels.size());
  for (std::size_t i = 0; i < dim.size(); ++i) dim[i] = 0.3 * des.pixels[i] + 0.02;
  v.data = reinterpret_cast<const std::uint8_t*>(dim.data());
  d = make_homography_data(m);
  ASSERT_EQ(align_homography(m, d, v, &r), MomentStatus::ok);
  EXPECT_TRUE(r.acquired && !r.flat && r.ok) << "residual " << r.residual;
  EXPECT_NEAR(r.photo[0], 0.3, 0.01);
  // a wrong size
  std::vector<double> small(100 * 100, 0.5);
  ImageView s{reinterpret_cast<const std::uint8_t*>(small.data()), 100, 100, 100 * sizeof(double), PixelType::f64};
  EXPECT_EQ(align_homography(m, d, s, &r), MomentStatus::size_mismatch);
}

// The light of a frame changed as a cell changes it: I' = (g + gx x) I + b, x the pixel's
// normalized column (the model the alignment fits, applied to the frame's own pixels).
test::Rendered relit(test::Rendered img, const Intrinsics& cam, double g, double gx, double b) {
  for (int v = 0; v < img.height; ++v)
    for (int u = 0; u < img.width; ++u) {
      double& p = img.pixels[static_cast<std::size_t>(v) * img.width + u];
      p = (g + gx * cam.x_of_u(u)) * p + b;
    }
  return img;
}

// At the goal the light model is exact: the alignment finds the identity and the
// coefficients themselves (a gain, its gradient, a bias), in any light.
TEST(Homography, LightChangeAtTheGoalIsFittedNotTakenForMotion) {
  Scene sc;
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, sc.tex);
  const HomographyModel m = make_homography_model(sc.cam, HomographyParams{}, des.view(), sc.z);
  struct Light { double g, gx, b; };
  for (const Light l : {Light{0.6, 0, 0}, Light{1.5, 0, 0}, Light{1, 0, 30 / 255.0}, Light{1, 0, -30 / 255.0},
                        Light{0.8, 0.3, 0.05}, Light{1.25, -0.3, -0.05}}) {
    const test::Rendered cur = relit(des, sc.cam, l.g, l.gx, l.b);
    HomographyData d = make_homography_data(m);
    HomographyResult r;
    ASSERT_EQ(align_homography(m, d, cur.view(), &r), MomentStatus::ok);
    ASSERT_TRUE(r.ok) << "gain " << l.g << " residual " << r.residual << " cells " << r.cells_agreeing << "/" << r.cells_textured;
    EXPECT_TRUE(r.verified);
    EXPECT_LT((r.G - Eigen::Matrix3d::Identity()).norm(), 2e-4) << "gain " << l.g;
    // smoothing and the pyramid are linear: the coefficients survive them (c1 per
    // normalized unit, c3 on the 0-1 scale)
    EXPECT_NEAR(r.photo[0], l.g, 2e-3) << "gain " << l.g;
    EXPECT_NEAR(r.photo[1], l.gx, 2e-3);
    EXPECT_NEAR(r.photo[2], 0.0, 2e-3);
    EXPECT_NEAR(r.photo[3], l.b, 2e-3);
    EXPECT_LT(r.residual, 0.5);
  }
  // without the model (photometric 0) a gain of 0.8 is a large residual: the model is what
  // makes the difference, not a loose threshold
  HomographyParams none;
  none.photometric = 0;
  const HomographyModel m0 = make_homography_model(sc.cam, none, des.view(), sc.z);
  HomographyData d0 = make_homography_data(m0);
  HomographyResult r0;
  align_homography(m0, d0, relit(des, sc.cam, 0.8, 0, 0).view(), &r0);
  EXPECT_GT(r0.residual, 10.0);
}

// From the thesis's displacements, in a changed light: the pose as accurate as in the
// taught light.
TEST(Homography, AcquiresTheThesisDisplacementsInAnotherLight) {
  Scene sc;
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, sc.tex);
  const HomographyModel m = make_homography_model(sc.cam, HomographyParams{}, des.view(), sc.z);
  int n = 0;
  for (double g : {0.6, 1.5})
    for (int sx : {-1, 1})
      for (int rz : {-1, 1}) {
        const Pose start = start_from(sc.desired, disp(0.05 * sx, 0.125, 0.10 * rz, 5, 5 * sx, 25 * rz));
        const test::Rendered cur = relit(test::render_plane(sc.cam, start, sc.tex), sc.cam, g, 0.2 * g, 10 / 255.0);
        HomographyData d = make_homography_data(m);
        HomographyResult r;
        align_homography(m, d, cur.view(), &r);
        ASSERT_TRUE(r.ok) << "start " << n << " residual " << r.residual;
        const Pose est = decompose_homography(r.G, sc.z), tr = truth(start, sc.desired);
        EXPECT_LT((est.t - tr.t).norm(), 2e-3) << "start " << n;
        EXPECT_LT(angle_of(est.R.transpose() * tr.R), 0.1 * kDeg) << "start " << n;
        EXPECT_NEAR(r.photo[0], g, 0.05 * g) << "start " << n;
        ++n;
      }
}

// An 8-bit camera clips: with a gain of 1.5 the bright third of the view is at 255, with a
// bias of -60 the dark part at 0. The clipped pixels are left out, so the fit on the rest is
// that of the geometry: the pose as accurate as in the taught light, from the 4.5.1 starts
// (here a gain of 1.5 and a bias of -120 on this texture: 2.5 % of the view clipped or more).
TEST(Homography, ClippedPixelsDoNotBiasThePose) {
  Scene sc;
  auto to_u8 = [](const test::Rendered& img, double g, double b, std::vector<std::uint8_t>* out, long* clipped) {
    out->resize(img.pixels.size());
    *clipped = 0;
    for (std::size_t i = 0; i < img.pixels.size(); ++i) {
      const double v = std::round(255.0 * (g * img.pixels[i] + b));
      (*out)[i] = static_cast<std::uint8_t>(std::clamp(v, 0.0, 255.0));
      *clipped += v <= 0 || v >= 255;
    }
  };
  std::vector<std::uint8_t> des8, cur8;
  long clipped = 0;
  to_u8(test::render_plane(sc.cam, sc.desired, sc.tex), 1, 0, &des8, &clipped);
  const ImageView dv{des8.data(), sc.cam.width, sc.cam.height, static_cast<std::size_t>(sc.cam.width), PixelType::u8};
  const HomographyModel m = make_homography_model(sc.cam, HomographyParams{}, dv, sc.z);
  struct Light { double g, b; };
  for (const Light l : {Light{1.5, 0}, Light{1, -120 / 255.0}})
    for (int sx : {-1, 1}) {
      const Pose start = start_from(sc.desired, disp(0.05 * sx, 0.125, 0.10, 5, 5 * sx, 25));
      to_u8(test::render_plane(sc.cam, start, sc.tex), l.g, l.b, &cur8, &clipped);
      ASSERT_GT(clipped, static_cast<long>(cur8.size() / 40)) << "the light must clip for this test to mean anything";
      const ImageView cv{cur8.data(), sc.cam.width, sc.cam.height, static_cast<std::size_t>(sc.cam.width), PixelType::u8};
      HomographyData d = make_homography_data(m);
      HomographyResult r;
      align_homography(m, d, cv, &r);
      ASSERT_TRUE(r.ok) << "gain " << l.g << " bias " << l.b << " residual " << r.residual << " clipped " << clipped
                        << " overlap " << r.overlap << " cells " << r.cells_agreeing << "/" << r.cells_textured;
      const Pose est = decompose_homography(r.G, sc.z), tr = truth(start, sc.desired);
      EXPECT_LT((est.t - tr.t).norm(), 2e-3) << "gain " << l.g << " bias " << l.b;
      EXPECT_LT(angle_of(est.R.transpose() * tr.R), 0.1 * kDeg);
    }
}

// Nearer or farther than taught (a scale of 2 either way, the camera at 0.6 or 2.4 m for a
// 1.2 m goal, turned and shifted): acquired from nothing, by the search over scales. A
// camera twice nearer sees a quarter of the taught pixels, all of its view taught.
TEST(Homography, AcquiresFromHalfAndTwiceTheTaughtDepth) {
  Scene sc;
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, sc.tex);
  const HomographyModel m = make_homography_model(sc.cam, HomographyParams{}, des.view(), sc.z);
  HomographyParams fixed;
  fixed.acquisition_max_scale = 1;
  const HomographyModel m1 = make_homography_model(sc.cam, fixed, des.view(), sc.z);
  int without = 0, n = 0;
  for (double dz : {0.6, -1.2})
    for (double rz : {-20.0, 20.0}) {
      const Pose start = start_from(sc.desired, disp(0.03, -0.02, dz, 0, 0, rz));
      const test::Rendered cur = test::render_plane(sc.cam, start, sc.tex);
      HomographyData d = make_homography_data(m);
      HomographyResult r;
      align_homography(m, d, cur.view(), &r);
      ASSERT_TRUE(r.ok) << "dz " << dz << " rz " << rz << " residual " << r.residual << " overlap " << r.overlap;
      const Pose est = decompose_homography(r.G, sc.z), tr = truth(start, sc.desired);
      EXPECT_LT((est.t - tr.t).norm(), 5e-3) << "dz " << dz << " rz " << rz;
      EXPECT_LT(angle_of(est.R.transpose() * tr.R), 0.2 * kDeg) << "dz " << dz << " rz " << rz;
      HomographyData d1 = make_homography_data(m1);
      HomographyResult r1;
      align_homography(m1, d1, cur.view(), &r1);
      without += r1.ok && (decompose_homography(r1.G, sc.z).t - tr.t).norm() < 5e-3;
      ++n;
    }
  // the scale search is what does it: without it, most of these are not found
  EXPECT_LT(without, n);
}

// A camera farther than taught sees a fine texture at a scale between the pyramid's octaves: a
// frame at 0.72-0.8 of the taught size (1.5-1.67 m for the 1.2 m goal) rendered with 4 x 4
// samples a pixel (the area a real pixel integrates: the texture's finest detail averaged away),
// tracked from the truth at three depths. Each is fitted in the taught light (the gain within
// 0.1 of 1) with the view's corners within 0.1 pixel: the pair shows the taught level to the
// frame magnified (1.4-1.6), never finer than the frame sees it. Paired by rounding, with the
// taught level it sees at 0.72-0.8 (its detail read as a loss of contrast), measured before the
// rule: every frame's gain more than 0.1 from 1 (0.83 at 1.67 m), the corners up to 0.28 pixel
// off (0.03 with it).
TEST(Homography, AFrameBetweenOctavesIsFittedOnThePairThatMagnifiesTheTaughtLevel) {
  Scene sc;
  const test::Texture blobs = test::blob_texture(5);
  // detail of 2.5-3.5 taught pixels (4 mm a pixel at 1.2 m) over the blobs
  sc.tex = [blobs](double X, double Y) {
    return 0.5 * blobs(X, Y) + 0.25 + 0.12 * std::sin(2 * M_PI * X / 0.010) * std::sin(2 * M_PI * Y / 0.012) +
           0.08 * std::sin(2 * M_PI * (X + 0.6 * Y) / 0.014);
  };
  const HomographyModel m = taught_model(sc);
  double worst_gain = 0, worst_corner = 0;
  for (double dz : {-0.30, -0.38, -0.47}) {
    const Pose at = start_from(sc.desired, disp(0.02, -0.01, dz, 3, -2, 15));
    const test::Rendered cur = test::render_plane(sc.cam, at, sc.tex, 4);
    const Eigen::Matrix3d Gt = homography_of(truth(at, sc.desired), sc.z);
    HomographyData d = make_homography_data(m);
    d.G = Gt;
    d.valid = true;
    HomographyResult r;
    ASSERT_EQ(align_homography(m, d, cur.view(), &r), MomentStatus::ok);
    double corner = 0;
    for (double cx : {-0.4, 0.4})
      for (double cy : {-0.3, 0.3}) {
        const Eigen::Vector3d p = r.G * Eigen::Vector3d(cx, cy, 1), q = Gt * Eigen::Vector3d(cx, cy, 1);
        corner = std::max(corner, sc.cam.fx * (p.head<2>() / p.z() - q.head<2>() / q.z()).norm());
      }
    EXPECT_TRUE(r.ok) << "dz " << dz << " residual " << r.residual << " gain " << r.photo[0];
    EXPECT_NEAR(r.photo[0], 1.0, 0.1) << "dz " << dz << " residual " << r.residual;
    EXPECT_LT(corner, 0.1) << "dz " << dz << " gain " << r.photo[0];
    worst_gain = std::max(worst_gain, std::abs(r.photo[0] - 1));
    worst_corner = std::max(worst_corner, corner);
  }
  std::printf("[ measured ] between octaves: gain within %.3f of 1, corners within %.3f pixel\n", worst_gain, worst_corner);
}

// Half the taught view out of the frame: the camera shifted sideways by 0.5-0.56 normalized
// units (36-53 % of the taught pixels in view), past acquisition_range (0.4), and turned. The
// widened stage finds every one (the pose within 5 mm and 0.2 deg of the render's truth, as from
// half and twice the depth: from a part of the view the tilt is read coarsely); the near search
// alone misses most of them, and neither trusts a wrong fit.
TEST(Homography, AcquiresHalfTheTaughtViewBeyondTheNearRange) {
  Scene sc;
  HomographyParams near;
  near.acquisition_widen = false;
  const HomographyModel m = taught_model(sc), m0 = taught_model(sc, near);
  int n = 0, found = 0, found_near = 0;
  for (const Vector6d& dp : {disp(0.66, 0, 0, 0, 0, 15), disp(-0.66, 0, 0, 0, 0, -15), disp(0, 0.6, 0, 0, 0, -10),
                             disp(0, -0.6, 0, 0, 0, 10), disp(0.6, 0.3, 0.05, 0, 0, 10)}) {
    const Pose start = start_from(sc.desired, dp);
    const test::Rendered cur = test::render_plane(sc.cam, start, sc.tex);
    const Pose tr = truth(start, sc.desired);
    auto right = [&](const HomographyResult& r) {
      const Pose est = decompose_homography(r.G, sc.z);
      return (est.t - tr.t).norm() < 5e-3 && angle_of(est.R.transpose() * tr.R) < 0.2 * kDeg;
    };
    HomographyData d = make_homography_data(m);
    HomographyResult r;
    ASSERT_EQ(align_homography(m, d, cur.view(), &r), MomentStatus::ok);
    EXPECT_TRUE(r.ok && right(r)) << "start " << n << " ok " << r.ok << " overlap " << r.overlap << " residual "
                                  << r.residual;
    EXPECT_FALSE(r.ok && !right(r)) << "start " << n;
    EXPECT_LT(r.overlap, 0.6) << "start " << n;  // half the view, as meant
    found += r.ok && right(r);
    HomographyData d0 = make_homography_data(m0);
    HomographyResult r0;
    align_homography(m0, d0, cur.view(), &r0);
    EXPECT_FALSE(r0.ok && !right(r0)) << "start " << n << " (near search)";
    found_near += r0.ok && right(r0);
    ++n;
  }
  EXPECT_EQ(found, n);
  EXPECT_LT(found_near, n);
  std::printf("[ measured ] half-view starts found: %d of %d widened, %d by the near search alone\n", found, n, found_near);
}

// While nothing is found, the search's costly stages (the half turns, the widened shifts) run on
// the first search and then on one in kFullSearchEvery: a held camera sees the same view frame
// after frame. Counted by the Gauss-Newton iterations the searches ran (no clock): the same
// frame of another texture, searched again and again with the same data.
TEST(Homography, TheCostlyStagesRunOnOneFailedSearchInEight) {
  Scene sc;
  const HomographyModel m = taught_model(sc);
  const test::Rendered other = test::render_plane(sc.cam, sc.desired, test::blob_texture(11));
  HomographyData d = make_homography_data(m);
  std::vector<long> its;
  for (int k = 0; k < 2 * kFullSearchEvery + 1; ++k) {
    HomographyResult r;
    ASSERT_EQ(align_homography(m, d, other.view(), &r), MomentStatus::ok);
    ASSERT_FALSE(r.ok) << k;
    ASSERT_TRUE(r.acquired) << k;
    its.push_back(r.iterations);
  }
  for (int k = 0; k < static_cast<int>(its.size()); ++k) {
    if (k % kFullSearchEvery == 0)
      EXPECT_EQ(its[k], its[0]) << k;  // the whole search, the same each time
    else
      EXPECT_LT(its[k], its[0]) << k;  // the near stage and the moment candidates alone
  }
  for (int k = 2; k < kFullSearchEvery; ++k) EXPECT_EQ(its[k], its[1]) << k;
  // a fresh start (or a found view) searches whole again
  HomographyData fresh = make_homography_data(m);
  HomographyResult r;
  align_homography(m, fresh, other.view(), &r);
  EXPECT_EQ(r.iterations, its[0]);
}

// The intensity moments the moment candidates start from, against the closed form of an
// elliptical Gaussian drawn directly in normalized coordinates on black (its centroid and
// covariance are the Gaussian's own), with a bias added (the dark floor takes it off).
TEST(Homography, IntensitySpreadIsTheCentroidAndCovarianceAboveTheFloor) {
  const Intrinsics cam = test::fd_camera();
  const double mx = 0.07, my = -0.05, a = 0.010, b = 0.003, c = 0.005;  // covariance [a b; b c]
  const double det = a * c - b * b;
  for (double bias : {0.0, 0.1}) {
    std::vector<double> img(static_cast<std::size_t>(cam.width) * cam.height);
    for (int v = 0; v < cam.height; ++v)
      for (int u = 0; u < cam.width; ++u) {
        const double dx = cam.x_of_u(u) - mx, dy = cam.y_of_v(v) - my;
        const double q = (c * dx * dx - 2 * b * dx * dy + a * dy * dy) / det;
        img[static_cast<std::size_t>(v) * cam.width + u] = bias + 0.8 * std::exp(-0.5 * q);
      }
    const IntensitySpread s = intensity_spread(img.data(), cam, 0.0);
    ASSERT_TRUE(s.ok) << bias;
    EXPECT_NEAR(s.xg, mx, 2e-4) << bias;
    EXPECT_NEAR(s.yg, my, 2e-4) << bias;
    EXPECT_NEAR(s.sxx, a, 0.03 * a) << bias;
    EXPECT_NEAR(s.sxy, b, 0.03 * a) << bias;
    EXPECT_NEAR(s.syy, c, 0.03 * a) << bias;
    // the mass: 0.8 * 2 pi sqrt(det), in normalized units
    EXPECT_NEAR(s.mass, 0.8 * 2 * M_PI * std::sqrt(det), 0.03 * s.mass) << bias;
  }
  // a black image, and a uniform one, have no spread to match
  std::vector<double> flat(static_cast<std::size_t>(cam.width) * cam.height, 0.0);
  EXPECT_FALSE(intensity_spread(flat.data(), cam, 0.0).ok);
  std::fill(flat.begin(), flat.end(), 0.5);
  EXPECT_FALSE(intensity_spread(flat.data(), cam, 0.0).ok);
}

// The thesis's 3.4.1 task: a 0.6 m target on black seen from 1.2 m, the camera displaced by
// [1, 1, 1] m and [25, 10, 55] deg in the sign combinations that keep the target wholly in
// view: it is seen at about 0.4 of its taught size, turned 55 deg and tilted, past the grid's
// scales (0.5-2) and shifts. Found with the moment candidates, judged in the image (the
// target's corners within a pixel), and no wrong fit trusted with them or without.
TEST(Homography, AcquiresAWholeTargetOnBlackFromAfarByItsMoments) {
  Scene sc;
  const test::Texture inner = test::blob_texture(3);
  sc.tex = [inner](double X, double Y) { return std::abs(X) < 0.3 && std::abs(Y) < 0.3 ? inner(X, Y) : 0.0; };
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, sc.tex, 2);
  const HomographyModel m = make_homography_model(sc.cam, HomographyParams{}, des.view(), sc.z);
  HomographyParams none;
  none.acquisition_moment_starts = 0;
  const HomographyModel m0 = make_homography_model(sc.cam, none, des.view(), sc.z);
  int n = 0, found = 0, found_without = 0;
  for (int code = 0; code < 64; ++code) {
    const double s[6] = {code & 1 ? -1.0 : 1.0, code & 2 ? -1.0 : 1.0, code & 4 ? -1.0 : 1.0,
                         code & 8 ? -1.0 : 1.0, code & 16 ? -1.0 : 1.0, code & 32 ? -1.0 : 1.0};
    const Pose start = start_from(sc.desired, disp(s[0], s[1], s[2], 25 * s[3], 10 * s[4], 55 * s[5]));
    bool in_view = true;
    for (double cx : {-0.3, 0.3})
      for (double cy : {-0.3, 0.3}) {
        const Eigen::Vector3d p = start * Eigen::Vector3d(cx, cy, 0);
        const double u = sc.cam.u_of_x(p.x() / p.z()), v = sc.cam.v_of_y(p.y() / p.z());
        in_view = in_view && p.z() > 0 && u > 0 && u < sc.cam.width - 1 && v > 0 && v < sc.cam.height - 1;
      }
    if (!in_view) continue;
    ++n;
    const test::Rendered cur = test::render_plane(sc.cam, start, sc.tex, 2);
    const Pose tr = truth(start, sc.desired);
    HomographyData d = make_homography_data(m);
    HomographyResult r;
    ASSERT_EQ(align_homography(m, d, cur.view(), &r), MomentStatus::ok);
    // judged in the image: the target's corners where the fit puts them against where they are
    // (the pose from afar is a coarse reading of the fit: at 0.4 of the taught size a tilt and a
    // shift along the plane make nearly the same image, and the approach refines it)
    const Eigen::Matrix3d Gt = homography_of(tr, sc.z);
    auto corner_error = [&](const Eigen::Matrix3d& G) {
      double worst = 0;
      for (double cx : {-0.25, 0.25})
        for (double cy : {-0.25, 0.25}) {
          const Eigen::Vector3d p = G * Eigen::Vector3d(cx, cy, 1), q = Gt * Eigen::Vector3d(cx, cy, 1);
          worst = std::max(worst, sc.cam.fx * (p.head<2>() / p.z() - q.head<2>() / q.z()).norm());
        }
      return worst;
    };
    const bool near = r.ok && corner_error(r.G) < 1.0;
    EXPECT_TRUE(near) << "code " << code << " ok " << r.ok << " residual " << r.residual << " corner error (pixels) "
                      << corner_error(r.G);
    found += near;
    HomographyData d0 = make_homography_data(m0);
    HomographyResult r0;
    align_homography(m0, d0, cur.view(), &r0);
    // the grid alone finds these renders too; what neither may do is trust a wrong fit (before
    // the robust scale was the textured pixels', a fit a quarter turn off on the square outline
    // was trusted in all four, the target's own pixels left out as outliers)
    EXPECT_FALSE(r0.ok && corner_error(r0.G) >= 1.0) << "code " << code << " corner error " << corner_error(r0.G);
    found_without += r0.ok && corner_error(r0.G) < 1.0;
  }
  EXPECT_GE(n, 2);
  EXPECT_EQ(found, n);
  std::printf("[ measured ] %d of %d starts in view found with the moment candidates, %d without\n", found, n, found_without);
}

// Views that a residual alone can take for the taught one are refused by the verification:
// the taught image mirrored, half of the goal view hidden by a flat grey card, a darker
// copy with its contrast inverted (not a change of light), and another texture.
TEST(Homography, WrongViewsAreNotVerified) {
  Scene sc;
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, sc.tex);
  const HomographyModel m = make_homography_model(sc.cam, HomographyParams{}, des.view(), sc.z);
  test::Rendered mirrored = des, half = des, inverted = des;
  for (int v = 0; v < des.height; ++v)
    for (int u = 0; u < des.width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * des.width + u;
      mirrored.pixels[i] = des.pixels[static_cast<std::size_t>(v) * des.width + (des.width - 1 - u)];
      if (u < des.width / 2) half.pixels[i] = 0.5;
      inverted.pixels[i] = 1.0 - des.pixels[i];
    }
  const test::Rendered other = test::render_plane(sc.cam, sc.desired, test::blob_texture(11));
  const char* names[] = {"mirrored", "half occluded", "inverted", "another texture"};
  int k = 0;
  for (const test::Rendered* img : std::initializer_list<const test::Rendered*>{&mirrored, &half, &inverted, &other}) {
    HomographyData d = make_homography_data(m);
    HomographyResult r;
    ASSERT_EQ(align_homography(m, d, img->view(), &r), MomentStatus::ok);
    EXPECT_FALSE(r.ok) << names[k] << ": residual " << r.residual << ", cells " << r.cells_agreeing << "/"
                       << r.cells_textured << ", gain " << r.photo[0];
    EXPECT_FALSE(d.valid) << names[k];
    // and warm-started from the right alignment: still refused, not tracked into
    HomographyData w = make_homography_data(m);
    HomographyResult r0, r1;
    align_homography(m, w, des.view(), &r0);
    ASSERT_TRUE(r0.ok);
    align_homography(m, w, img->view(), &r1);
    EXPECT_FALSE(r1.ok) << names[k] << " (warm): residual " << r1.residual << ", cells " << r1.cells_agreeing << "/"
                        << r1.cells_textured;
    ++k;
  }
}

// The frame's noise, estimated from the frame alone (Immerkaer's Laplacian difference), against
// the Gaussian noise added to it (a smooth texture contributes a fraction of a grey level);
// half the view clipped white (a light too bright) does not lower the estimate of the rest.
// At the goal the noisy views match (the residual is what that noise leaves after smoothing:
// checked against the std of the smoothed noise computed here by brute force) and CONVERGED
// would be allowed; with the same noise, a changed scene does not match.
TEST(Homography, NoiseIsEstimatedAndAMatchAtTheGoalIsJudgedAgainstIt) {
  Scene sc;
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, sc.tex);
  const HomographyModel m = make_homography_model(sc.cam, HomographyParams{}, des.view(), sc.z);
  EXPECT_LT(255.0 * m.noise, 1.0);  // a clean render: the texture's own share only
  std::mt19937 rng(5);
  for (double sigma : {2.0, 5.0, 10.0})
    for (bool clip : {false, true}) {
      std::normal_distribution<double> n(0.0, sigma / 255.0);
      test::Rendered noisy = des, noise = des;
      for (std::size_t i = 0; i < noisy.pixels.size(); ++i) {
        noise.pixels[i] = n(rng);
        noisy.pixels[i] += noise.pixels[i];
      }
      // 8 bits, as a camera delivers them; clipped: the right half saturated
      if (clip)
        for (int v = 0; v < des.height; ++v)
          for (int u = des.width / 2; u < des.width; ++u) noisy.pixels[static_cast<std::size_t>(v) * des.width + u] = 1.0;
      const std::vector<std::uint8_t> q = test::quantize(noisy, PixelType::u8, des.width);
      const ImageView view{q.data(), des.width, des.height, static_cast<std::size_t>(des.width), PixelType::u8};
      HomographyData d = make_homography_data(m);
      HomographyResult r;
      ASSERT_EQ(align_homography(m, d, view, &r), MomentStatus::ok);
      ASSERT_TRUE(r.ok) << "sigma " << sigma << " clip " << clip;
      const double expect = std::sqrt(sigma * sigma + 1.0 / 12.0);  // the noise and 8-bit rounding
      EXPECT_NEAR(r.noise, expect, 0.1 * expect + 0.3) << "sigma " << sigma << " clip " << clip;
      // brute force: the std of the noise through [1 2 1] / 4 in x and y, over the interior
      double ss = 0;
      long cnt = 0;
      const int W = des.width;
      for (int v = 1; v < des.height - 1; ++v)
        for (int u = 1; u < (clip ? W / 2 - 1 : W - 1); ++u) {
          double acc = 0;
          for (int j = -1; j <= 1; ++j)
            for (int i = -1; i <= 1; ++i)
              acc += (2 - std::abs(i)) * (2 - std::abs(j)) / 16.0 * noise.pixels[static_cast<std::size_t>(v + j) * W + u + i];
          ss += acc * acc;
          ++cnt;
        }
      const double smoothed = 255.0 * std::sqrt(ss / cnt);
      EXPECT_NEAR(r.residual, smoothed, 0.25 * smoothed + 0.2) << "sigma " << sigma << " clip " << clip;
      EXPECT_NEAR(r.noise_residual, smoothed, 0.2 * smoothed + 0.2) << "sigma " << sigma << " clip " << clip;
      EXPECT_TRUE(r.matched) << "sigma " << sigma << " clip " << clip << ": residual " << r.residual << ", noise "
                             << r.noise_residual;
    }
}

// A periodic target (bricks of one shape, each its own shade, a faint texture over them):
// a view one period along the wall lines up with the taught image brick for brick. Warm
// started there from the goal, the alignment settles on the identity and may verify cell by
// cell, but it does not match (the shades differ brick by brick): CONVERGED is refused.
// Acquired afresh, whatever it finds is either unmatched or the true displacement.
// A wall of bricks 0.3 x 0.1 m in courses half a brick apart, each its own shade, with a fine
// texture over them and mortar between (period bw = 0.3 m along x)
constexpr double kBrickWidth = 0.3;
test::Texture brick_wall() {
  const double bw = kBrickWidth, bh = 0.1, mortar = 0.012;
  const test::Texture fine = test::blob_texture(7);
  return [=](double X, double Y) {
    const int row = static_cast<int>(std::floor(Y / bh));
    const double xs = X + (row % 2 ? 0.5 * bw : 0.0);
    const int col = static_cast<int>(std::floor(xs / bw));
    const double fx = xs - col * bw, fy = Y - row * bh;
    const double edge = std::min({fx, bw - fx, fy, bh - fy});
    unsigned h = static_cast<unsigned>(row * 7919 + col * 104729 + 12345);
    h = (h ^ (h >> 13)) * 0x5bd1e995u;
    const double shade = 0.3 + 0.3 * ((h >> 8) % 1000) / 1000.0;
    const double m = 1.0 / (1.0 + std::exp((edge - mortar) / 0.003));  // 1 in the mortar, smoothly
    return m * 0.85 + (1 - m) * (shade + 0.15 * (fine(X, Y) - 0.5));
  };
}

TEST(Homography, APeriodOffViewDoesNotMatch) {
  Scene sc;
  const double bw = kBrickWidth;
  const test::Texture bricks = brick_wall();
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, bricks);
  const HomographyModel m = make_homography_model(sc.cam, HomographyParams{}, des.view(), sc.z);
  // one period along x: the camera 0.3 m to the side (cMo's translation: the target moves -x)
  const Pose off = start_from(sc.desired, disp(bw, 0, 0, 0, 0, 0));
  const test::Rendered cur = test::render_plane(sc.cam, off, bricks);
  HomographyData d = make_homography_data(m);
  HomographyResult r0, r;
  align_homography(m, d, des.view(), &r0);
  ASSERT_TRUE(r0.matched) << "the goal itself: residual " << r0.residual << ", noise " << r0.noise_residual;
  align_homography(m, d, cur.view(), &r);
  const Pose est = decompose_homography(r.G, sc.z);
  EXPECT_LT(est.t.norm(), 0.02) << "tracked off by " << est.t.transpose() << ": not the period-off fit this test is about";
  EXPECT_FALSE(r.matched) << "period off: residual " << r.residual << ", noise " << r.noise_residual << ", cells "
                          << r.cells_agreeing << "/" << r.cells_textured;
  HomographyData fresh = make_homography_data(m);
  HomographyResult a;
  align_homography(m, fresh, cur.view(), &a);
  if (a.matched) {
    const Pose tr = truth(off, sc.desired), e = decompose_homography(a.G, sc.z);
    EXPECT_LT((e.t - tr.t).norm(), 5e-3) << "acquired and matched, yet off: " << e.t.transpose();
  }
}

// The taught view's self-match (homography_self_match): on a target that repeats exactly (a tile
// of the fine texture, 0.15 m square, repeated) the whole search finds the taught image again a
// whole number of tiles away, and the match is within the images' noise there: the goal is
// ambiguous (HomographyModel::ambiguous: CONVERGED never claimed). On the brick wall whose bricks
// differ in shade a place a period off verifies at most but does not match (a rest there is held
// as a goal mismatch, above), and on the dense texture nothing else is found.
TEST(Homography, TheTaughtViewIsFoundAgainOnlyWhereItRepeats) {
  Scene sc;
  const double P = 0.15;
  const test::Texture fine = test::blob_texture(7);
  const test::Texture tiles = [=](double X, double Y) {
    return fine(X - P * std::floor(X / P), Y - P * std::floor(Y / P));
  };
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, tiles);
  const HomographyModel m = make_homography_model(sc.cam, HomographyParams{}, des.view(), sc.z);
  const HomographyResult r = homography_self_match(m, des.view());
  ASSERT_TRUE(r.ok) << "the tiles' repeat not found: residual " << r.residual << ", cells " << r.cells_agreeing << "/"
                    << r.cells_textured;
  EXPECT_TRUE(homography_ambiguous(m.params, r)) << "residual " << r.residual << ", noise " << r.noise_residual;
  // where: the camera displaced in the plane by whole tiles (the estimate of a frame showing the
  // taught view itself, read as a displacement from the goal)
  const Pose e = decompose_homography(r.G, sc.z);
  const double kx = e.t.x() / P, ky = e.t.y() / P;
  EXPECT_GE(std::hypot(std::round(kx), std::round(ky)), 1.0) << e.t.transpose();
  EXPECT_LT(std::hypot(kx - std::round(kx), ky - std::round(ky)) * P, 5e-3) << "not whole tiles: " << e.t.transpose();
  EXPECT_LT(std::abs(e.t.z()), 5e-3);
  EXPECT_LT(angle_of(e.R), 0.2 * kDeg);

  for (const test::Texture& tex : {brick_wall(), sc.tex}) {
    const test::Rendered d2 = test::render_plane(sc.cam, sc.desired, tex);
    const HomographyModel m2 = make_homography_model(sc.cam, HomographyParams{}, d2.view(), sc.z);
    const HomographyResult s = homography_self_match(m2, d2.view());
    EXPECT_FALSE(homography_ambiguous(m2.params, s))
        << "found again: ok " << s.ok << ", residual " << s.residual << ", noise " << s.noise_residual;
  }
}

// At the goal with part of the view hidden by a flat card (a strip of a fifth, a quarter in a
// corner): the alignment is either refused (zero twist) or the identity: the camera is not
// sent after the card; the strip is trusted (robust weights). (A version that refitted without the disagreeing cells and judged
// texture against their median noise trusted these 11.7 mm and 13 cm off: this is its test.)
// phomo-ctl's frame path runs a tracked frame's near stage with a budget (TrackStage::near) and
// hands what it could not finish to its worker (TrackStage::rest, or from_top when the near run
// ended untrusted); the two parts together give what servo_step computes in one (whole), bit for
// bit. A view 60 % covered runs past the budget; a mirrored one is refused; a moved one is tracked
// on the frame path.
TEST(Homography, TheNearStageIsBoundedAndItsRestGivesTheWholeResult) {
  Scene sc;
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, sc.tex);
  const HomographyModel m = make_homography_model(sc.cam, HomographyParams{}, des.view(), sc.z);
  const Pose moved = start_from(sc.desired, disp(0.004, -0.003, 0.005, 0.3, -0.2, 1.0));
  const test::Rendered cur = test::render_plane(sc.cam, moved, sc.tex);
  test::Rendered covered = cur, mirrored = cur;
  for (int v = 0; v < cur.height; ++v)
    for (int u = 0; u < cur.width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * cur.width + u;
      if (u < cur.width * 3 / 5) covered.pixels[i] = 0.5;
      mirrored.pixels[i] = cur.pixels[static_cast<std::size_t>(v) * cur.width + (cur.width - 1 - u)];
    }
  int over_budget = 0, tracked_on_the_frame_path = 0;
  for (const test::Rendered* f : std::vector<const test::Rendered*>{&covered, &mirrored, &cur}) {
    HomographyData whole = make_homography_data(m), split = make_homography_data(m);
    HomographyResult rw, rn, rr;
    align_homography(m, whole, des.view(), &rw);  // both start from the taught view, aligned
    align_homography(m, split, des.view(), &rn);
    ASSERT_TRUE(rw.ok && rn.ok);
    align_homography(m, whole, f->view(), &rw);
    split.stage = TrackStage::near;
    align_homography(m, split, f->view(), &rn);
    // the frame path's cost, counted (not timed): the budget and at most what its passes cross it by
    // (the pass that crossed it, a weighted one that sums the Hessian, and the plain pass after it)
    const double pass = static_cast<double>(m.levels[0].camera.width - 2) * (m.levels[0].camera.height - 2);
    EXPECT_GT(rn.near_spent, 0.0);
    EXPECT_LE(rn.near_spent, kNearBudgetPixels + (kHessianPassCost + 1) * pass) << "near stage over its bound";
    if (split.retry) {
      EXPECT_FALSE(rn.ok);
      over_budget += split.retry_near;
      if (split.retry_near) {
        EXPECT_GE(rn.near_spent, kNearBudgetPixels);
      }
      split.stage = split.retry_near ? TrackStage::rest : TrackStage::from_top;
      ASSERT_TRUE(split.prepared);
      align_prepared_homography(m, split, &rr);
      EXPECT_LT(rn.iterations, rw.iterations) << "the frame path stopped short of the whole run";
    } else {
      rr = rn;
      tracked_on_the_frame_path += rn.ok;
    }
    EXPECT_EQ(rr.ok, rw.ok);
    EXPECT_EQ(std::memcmp(rr.G.data(), rw.G.data(), sizeof(double) * 9), 0) << rr.G << "\n" << rw.G;
    EXPECT_EQ(std::memcmp(&rr.residual, &rw.residual, sizeof(double)), 0);
    EXPECT_EQ(split.valid, whole.valid);
  }
  EXPECT_GE(over_budget, 1) << "the covered view must run past the budget for this test to mean anything";
  EXPECT_EQ(tracked_on_the_frame_path, 1);
}

TEST(Homography, PartlyOccludedGoalViewDoesNotMoveTheCamera) {
  Scene sc;
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, sc.tex);
  const HomographyModel m = make_homography_model(sc.cam, HomographyParams{}, des.view(), sc.z);
  int trusted = 0;
  for (int kind = 0; kind < 2; ++kind) {
    test::Rendered img = des;
    for (int v = 0; v < des.height; ++v)
      for (int u = 0; u < des.width; ++u) {
        const bool hidden = kind == 0 ? u >= des.width * 4 / 5 : (u >= des.width / 2 && v >= des.height / 2);
        if (hidden) img.pixels[static_cast<std::size_t>(v) * des.width + u] = 0.5;
      }
    for (bool warm : {false, true}) {
      HomographyData d = make_homography_data(m);
      HomographyResult r;
      if (warm) align_homography(m, d, des.view(), &r);
      align_homography(m, d, img.view(), &r);
      // the strip of a fifth is left out by the robust weights and its cells occluded: the
      // rest of the view is trusted, cold and warm
      if (kind == 0) {
        EXPECT_TRUE(r.ok) << "warm " << warm << " cells " << r.cells_agreeing << "/" << r.cells_textured << " occluded "
                          << r.cells_occluded;
      }
      if (!r.ok) continue;
      ++trusted;
      const Pose est = decompose_homography(r.G, sc.z);
      EXPECT_LT(est.t.norm(), 1e-3) << "kind " << kind << " warm " << warm << " cells " << r.cells_agreeing << "/"
                                    << r.cells_textured;
      EXPECT_LT(angle_of(est.R), 0.05 * kDeg) << "kind " << kind << " warm " << warm;
    }
  }
  EXPECT_GE(trusted, 2);  // refused is safe; what must not happen is a trusted fit that moves the camera
}

// Away from the goal, a flat card in front of part of the target (a strip of a fifth of the
// view, a corner quarter; grey and near black): the robust weights leave its pixels out, the
// pose is that of the rest of the view, the alignment is verified with the card's cells
// occluded, warm started (the card arrives while the camera tracks); acquired from nothing,
// the grey card is found and the near-black one either found or refused, never trusted off
// (the search's first scores are unweighted: a dark card's pull on the light can push the
// right candidate out of them). The same fit with every pixel weighing 1 is pulled
// millimetres off: the card matters for this test.
TEST(Homography, AnOccluderDoesNotBiasThePose) {
  Scene sc;
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, sc.tex);
  HomographyParams plain;
  plain.robust = 0;
  plain.verify_cells = 0;
  const HomographyModel m = make_homography_model(sc.cam, HomographyParams{}, des.view(), sc.z);
  const HomographyModel mp = make_homography_model(sc.cam, plain, des.view(), sc.z);
  for (int sx : {-1, 1}) {
    const Pose start = start_from(sc.desired, disp(0.05 * sx, 0.125, 0.10, 5, 5 * sx, 25));
    const Pose tr = truth(start, sc.desired);
    const test::Rendered clean = test::render_plane(sc.cam, start, sc.tex);
    for (int kind = 0; kind < 2; ++kind)
      for (double gray : {0.5, 0.05}) {
        test::Rendered img = clean;
        for (int v = 0; v < img.height; ++v)
          for (int u = 0; u < img.width; ++u)
            if (kind == 0 ? u >= img.width * 4 / 5 : (u >= img.width / 2 && v >= img.height / 2))
              img.pixels[static_cast<std::size_t>(v) * img.width + u] = gray;
        const std::string what = "sx " + std::to_string(sx) + " kind " + std::to_string(kind) + " gray " + std::to_string(gray);
        for (bool warm : {false, true}) {
          HomographyData d = make_homography_data(m);
          HomographyResult r;
          if (warm) {
            align_homography(m, d, clean.view(), &r);
            ASSERT_TRUE(r.ok) << what;
            EXPECT_LT(r.outliers, 0.01) << what << " (clean)";
          }
          align_homography(m, d, img.view(), &r);
          if (!warm && gray < 0.1 && !r.ok) continue;
          ASSERT_TRUE(r.ok) << what << " warm " << warm << " residual " << r.residual << " cells " << r.cells_agreeing
                            << "/" << r.cells_textured << " occluded " << r.cells_occluded << " outliers " << r.outliers
                            << " gain " << r.photo[0] << " bias " << r.photo[3] << " overlap " << r.overlap << " t err "
                            << (decompose_homography(r.G, sc.z).t - tr.t).norm();
          EXPECT_GT(r.cells_occluded, 0) << what;
          // the card's pixels are outliers (those of its texels that match its grey aside; the
          // clean view has next to none)
          EXPECT_GT(r.outliers, 0.02) << what;
          const Pose est = decompose_homography(r.G, sc.z);
          EXPECT_LT((est.t - tr.t).norm(), 5e-4) << what << " warm " << warm;
          EXPECT_LT(angle_of(est.R.transpose() * tr.R), 0.02 * kDeg) << what << " warm " << warm;
        }
        // unweighted, warm started from the truth: the card pulls the fit
        HomographyData d = make_homography_data(mp);
        d.G = homography_of(tr, sc.z);
        d.valid = true;
        HomographyResult r;
        align_homography(mp, d, img.view(), &r);
        const Pose est = decompose_homography(r.G, sc.z);
        EXPECT_GT((est.t - tr.t).norm(), 1e-3) << what << ": the card must bias an unweighted fit";
      }
  }
}

// Closed loop in pure kinematics (the camera integrated exactly): from the thesis's 4.5.1
// displacement the pose error decreases exponentially at the gain (1 - lambda dt per
// frame once no speed limit acts), the camera centre stays on the straight line to the
// goal, and the camera ends home.
TEST(Homography, ClosedLoopDecreasesExponentiallyOnAStraightLine) {
  Scene sc;
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, sc.tex);
  ServoConfig cfg = homography_config(sc, 0, false);  // no limit: the law's own decrease
  cfg.control.gain = 2.0;
  const ServoModel model = make_servo_model(sc.cam, cfg, des.view());
  ServoData data = make_servo_data(model);
  constexpr double dt = 0.04;
  Pose pose = start_from(sc.desired, disp(0.05, -0.125, 0.10, -5, 5, 25));
  const Eigen::Vector3d c0 = (sc.desired * pose.inverse()).t;  // the camera centre in the desired frame
  std::vector<double> err;
  double max_dev = 0;
  for (int k = 0; k < 120; ++k) {
    const test::Rendered img = test::render_plane(sc.cam, pose, sc.tex);
    const StepResult r = servo_step(model, data, img.view(), nullptr);
    ASSERT_EQ(r.status, StepStatus::ok) << k;
    // the pose error measured on the poses, not on the estimate
    const Pose csMc = sc.desired * pose.inverse();
    err.push_back(std::hypot(csMc.t.norm() / sc.z, angle_of(csMc.R)));
    const Eigen::Vector3d c = csMc.t;
    max_dev = std::max(max_dev, (c - c0.dot(c) / c0.squaredNorm() * c0).norm());
    pose = move_camera(pose, r.twist, dt);
  }
  // the exact decrease of the continuous law over one frame is exp(-lambda dt) = 0.923;
  // the alignment is not exact, so the ratio is checked where the error is still large
  for (int k = 1; k < 40; ++k) {
    const double ratio = err[k] / err[k - 1];
    EXPECT_NEAR(ratio, std::exp(-2.0 * dt), 0.01) << "frame " << k;
  }
  EXPECT_LT(max_dev, 0.01 * c0.norm());
  const Pose final_ = sc.desired * pose.inverse();
  EXPECT_LT(final_.t.norm(), 1e-4);
  EXPECT_LT(angle_of(final_.R), 0.01 * kDeg);
}

// A frame without the taught image (black) is refused with a zero twist; the next good
// frame is acquired afresh and the servo goes on: no dead end.
TEST(Homography, ALostFrameHoldsThenTheServoResumes) {
  Scene sc;
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, sc.tex);
  const ServoModel model = make_servo_model(sc.cam, homography_config(sc), des.view());
  ServoData data = make_servo_data(model);
  const Pose pose = start_from(sc.desired, disp(0.03, 0.02, 0.05, 2, -3, 10));
  const test::Rendered img = test::render_plane(sc.cam, pose, sc.tex);
  test::Rendered black = img;
  std::fill(black.pixels.begin(), black.pixels.end(), 0.0);
  StepResult r = servo_step(model, data, img.view(), nullptr);
  ASSERT_EQ(r.status, StepStatus::ok);
  EXPECT_TRUE(r.alignment.acquired);
  const Vector6d twist = r.twist;
  r = servo_step(model, data, black.view(), nullptr);
  EXPECT_EQ(r.status, StepStatus::not_aligned);
  EXPECT_EQ(r.twist.norm(), 0.0);
  r = servo_step(model, data, img.view(), nullptr);
  ASSERT_EQ(r.status, StepStatus::ok);
  EXPECT_TRUE(r.alignment.acquired);
  EXPECT_LT((r.twist - twist).norm(), 1e-6 * twist.norm());
}

// A 4-DOF task (the optical axis keeps its direction) drives vx vy vz wz only, and brings
// the plane's point seen at the taught image centre back to (0, 0, Z*): computed here from
// the poses, X = cMo oMc* (0, 0, Z*); in closed loop its offset decreases as
// exp(-lambda t) and the camera ends home.
TEST(Homography, FourDofTaskBringsTheTaughtCentreBack) {
  Scene sc;
  const test::Rendered des = test::render_plane(sc.cam, sc.desired, sc.tex);
  const ServoConfig cfg = homography_config(sc, 4, false);
  const ServoModel model = make_servo_model(sc.cam, cfg, des.view());
  ServoData data = make_servo_data(model);
  Pose pose = start_from(sc.desired, disp(0.06, -0.1, 0.12, 0, 0, 25));
  std::vector<double> off;
  for (int k = 0; k < 120; ++k) {
    const test::Rendered img = test::render_plane(sc.cam, pose, sc.tex);
    const StepResult r = servo_step(model, data, img.view(), nullptr);
    ASSERT_EQ(r.status, StepStatus::ok) << k;
    EXPECT_EQ(r.twist[kWx], 0.0);
    EXPECT_EQ(r.twist[kWy], 0.0);
    const Eigen::Vector3d X = pose * (sc.desired.inverse() * Eigen::Vector3d(0, 0, sc.z));
    const Eigen::Vector3d t4 = X - Eigen::Vector3d(0, 0, sc.z);
    off.push_back(t4.norm());
    if (k == 0) {  // the law's translation from the true point: gain t4 - w x X
      const Eigen::Vector3d w(0, 0, r.twist[kWz]);
      const Eigen::Vector3d v = cfg.control.gain * t4 - w.cross(X);
      EXPECT_LT((r.twist.head<3>() - v).norm(), 2e-3 * v.norm());
    }
    pose = move_camera(pose, r.twist, 0.04);
  }
  for (int k = 1; k < 40; ++k) EXPECT_NEAR(off[k] / off[k - 1], std::exp(-2.0 * 0.04), 0.01) << "frame " << k;
  const Pose final_ = sc.desired * pose.inverse();
  EXPECT_LT(final_.t.norm(), 1e-4);
  EXPECT_LT(angle_of(final_.R), 0.01 * kDeg);
}

}  // namespace
