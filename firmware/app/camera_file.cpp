#include "camera_file.hpp"

#include <cmath>
#include <fstream>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <stdexcept>
#include <string>
#include <vector>
#include <yaml-cpp/yaml.h>

namespace phomo {

namespace {
[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw std::runtime_error(path + ": " + what);
}
}  // namespace

namespace {

struct Raw {
  int width = 0, height = 0;
  std::vector<double> K, dist;
};

// OpenCV's calibration files (YAML with %YAML:1.0, or XML), read with cv::FileStorage.
Raw read_opencv(const std::string& path) {
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::READ)) fail(path, "cannot open camera file");
  } catch (const cv::Exception& e) {
    fail(path, "not a readable OpenCV YAML/XML file (nor a ROS camera_info YAML)");
  }
  Raw r;
  const cv::FileNode w = fs["image_width"], h = fs["image_height"], K = fs["camera_matrix"];
  if (w.empty() || !w.isInt()) fail(path, "missing or non-integer image_width");
  if (h.empty() || !h.isInt()) fail(path, "missing or non-integer image_height");
  if (K.empty()) fail(path, "missing camera_matrix");
  r.width = static_cast<int>(w);
  r.height = static_cast<int>(h);
  cv::Mat M;
  try {
    K >> M;
  } catch (const cv::Exception&) {
    fail(path, "camera_matrix is not a matrix");
  }
  if (M.rows != 3 || M.cols != 3) fail(path, "camera_matrix must be 3x3");
  M.convertTo(M, CV_64F);
  r.K.assign(M.begin<double>(), M.end<double>());
  const cv::FileNode dn = fs["distortion_coefficients"];
  if (!dn.empty()) {
    cv::Mat dist;
    try {
      dn >> dist;
    } catch (const cv::Exception&) {
      fail(path, "distortion_coefficients is not a matrix");
    }
    dist.convertTo(dist, CV_64F);
    r.dist.assign(dist.begin<double>(), dist.end<double>());
  }
  return r;
}

// ROS camera_info YAML (camera_calibration_parsers): image_width, image_height,
// camera_matrix {rows, cols, data}, distortion_model, distortion_coefficients {.., data}.
Raw read_ros(const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    fail(path, std::string("not a readable OpenCV or ROS camera_info file (") + e.what() + ")");
  }
  Raw r;
  try {
    if (!root.IsMap() || !root["image_width"] || !root["image_height"]) fail(path, "missing image_width or image_height");
    r.width = root["image_width"].as<int>();
    r.height = root["image_height"].as<int>();
    const YAML::Node K = root["camera_matrix"];
    if (!K || !K["data"]) fail(path, "missing camera_matrix.data");
    if ((K["rows"] && K["rows"].as<int>() != 3) || (K["cols"] && K["cols"].as<int>() != 3))
      fail(path, "camera_matrix must be 3x3");
    r.K = K["data"].as<std::vector<double>>();
    if (r.K.size() != 9) fail(path, "camera_matrix must be 3x3 (9 values in data)");
    if (const YAML::Node d = root["distortion_coefficients"]; d && d["data"]) r.dist = d["data"].as<std::vector<double>>();
    if (const YAML::Node m = root["distortion_model"]; m && !r.dist.empty()) {
      const std::string model = m.as<std::string>();
      if (model != "plumb_bob" && model != "rational_polynomial")
        fail(path, "distortion_model " + model + " is not supported (plumb_bob, rational_polynomial)");
    }
  } catch (const YAML::Exception& e) {
    fail(path, std::string("wrong type in a camera_info field (") + e.what() + ")");
  }
  return r;
}

}  // namespace

namespace {
// OpenCV's model: for each pixel of the pinhole image, where it lies in the distorted one
void undistort_maps(const Calibration& c, cv::Mat* mx, cv::Mat* my) {
  const Intrinsics& k = c.camera;
  const cv::Mat K = (cv::Mat_<double>(3, 3) << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
  const cv::Mat D(1, static_cast<int>(c.distortion.size()), CV_64F, const_cast<double*>(c.distortion.data()));
  cv::initUndistortRectifyMap(K, c.distortion.empty() ? cv::Mat() : D, cv::Mat(), K, cv::Size(k.width, k.height), CV_32FC1,
                              *mx, *my);
}
}  // namespace

bool Calibration::distorted() const {
  for (double d : distortion)
    if (d != 0.0) return true;
  return false;
}

Calibration load_calibration(const std::string& path) {
  std::ifstream f(path);
  if (!f.good()) fail(path, "cannot open camera file");
  std::string first;
  std::getline(f, first);
  // OpenCV writes "%YAML:1.0" first (or XML); anything else is read as ROS camera_info
  const bool opencv = first.rfind("%YAML", 0) == 0 || first.rfind("<?xml", 0) == 0;
  const Raw r = opencv ? read_opencv(path) : read_ros(path);
  Intrinsics k;
  k.width = r.width;
  k.height = r.height;
  k.fx = r.K[0];
  k.fy = r.K[4];
  k.cx = r.K[2];
  k.cy = r.K[5];
  if (r.K[1] != 0.0) fail(path, "skewed camera_matrix is not supported");
  if (r.K[3] != 0.0 || r.K[6] != 0.0 || r.K[7] != 0.0 || r.K[8] != 1.0) fail(path, "camera_matrix is not [fx 0 cx; 0 fy cy; 0 0 1]");
  if (!k.valid() || !std::isfinite(k.fx) || !std::isfinite(k.fy) || !std::isfinite(k.cx) ||
      !std::isfinite(k.cy))
    fail(path, "image size and focal lengths must be positive and finite");
  Calibration c;
  c.camera = k;
  c.distortion = r.dist;
  for (double d : c.distortion)
    if (!std::isfinite(d)) fail(path, "distortion_coefficients must be finite");
  if (c.distorted()) {
    const std::size_t n = c.distortion.size();
    if (n != 4 && n != 5 && n != 8)
      fail(path, "distortion_coefficients: " + std::to_string(n) +
                     " values (4 or 5: k1 k2 p1 p2 [k3]; 8: rational k1 k2 p1 p2 k3 k4 k5 k6)");
    // the model must map the image one to one: a wild coefficient folds it back on itself
    // (source x not increasing along a row, or y down a column)
    cv::Mat mx, my;
    undistort_maps(c, &mx, &my);
    for (int v = 0; v < k.height; ++v)
      for (int u = 0; u < k.width; ++u)
        if ((u > 0 && !(mx.at<float>(v, u) > mx.at<float>(v, u - 1))) || (v > 0 && !(my.at<float>(v, u) > my.at<float>(v - 1, u))))
          fail(path, "distortion_coefficients fold the image over itself (at pixel " + std::to_string(u) + ", " +
                         std::to_string(v) + "): not a lens");
  }
  return c;
}

Intrinsics load_camera_file(const std::string& path) {
  const Calibration c = load_calibration(path);
  if (c.distorted())
    fail(path, "non-zero distortion_coefficients: this tool needs an undistorted image (phomo-ctl undistorts itself)");
  return c.camera;
}

RemapModel undistort_model(const Calibration& c) {
  cv::Mat mx, my;
  undistort_maps(c, &mx, &my);
  return make_remap_model(c.camera.width, c.camera.height, mx.ptr<float>(), my.ptr<float>());
}

void save_camera_file(const std::string& path, const Intrinsics& k, const std::vector<double>& distortion) {
  cv::FileStorage fs(path, cv::FileStorage::WRITE);
  if (!fs.isOpened()) throw std::runtime_error(path + ": cannot write camera file");
  fs << "image_width" << k.width << "image_height" << k.height;
  cv::Mat M = (cv::Mat_<double>(3, 3) << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
  fs << "camera_matrix" << M;
  if (distortion.empty()) fs << "distortion_coefficients" << cv::Mat::zeros(1, 5, CV_64F);
  else fs << "distortion_coefficients" << cv::Mat(1, static_cast<int>(distortion.size()), CV_64F, const_cast<double*>(distortion.data()));
}

}  // namespace phomo
