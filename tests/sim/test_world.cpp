// The plant's renderer: geometry against the pinhole model through the exported
// intrinsics, motion conventions against L_x, determinism, and scene-file errors.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "interaction.hpp"
#include "scene.hpp"
#include "textures.hpp"
#include "controller.hpp"
#include "world.hpp"

using namespace phomo;
using namespace phomo::sim;

namespace {

// The default scene at 160 x 120: quick to render, enough for image-level checks.
Scene small_scene() {
  Scene s = default_scene();
  s.width = 160;
  s.height = 120;
  return s;
}

Scene marks_scene() {
  Scene s = default_scene();
  s.target.generator = "marks";
  s.target.width = 1.0;
  s.target.height = 0.75;
  s.target.pixels = 2000;
  s.target.black_surround = true;
  return s;
}

// Intensity-weighted centroids of the bright blobs, in pixels.
std::vector<cv::Point2d> blob_centroids(const cv::Mat& gray) {
  cv::Mat mask, labels, stats, centroids;
  cv::threshold(gray, mask, 20, 255, cv::THRESH_BINARY);
  const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8);
  std::vector<cv::Point2d> out;
  for (int k = 1; k < n; ++k) {
    const cv::Rect r(stats.at<int>(k, cv::CC_STAT_LEFT), stats.at<int>(k, cv::CC_STAT_TOP),
                     stats.at<int>(k, cv::CC_STAT_WIDTH), stats.at<int>(k, cv::CC_STAT_HEIGHT));
    if (r.x == 0 || r.y == 0 || r.x + r.width >= gray.cols || r.y + r.height >= gray.rows) continue;  // cut by the border
    double s = 0, su = 0, sv = 0;
    for (int v = r.y; v < r.y + r.height; ++v)
      for (int u = r.x; u < r.x + r.width; ++u)
        if (labels.at<int>(v, u) == k) {
          const double w = gray.at<unsigned char>(v, u);
          s += w;
          su += w * u;
          sv += w * v;
        }
    out.emplace_back(su / s, sv / s);
  }
  return out;
}

cv::Point2d project(const Intrinsics& k, const Pose& cMo, const cv::Point2d& p) {
  const Eigen::Vector3d X = cMo * Eigen::Vector3d(p.x, p.y, 0);
  return {k.u_of_x(X.x() / X.z()), k.v_of_y(X.y() / X.z())};
}

double nearest(const std::vector<cv::Point2d>& found, const cv::Point2d& p, cv::Point2d* at = nullptr) {
  double best = 1e300;
  for (const auto& f : found) {
    const double d = std::hypot(f.x - p.x, f.y - p.y);
    if (d < best) {
      best = d;
      if (at) *at = f;
    }
  }
  return best;
}

}  // namespace

TEST(World, MarksAppearWhereThePinholeModelPutsThem) {
  const Scene s = marks_scene();
  World world(s);
  const Intrinsics& k = world.intrinsics();
  EXPECT_DOUBLE_EQ(k.cx, 319.5);
  EXPECT_DOUBLE_EQ(k.cy, 239.5);
  EXPECT_NEAR(k.fy, 240.0 / std::tan(22.5 * M_PI / 180), 1e-9);
  const Pose poses[] = {
      Pose{Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 1.0)},
      Pose{rotation_from_theta_u(Eigen::Vector3d(0, 0, 0.4)), Eigen::Vector3d(0.03, -0.02, 0.9)},
      Pose{rotation_from_theta_u(Eigen::Vector3d(0.25, -0.2, 0.3)), Eigen::Vector3d(0.02, -0.03, 1.1)},
  };
  cv::Mat gray;
  for (const Pose& cMo : poses) {
    world.set_camera(cMo);
    world.render(gray);
    const auto found = blob_centroids(gray);
    int checked = 0;
    double worst = 0;
    for (const cv::Point2d& m : mark_positions(s.target)) {
      const cv::Point2d p = project(k, cMo, m);
      if (p.x < 15 || p.y < 15 || p.x > s.width - 16 || p.y > s.height - 16) continue;
      const double d = nearest(found, p);
      worst = std::max(worst, d);
      EXPECT_LT(d, 0.5) << "mark at (" << m.x << ", " << m.y << ") projected to (" << p.x << ", " << p.y << ")";
      ++checked;
    }
    EXPECT_GE(checked, 10);
    std::printf("[ geometry ] %d marks, worst distance to the pinhole projection %.3f px\n", checked, worst);
  }
}

TEST(World, SmallTwistsMoveTheImageAsLxSays) {
  const Scene s = marks_scene();
  World world(s);
  const Intrinsics& k = world.intrinsics();
  const Pose cMo{rotation_from_theta_u(Eigen::Vector3d(0, 0, 0.1)), Eigen::Vector3d(0.01, 0.02, 1.0)};
  cv::Mat g0, g1;
  world.set_camera(cMo);
  world.render(g0);
  const auto before = blob_centroids(g0);
  const double h = 0.01;  // m or rad over dt = 1
  for (int dof = 0; dof < 6; ++dof) {
    Vector6d v = Vector6d::Zero();
    v[dof] = h;
    world.set_camera(move_camera(cMo, v, 1.0));
    world.render(g1);
    const auto after = blob_centroids(g1);
    double err = 0, scale = 0;
    int n = 0;
    for (const cv::Point2d& m : mark_positions(s.target)) {
      const cv::Point2d p = project(k, cMo, m);
      if (p.x < 30 || p.y < 30 || p.x > s.width - 31 || p.y > s.height - 31) continue;
      cv::Point2d b, a;
      if (nearest(before, p, &b) > 1.0) continue;
      const Eigen::Vector3d X = cMo * Eigen::Vector3d(m.x, m.y, 0);
      const double x = X.x() / X.z(), y = X.y() / X.z(), iz = 1.0 / X.z();
      // predicted image motion from L_x (thesis 1.50), in pixels
      const double Lx[6] = {-iz, 0, x * iz, x * y, -(1 + x * x), y};
      const double Ly[6] = {0, -iz, y * iz, 1 + y * y, -x * y, -x};
      const cv::Point2d pred(k.fx * Lx[dof] * h, k.fy * Ly[dof] * h);
      if (nearest(after, b + pred, &a) > 3.0) {
        ADD_FAILURE() << kDofNames[dof] << ": no mark near the predicted position";
        continue;
      }
      const cv::Point2d meas = a - b;
      err += std::hypot(meas.x - pred.x, meas.y - pred.y);
      scale += std::hypot(pred.x, pred.y);
      EXPECT_GT(meas.x * pred.x + meas.y * pred.y, 0.0) << kDofNames[dof] << ": flow in the wrong direction";
      ++n;
    }
    ASSERT_GT(n, 5) << kDofNames[dof];
    // first-order prediction of a finite step: agreement within 10% of the motion
    EXPECT_LT(err / scale, 0.1) << kDofNames[dof];
    std::printf("[ flow ] %s: %d marks, mean predicted motion %.2f px, relative error %.3f\n", kDofNames[dof], n,
                scale / n, err / scale);
  }
}

TEST(World, RenderingIsDeterministic) {
  Scene s = small_scene();
  s.faults.noise_sigma = 3.0;
  World a(s), b(s);
  cv::Mat ga, gb, gc;
  a.render(ga, 5);
  b.render(gb, 5);
  EXPECT_EQ(cv::norm(ga, gb, cv::NORM_INF), 0.0);
  a.render(gc, 6);  // another frame: other noise
  EXPECT_GT(cv::norm(ga, gc, cv::NORM_INF), 0.0);
}

TEST(World, GainBiasAndNoiseFaults) {
  Scene s = small_scene();
  World clean(s);
  s.faults.gain = 0.5;
  s.faults.bias = 10;
  World dim(s);
  cv::Mat g0, g1;
  clean.render(g0);
  dim.render(g1);
  cv::Mat expect;
  g0.convertTo(expect, CV_8U, 0.5, 10.0);
  EXPECT_LE(cv::norm(g1, expect, cv::NORM_INF), 1.0);
}

TEST(Scene, ErrorsNameTheKey) {
  auto error_of = [](const std::string& yaml) {
    try {
      parse_scene(yaml, "s.yml", "");
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(error_of("camera: {widht: 640}").find("camera.widht: unknown key"), std::string::npos);
  EXPECT_NE(error_of("camera: {width: many}").find("camera.width: wrong type"), std::string::npos);
  EXPECT_NE(error_of("camera: {fovy: 200}").find("camera.fovy"), std::string::npos);
  EXPECT_NE(error_of("target: {image: /nonexistent.png}").find("target.image: cannot read"), std::string::npos);
  EXPECT_NE(error_of("poses: {start: [1, 2]}").find("poses.start"), std::string::npos);
  EXPECT_NE(error_of("plant: {type: scara}").find("plant.type"), std::string::npos);
  EXPECT_NE(error_of("camera: [1, 2").find("not valid YAML"), std::string::npos);
  EXPECT_NE(error_of("lights: on").find("lights: unknown key"), std::string::npos);
  EXPECT_EQ(error_of(default_scene_yaml()), "");
}

TEST(World, MovingTargetKeepsGroundTruthAndImageConsistent) {
  Scene s = marks_scene();
  s.faults.target_velocity = {0.05, -0.03, 0.2};
  s.faults.motion_start = 0.5;
  World world(s);
  const Pose cMo0{Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 1.0)};
  world.set_camera(cMo0);
  world.set_time(1.5);  // one second of motion, the camera still
  const Pose cMo = world.camera();
  // ground truth: the target moved by (0.05, -0.03) m and turned 0.2 rad in its plane
  EXPECT_NEAR((cMo.t - Eigen::Vector3d(0.05, -0.03, 1.0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(theta_u_from_rotation(cMo.R).z(), 0.2, 1e-12);
  cv::Mat gray;
  world.render(gray);
  const auto found = blob_centroids(gray);
  int n = 0;
  for (const cv::Point2d& m : mark_positions(s.target)) {
    const cv::Point2d p = project(world.intrinsics(), cMo, m);
    if (p.x < 15 || p.y < 15 || p.x > s.width - 16 || p.y > s.height - 16) continue;
    EXPECT_LT(nearest(found, p), 0.5);
    ++n;
  }
  EXPECT_GE(n, 10);
}

TEST(World, OccluderSlidesIntoView) {
  Scene s = small_scene();
  s.target.black_surround = true;
  s.faults.occluder_size = 0.3;
  s.faults.occluder_speed = 0.5;
  s.faults.occluder_start = 1.0;
  s.faults.occluder_gray = 0.4;
  s.faults.occluder_x0 = 1.5;
  World world(s);
  const Pose cMo{Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 1.0)};
  world.set_camera(cMo);
  cv::Mat before, after;
  world.set_time(1.0);  // still at x0 = 1.5 m: out of view
  world.render(before);
  world.set_time(4.0);  // 1.5 s at 0.5 m/s: centred on the optical axis
  world.render(after);
  const int gray = static_cast<int>(std::lround(0.4 * 255));
  EXPECT_NEAR(after.at<unsigned char>(60, 80), gray, 1);
  EXPECT_NE(before.at<unsigned char>(60, 80), after.at<unsigned char>(60, 80));
  // its edge: 0.15 m from the centre at 1 m: ~ 0.15 fx pixels
  const int edge = static_cast<int>(80 + 0.15 * world.intrinsics().fx);
  EXPECT_NEAR(after.at<unsigned char>(60, edge - 3), gray, 1);
  EXPECT_NE(after.at<unsigned char>(60, edge + 3), gray);
}

TEST(World, SameTwistsGiveByteIdenticalImages) {
  Scene s = small_scene();
  s.faults.noise_sigma = 2.0;
  World a(s), b(s);
  Vector6d v;
  v << 0.02, -0.01, 0.03, 0.05, -0.02, 0.1;
  cv::Mat ga, gb;
  for (int k = 0; k < 10; ++k) {
    a.move_camera(v * (k % 3), 0.04);
    b.move_camera(v * (k % 3), 0.04);
    a.set_time(0.04 * (k + 1));
    b.set_time(0.04 * (k + 1));
    a.render(ga, k);
    b.render(gb, k);
    ASSERT_EQ(cv::norm(ga, gb, cv::NORM_INF), 0.0) << "frame " << k;
  }
}

// MuJoCo draws a plane as a grid of quads, one per cell of its third size: at the 0.01 m it
// had, a 3.5 m target was 122,500 quads a frame and a render cost 5.9-6.2 ms instead of
// 1.1-1.3 (320 x 240), every study 2.5 times longer. Each plane is one cell, and the image of
// a plane is the same whatever its grid: the marks land where the pinhole model puts them
// (above) with one cell as with many.
TEST(World, EveryPlaneIsDrawnAsOneGridCell) {
  for (bool surround : {false, true}) {
    Scene s = marks_scene();
    s.target.black_surround = surround;
    World w(s);
    const mjModel* m = w.model();
    int planes = 0;
    for (int g = 0; g < m->ngeom; ++g) {
      if (m->geom_type[g] != mjGEOM_PLANE) continue;
      ++planes;
      const double* size = m->geom_size + 3 * g;
      EXPECT_GE(size[2], 2 * std::max(size[0], size[1])) << "plane geom " << g << ": grid spacing " << size[2];
    }
    EXPECT_EQ(planes, surround ? 2 : 1);
  }
}

TEST(World, NaturalTexturesLoad) {
  for (const char* name : {"gravel", "grass", "brick", "astronaut"}) {
    Scene s = small_scene();
    s.target.generator = name;
    World w(s);
    cv::Mat g;
    w.render(g);
    cv::Scalar mean, sd;
    cv::meanStdDev(g, mean, sd);
    EXPECT_GT(sd[0], 15.0) << name;  // dense detail, not a flat fill
    EXPECT_GT(mean[0], 40.0) << name;
  }
}

// The controller's exposure and structure checks pass every texture the project renders
// (the noise check must not refuse a real view, however fine its detail), at the sizes
// the studies and the demo use; additive noise of sigma 10 too.
TEST(World, EveryTexturePassesTheControllersImageChecks) {
  for (const char* name : {"texture", "blocks", "marks", "gravel", "grass", "brick", "astronaut", "coffee", "rocket"})
    for (int width : {160, 640}) {
      Scene s = small_scene();
      s.target.generator = name;
      s.width = width;
      s.height = width * 3 / 4;
      s.faults.noise_sigma = width == 640 ? 10.0 : 0.0;
      World w(s);
      cv::Mat g;
      w.render(g);
      const phomo::ImageView v{g.data, g.cols, g.rows, g.step[0], phomo::PixelType::u8};
      EXPECT_EQ(phomo::exposure_fault(v), 0) << name << " " << width;
    }
}
