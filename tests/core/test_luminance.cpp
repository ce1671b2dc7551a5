// The luminance baseline: the lane-accumulated H and L^T e against an independent
// per-pixel Eigen computation of L_I = -[Ix Iy] L_x, for current and desired L and
// subsampling; the GN and LM twists against a direct solve.
#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/Dense>

#include "luminance.hpp"
#include "plane_render.hpp"

using namespace phomo;

namespace {
struct Scene {
  Intrinsics cam = intrinsics_from_fovy(97, 71, 50.0);  // odd sizes
  test::Rendered desired, current;
  std::vector<std::uint8_t> q;
  Scene() {
    desired = test::render_plane(cam, Pose{Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 1.0)}, test::blob_texture());
    current = test::render_plane(
        cam, Pose{rotation_from_theta_u(Eigen::Vector3d(0.02, -0.01, 0.05)), Eigen::Vector3d(0.01, 0.02, 1.05)},
        test::blob_texture());
    q = test::quantize(current, PixelType::u8, cam.width + 5);
  }
  ImageView current_u8() const { return ImageView{q.data(), cam.width, cam.height, static_cast<std::size_t>(cam.width + 5), PixelType::u8}; }
};
}  // namespace

TEST(Luminance, TermsEqualThePerPixelReference) {
  const Scene sc;
  const Plane plane{0.05, -0.03, 1.0 / 1.05};
  for (bool desired_L : {false, true})
    for (int step : {1, 2, 3}) {
      LuminanceParams p;
      p.desired_L = desired_L;
      p.step = step;
      const LuminanceModel m = make_luminance_model(sc.cam, p, sc.desired.view(), Plane::parallel(1.0));
      LuminanceData d = make_luminance_data(m);
      for (const ImageView& img : {sc.current.view(), sc.current_u8()}) {
        LuminanceResult fast, ref;
        ASSERT_EQ(luminance_terms(m, d, img, plane, &fast), MomentStatus::ok);
        luminance_terms_reference(m, img, plane, &ref);
        EXPECT_LT((fast.H - ref.H).norm(), 1e-11 * ref.H.norm()) << desired_L << " " << step;
        EXPECT_LT((fast.gradient - ref.gradient).norm(), 1e-11 * ref.gradient.norm()) << desired_L << " " << step;
        EXPECT_NEAR(fast.ssd, ref.ssd, 1e-9 * ref.ssd);
        EXPECT_GT(ref.ssd, 0.0);
      }
    }
}

TEST(Luminance, TwistsSolveTheNormalEquations) {
  const Scene sc;
  for (LuminanceLaw law : {LuminanceLaw::gauss_newton, LuminanceLaw::levenberg_marquardt}) {
    LuminanceParams p;
    p.law = law;
    p.mu = 0.1;
    const LuminanceModel m = make_luminance_model(sc.cam, p, sc.desired.view(), Plane::parallel(1.0));
    LuminanceData d = make_luminance_data(m);
    LuminanceResult r;
    ASSERT_EQ(luminance_terms(m, d, sc.current.view(), Plane::parallel(1.0), &r), MomentStatus::ok);
    Matrix6d A = r.H;
    if (law == LuminanceLaw::levenberg_marquardt) A += 0.1 * Matrix6d(r.H.diagonal().asDiagonal());
    double cond = 0;
    const auto v = luminance_twist(m, r, 2.0, {0, 1, 2, 3, 4, 5}, 6, &cond);
    const Eigen::Matrix<double, 6, 1> expect = -2.0 * A.ldlt().solve(r.gradient);
    EXPECT_LT((v - expect).norm(), 1e-9 * expect.norm());
    EXPECT_GT(cond, 1.0);
    // 4 DOF (vx, vy, vz, wz): the 4 x 4 system of those rows and columns, wx = wy = 0. The
    // expected solution from a 6 x 6 LDLT with the block padded by the identity, and the
    // condition number from plain cyclic Jacobi rotations on the symmetric 4 x 4 (fixed
    // 4 x 4 Eigen decompositions trip a false GCC 12 warning in their AVX-512 code).
    const int idx[4] = {0, 1, 2, 5};
    Matrix6d A6 = Matrix6d::Identity();
    Eigen::Matrix<double, 6, 1> g6 = Eigen::Matrix<double, 6, 1>::Zero();
    double S[4][4];
    for (int i = 0; i < 4; ++i) {
      g6[i] = r.gradient[idx[i]];
      for (int j = 0; j < 4; ++j) A6(i, j) = S[i][j] = A(idx[i], idx[j]);
    }
    const Eigen::Matrix<double, 6, 1> x6 = -2.0 * A6.ldlt().solve(g6);
    double cond4 = 0;
    const auto v4 = luminance_twist(m, r, 2.0, {0, 1, 2, 5, -1, -1}, 4, &cond4);
    EXPECT_EQ(v4[3], 0.0);
    EXPECT_EQ(v4[4], 0.0);
    for (int i = 0; i < 4; ++i) EXPECT_NEAR(v4[idx[i]], x6[i], 1e-9 * x6.norm()) << i;
    for (int sweep = 0; sweep < 50; ++sweep)
      for (int p = 0; p < 4; ++p)
        for (int q = p + 1; q < 4; ++q) {
          if (std::abs(S[p][q]) < 1e-300) continue;
          const double th = 0.5 * std::atan2(2 * S[p][q], S[q][q] - S[p][p]);
          const double c = std::cos(th), sn = std::sin(th);
          for (int k = 0; k < 4; ++k) {  // S <- S J, then J^T S
            const double a = S[k][p], b = S[k][q];
            S[k][p] = c * a - sn * b;
            S[k][q] = sn * a + c * b;
          }
          for (int k = 0; k < 4; ++k) {
            const double a = S[p][k], b = S[q][k];
            S[p][k] = c * a - sn * b;
            S[q][k] = sn * a + c * b;
          }
        }
    double lo = INFINITY, hi = 0;
    for (int i = 0; i < 4; ++i) {
      lo = std::min(lo, std::abs(S[i][i]));
      hi = std::max(hi, std::abs(S[i][i]));
    }
    EXPECT_NEAR(cond4, hi / lo, 1e-6 * cond4);
  }
}

TEST(Luminance, RejectsMismatchedImages) {
  const Scene sc;
  const LuminanceModel m = make_luminance_model(sc.cam, LuminanceParams{}, sc.desired.view(), Plane::parallel(1.0));
  LuminanceData d = make_luminance_data(m);
  LuminanceResult r;
  std::vector<std::uint8_t> small(10 * 10);
  EXPECT_EQ(luminance_terms(m, d, ImageView{small.data(), 10, 10, 10, PixelType::u8}, Plane{}, &r),
            MomentStatus::size_mismatch);
  EXPECT_THROW(make_luminance_model(sc.cam, LuminanceParams{}, ImageView{small.data(), 10, 10, 10, PixelType::u8}, Plane{}),
               std::invalid_argument);
}

// A pyramid level: the block average against a loop of its own, the coarse camera's pixel
// centres against a direct rendering at the coarse resolution (a half-pixel error in the
// principal point shows as a larger difference than the exact one), and the lane-
// accumulated terms at the level against the per-pixel reference.
TEST(Luminance, PyramidLevelAveragesBlocksAtTheRightCentres) {
  const Scene sc;
  for (int k : {2, 3, 4}) {
    LuminanceParams p;
    p.scale = k;
    const LuminanceModel m = make_luminance_model(sc.cam, p, sc.desired.view(), Plane::parallel(1.0));
    ASSERT_EQ(m.camera.width, sc.cam.width / k);
    ASSERT_EQ(m.camera.height, sc.cam.height / k);
    LuminanceData d = make_luminance_data(m);
    LuminanceResult fast, ref;
    const Plane plane{0.05, -0.03, 1.0 / 1.05};
    ASSERT_EQ(luminance_terms(m, d, sc.current_u8(), plane, &fast), MomentStatus::ok);
    luminance_terms_reference(m, sc.current_u8(), plane, &ref);
    EXPECT_LT((fast.H - ref.H).norm(), 1e-11 * ref.H.norm()) << k;
    EXPECT_LT((fast.gradient - ref.gradient).norm(), 1e-11 * ref.gradient.norm()) << k;
    // the block average, by hand
    const ImageView u8 = sc.current_u8();
    double worst = 0;
    for (int v = 0; v < m.camera.height; ++v)
      for (int u = 0; u < m.camera.width; ++u) {
        double acc = 0;
        for (int j = 0; j < k; ++j)
          for (int i = 0; i < k; ++i) acc += u8.data[(k * v + j) * u8.stride + k * u + i];
        worst = std::max(worst, std::fabs(acc / (k * k * 255.0) - d.current[v * m.camera.width + u]));
      }
    EXPECT_LT(worst, 1e-12) << k;
    // the coarse camera sees what the blocks average: render the desired pose directly at
    // the coarse intrinsics, and with the principal point half a coarse pixel off
    const Pose at{Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 1.0)};
    auto diff = [&](const Intrinsics& c) {
      const test::Rendered r = test::render_plane(c, at, test::blob_texture());
      double s = 0;
      for (int i = 0; i < c.width * c.height; ++i) s += std::fabs(r.pixels[i] - m.desired[i]);
      return s / (c.width * c.height);
    };
    Intrinsics off = m.camera;
    off.cx += 0.5;
    const double exact = diff(m.camera), shifted = diff(off);
    std::printf("[ level ] k %d: mean |block average - coarse render| %.2e, principal point +0.5 px: %.2e\n", k, exact,
                shifted);
    EXPECT_LT(exact, 0.5 * shifted) << k;
  }
}
