// The test renderer's geometry: a small bright spot at a known target point must appear
// where the pinhole model puts it (pixel-centre convention, frames, homography), and the
// moments of its image must put its centroid there too.
#include <gtest/gtest.h>

#include <cmath>

#include "moments.hpp"
#include "plane_render.hpp"

using namespace phomo;

TEST(PlaneRender, SpotAppearsAtItsPinholeProjection) {
  Intrinsics cam;
  cam.width = 200;
  cam.height = 150;
  cam.fx = 210;
  cam.fy = 190;  // non-square on purpose: catches a swapped fx/fy
  cam.cx = 90.3;
  cam.cy = 80.7;
  struct Case {
    Eigen::Vector3d t, tu;
    double X, Y;
  };
  const Case cases[] = {{{0, 0, 1}, {0, 0, 0}, 0.0, 0.0},
                        {{0.05, -0.03, 0.9}, {0.1, 0.2, 0.5}, 0.07, -0.04},
                        {{-0.02, 0.04, 1.2}, {-0.15, 0.05, -1.0}, -0.1, 0.06}};
  for (const Case& c : cases) {
    const Pose cMo{rotation_from_theta_u(c.tu), c.t};
    const double s = 0.004;  // spot radius (m): a few pixels
    const test::Texture spot = [&](double X, double Y) {
      const double d2 = (X - c.X) * (X - c.X) + (Y - c.Y) * (Y - c.Y);
      return std::exp(-d2 / (2 * s * s));
    };
    const test::Rendered img = test::render_plane(cam, cMo, spot, 3);
    // Expected projection of the spot centre.
    const Eigen::Vector3d Xc = cMo * Eigen::Vector3d(c.X, c.Y, 0);
    const double u = cam.u_of_x(Xc.x() / Xc.z()), v = cam.v_of_y(Xc.y() / Xc.z());
    // Brightest pixel is the nearest pixel centre.
    int bu = 0, bv = 0;
    double best = -1;
    for (int vv = 0; vv < cam.height; ++vv)
      for (int uu = 0; uu < cam.width; ++uu)
        if (img.pixels[vv * cam.width + uu] > best) {
          best = img.pixels[vv * cam.width + uu];
          bu = uu;
          bv = vv;
        }
    EXPECT_LE(std::fabs(bu - u), 0.5 + 1e-9);
    EXPECT_LE(std::fabs(bv - v), 0.5 + 1e-9);
    // Centroid from the moments (x_g = m10/m00) is the projection to a small fraction of a
    // pixel (perspective skews a finite spot slightly).
    const MomentModel model = make_moment_model(cam, Weight{}, 1);
    MomentData d = make_moment_data(model);
    ASSERT_EQ(compute_moments(model, d, img.view()), MomentStatus::ok);
    const double ug = cam.u_of_x(d.m[1] / d.m[0]), vg = cam.v_of_y(d.m[2] / d.m[0]);
    EXPECT_NEAR(ug, u, 0.05);
    EXPECT_NEAR(vg, v, 0.05);
  }
}

TEST(PlaneRender, CameraMotionConventions) {
  // +vx moves the camera right: a fixed point moves left in the image (xdot = -vx/Z).
  // +wz rotates the camera about its optic axis: a point at x > 0 moves to y < 0 (ydot = -x wz).
  const Pose cMo{Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 1)};
  const Eigen::Vector3d Xo(0.1, 0.0, 0.0);
  Vector6d v = Vector6d::Zero();
  v[0] = 1;
  const Eigen::Vector3d a = move_camera(cMo, v, 0.01) * Xo;
  EXPECT_NEAR(a.x() / a.z(), 0.1 - 0.01, 1e-12);
  v.setZero();
  v[5] = 1;
  const Eigen::Vector3d b = move_camera(cMo, v, 0.01) * Xo;
  EXPECT_LT(b.y(), 0.0);
  EXPECT_NEAR(b.y() / b.z(), -0.1 * 0.01, 1e-6);
  // exp and inverse are consistent: moving forth and back is the identity.
  Vector6d tw;
  tw << 0.1, -0.2, 0.3, 0.4, -0.5, 0.6;
  const Pose back = move_camera(move_camera(cMo, tw, 0.7), tw, -0.7);
  EXPECT_LT((back.t - cMo.t).norm(), 1e-12);
  EXPECT_LT((back.R - cMo.R).norm(), 1e-12);
}

TEST(PlaneRender, PlaneParametersFromPose) {
  // 1/Z = A x + B y + C must hold at the intersection of any ray with the target.
  const Pose cMo{rotation_from_theta_u(Eigen::Vector3d(0.3, -0.2, 0.1)), Eigen::Vector3d(0.1, 0.2, 1.5)};
  const Plane P = plane_from_pose(cMo);
  for (double X : {-0.2, 0.0, 0.3})
    for (double Y : {-0.1, 0.25}) {
      const Eigen::Vector3d Xc = cMo * Eigen::Vector3d(X, Y, 0);
      const double x = Xc.x() / Xc.z(), y = Xc.y() / Xc.z();
      EXPECT_NEAR(P.A * x + P.B * y + P.C, 1.0 / Xc.z(), 1e-12);
    }
}
