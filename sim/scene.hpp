// Plant scenes: what the simulator renders and how the camera moves. Read from YAML with
// yaml-cpp; every key is checked (unknown keys, wrong types and out-of-range values are
// errors naming the key). An embedded default scene runs the demo with no file, and a
// file only states what differs from it.
#pragma once

#include <array>
#include <string>
#include <vector>

namespace phomo::sim {

struct TargetSpec {
  std::string image;              // PNG path (relative to the scene file), or empty
  std::string generator = "texture";  // when no image: texture | blocks | marks (generated),
                                      // gravel | grass | brick | astronaut (natural photographs)
  unsigned seed = 1;              // for the generators
  double width = 2.0, height = 1.5;   // metres, along the target's x (columns) and y (rows)
  int pixels = 2048;              // generated texture width in pixels
  bool black_surround = true;     // a black floor around the target (for plain moments)
};

struct FaultSpec {
  double noise_sigma = 0.0;   // additive Gaussian pixel noise, 0-255 scale
  double gain = 1.0;          // global intensity gain ...
  double bias = 0.0;          // ... and bias (0-255), applied before the noise
  // A light from one side: the gain times 1 + gradient at the right edge of the view and
  // 1 - gradient at the left, linear in between (a vignetting or a lamp that moved).
  double gradient = 0.0;
  unsigned seed = 7;          // noise generator seed (deterministic)
  int drop_every = 0;         // bridge: drop every n-th frame (0: none)
  double latency_ms = 0.0;    // bridge: added publication latency
  // An occluder: a flat grey square just above the target that slides in from the +x
  // side at `occluder_speed` (m/s) from time `occluder_start` (s); size 0: none.
  double occluder_size = 0.0, occluder_speed = 0.05, occluder_start = 0.0, occluder_gray = 0.2;
  double occluder_x0 = 1.0;   // its centre's starting x in the target frame (m)
  // A moving target: constant velocity in its own plane from time `motion_start` (s):
  // (vx, vy) m/s and wz rad/s, about the target's centre.
  std::array<double, 3> target_velocity{};
  double motion_start = 0.0;
};

struct Scene {
  std::string source = "<default>";  // file it came from
  int width = 640, height = 480;
  double fovy = 45.0;                // vertical field of view, degrees
  // A lens: OpenCV's distortion coefficients (k1 k2 p1 p2 [k3 [k4 k5 k6]]) applied to the
  // pinhole render, and written into the calibration (--snapshot); empty: a pinhole camera.
  std::vector<double> distortion;
  TargetSpec target;
  std::string plant = "free";        // free | arm
  double dt = 0.04;                  // control period, s
  // arm plant: hand-eye transform eMc (camera in the flange frame: tx ty tz, theta-u),
  // physics step, joint-velocity actuator gain, damped-least-squares damping, joint
  // speed limit
  std::array<double, 6> hand_eye{0.0, 0.03, 0.05, 0.0, 0.0, 0.0};
  double physics_dt = 0.001, kv = 5000.0, dls_damping = 0.01, max_joint_speed = 2.0;
  // Cartesian speed limits of the camera, as a robot driver enforces them: a twist beyond
  // either is scaled down whole (its direction kept); a non-finite one is not applied.
  double max_linear_speed = 1.0, max_angular_speed = 2.0;  // m/s, rad/s
  // What the plant is commanded with: "camera" (PHOMO_TWIST, the camera frame) or "flange"
  // (PHOMO_FLANGE_TWIST, the flange frame, mapped to the camera through hand_eye), as a
  // driver that commands its end effector is.
  std::string command = "camera";
  std::array<double, 6> start{};     // cMo: tx ty tz (m), theta-u (rad)
  std::array<double, 6> desired{};
  bool shadows = false, reflections = false;
  int multisamples = 0;
  FaultSpec faults;
};

// Throws std::runtime_error("FILE: key: problem") on any error.
Scene load_scene(const std::string& path);
Scene default_scene();
// The embedded default scene's YAML text (what `phomo-sim --print-default-scene` shows).
const char* default_scene_yaml();
Scene parse_scene(const std::string& yaml_text, const std::string& source, const std::string& base_dir);

}  // namespace phomo::sim
