// The plant's one MuJoCo model/data pair, built from a Scene: the textured target (unlit,
// non-specular, emission 1), an optional black floor around it, and the camera on a
// mocap body. Frames:
//   world w: MuJoCo's (z up); the target plane is z_w = 0, centred at the origin;
//   target o: R_wo = diag(1, -1, -1), so texture columns run along +x_o, rows along +y_o,
//            and the camera looks at it along +z_o (ViSP's convention for cMo);
//   camera c (vision: x right, y down, z forward) and MuJoCo's camera m (looks along -z,
//            y up): R_mc = diag(1, -1, -1).
// Rendering is offscreen through OSMesa (llvmpipe): gray 8-bit, rows top-down.
#pragma once

#include <memory>
#include <mujoco/mujoco.h>
#include <opencv2/core.hpp>
#include <string>

#include "camera.hpp"
#include "pose.hpp"
#include "arm.hpp"
#include "scene.hpp"

namespace phomo::sim {

// The MJCF text of the scene (the target texture is the VFS file "target.png").
std::string scene_mjcf(const Scene& scene);

class World {
 public:
  explicit World(const Scene& scene);  // throws std::runtime_error on any failure
  ~World();
  World(const World&) = delete;
  World& operator=(const World&) = delete;

  const Scene& scene() const { return scene_; }
  // The intrinsics the renderer really uses (fovy, square pixels, centred principal point).
  const Intrinsics& intrinsics() const { return intrinsics_; }

  // The camera pose relative to the target (cMo) and the camera's world pose; with a
  // moving target the two differ in time.
  void set_camera(const Pose& cMo);
  Pose camera() const;
  // Moves the camera with a camera-frame twist for dt (T <- T exp(v dt)), within the
  // scene's speed limits: a twist beyond them is scaled down whole, a non-finite one is
  // not applied, and a move that would make the pose non-finite is refused. Returns the
  // twist applied.
  Vector6d move_camera(const Vector6d& twist, double dt);
  long limited_twists() const { return limited_; }
  long refused_twists() const { return refused_; }
  // The faults of the renders from now on (a study teaches in one light and servoes in
  // another). The occluder's geometry is the scene's: an occluder of size 0 here is parked
  // out of view; one of another size than the scene's is refused (std::invalid_argument).
  void set_faults(const FaultSpec& f);
  // Scene time: places the faults that move (occluder, target) at time t (s).
  void set_time(double t);
  double time() const { return time_; }
  // Renders the current camera pose into `gray` (height x width, CV_8U, allocated once).
  // frame: the index the deterministic fault noise is seeded with.
  void render(cv::Mat& gray, long frame = 0);

 // The arm's driver (arm plant) and the MuJoCo pair, for tests and tools.
  const ArmDriver& arm_driver() const { return driver_; }
  mjData* data() { return d_; }
  const mjModel* model() const { return m_; }

 private:
  struct Gl;
  void update_camera();
  void solve_arm_ik(const Pose& wMc_goal);

  Scene scene_;
  Intrinsics intrinsics_;
  Pose wMc_, wMo_;
  double time_ = 0;
  mjModel* m_ = nullptr;
  mjData* d_ = nullptr;
  std::unique_ptr<Gl> gl_;
  cv::Mat rgb_;
  cv::Mat lens_x_, lens_y_, pinhole_;  // scene.distortion: where each sensor pixel looks in the pinhole render
  int cam_id_ = -1, mocap_ = -1, target_mocap_ = -1, occluder_mocap_ = -1;
  double occluder_size_ = 0;  // the occluder geom's size (m), 0: none
  bool arm_ = false;
  long limited_ = 0, refused_ = 0;
  ArmDriver driver_;
};

}  // namespace phomo::sim
