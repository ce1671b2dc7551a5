// Camera calibration files: the YAML that OpenCV's calibration writes (image_width,
// image_height, camera_matrix, distortion_coefficients), read and written with
// cv::FileStorage.
#pragma once

#include <string>

#include "camera.hpp"

namespace phomo {

// Throws std::runtime_error with a one-line message naming the file and the problem.
// Non-zero distortion is rejected: the moment model assumes an undistorted pinhole.
Intrinsics load_camera_file(const std::string& path);
void save_camera_file(const std::string& path, const Intrinsics& camera);

}  // namespace phomo
