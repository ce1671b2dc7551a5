// Camera calibration files: the YAML that OpenCV's calibration writes (image_width,
// image_height, camera_matrix, distortion_coefficients) or XML, and ROS camera_info YAML,
// read with yaml-cpp and tinyxml2 (the controller links no OpenCV), written as OpenCV's YAML.
#pragma once

#include <string>
#include <vector>

#include "camera.hpp"
#include "remap.hpp"

namespace phomo {

// A camera file's contents: the pinhole K and OpenCV's distortion coefficients (k1 k2 p1 p2
// [k3 [k4 k5 k6]]: plumb_bob 5, rational_polynomial 8; empty or all zero: none).
struct Calibration {
  Intrinsics camera;
  std::vector<double> distortion;
  bool distorted() const;
};

// Throws std::runtime_error with a one-line message naming the file and the problem.
Calibration load_calibration(const std::string& path);
// The same for a tool that needs an undistorted image: non-zero distortion is refused.
Intrinsics load_camera_file(const std::string& path);
void save_camera_file(const std::string& path, const Intrinsics& camera, const std::vector<double>& distortion = {});

// Undistortion of every frame to the pinhole K (the same K: the image keeps its size and
// focal lengths), maps from OpenCV's model (initUndistortRectifyMap), built once.
RemapModel undistort_model(const Calibration& calibration);

// A tool's view of an image through its calibration: with distortion, the image undistorted
// to the pinhole K by the controller's own maps (what phomo-ctl computes on); without, the
// image itself. The returned view lives until the next call.
class Undistorter {
 public:
  explicit Undistorter(const Calibration& calibration);
  bool active() const { return !model_.empty(); }
  // Throws std::runtime_error when the image does not match the calibration's size.
  ImageView operator()(const ImageView& image);

 private:
  RemapModel model_;
  RemapData data_;
};

}  // namespace phomo
