#include "camera_file.hpp"

#include <cmath>
#include <fstream>
#include <opencv2/core.hpp>
#include <stdexcept>

namespace phomo {

namespace {
[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw std::runtime_error(path + ": " + what);
}
}  // namespace

Intrinsics load_camera_file(const std::string& path) {
  if (!std::ifstream(path).good()) fail(path, "cannot open camera file");
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::READ)) fail(path, "cannot open camera file");
  } catch (const cv::Exception& e) {
    fail(path, "not a readable OpenCV YAML/XML file");
  }
  Intrinsics k;
  const cv::FileNode w = fs["image_width"], h = fs["image_height"], K = fs["camera_matrix"];
  if (w.empty() || !w.isInt()) fail(path, "missing or non-integer image_width");
  if (h.empty() || !h.isInt()) fail(path, "missing or non-integer image_height");
  if (K.empty()) fail(path, "missing camera_matrix");
  k.width = static_cast<int>(w);
  k.height = static_cast<int>(h);
  cv::Mat M;
  try {
    K >> M;
  } catch (const cv::Exception&) {
    fail(path, "camera_matrix is not a matrix");
  }
  if (M.rows != 3 || M.cols != 3) fail(path, "camera_matrix must be 3x3");
  M.convertTo(M, CV_64F);
  k.fx = M.at<double>(0, 0);
  k.fy = M.at<double>(1, 1);
  k.cx = M.at<double>(0, 2);
  k.cy = M.at<double>(1, 2);
  if (M.at<double>(0, 1) != 0.0) fail(path, "skewed camera_matrix is not supported");
  const cv::FileNode dn = fs["distortion_coefficients"];
  if (!dn.empty()) {
    cv::Mat dist;
    try {
      dn >> dist;
    } catch (const cv::Exception&) {
      fail(path, "distortion_coefficients is not a matrix");
    }
    dist.convertTo(dist, CV_64F);
    for (int i = 0; i < static_cast<int>(dist.total()); ++i)
      if (dist.at<double>(i) != 0.0)
        fail(path, "non-zero distortion_coefficients: undistort the images first");
  }
  if (!k.valid() || !std::isfinite(k.fx) || !std::isfinite(k.fy) || !std::isfinite(k.cx) ||
      !std::isfinite(k.cy))
    fail(path, "image size and focal lengths must be positive and finite");
  return k;
}

void save_camera_file(const std::string& path, const Intrinsics& k) {
  cv::FileStorage fs(path, cv::FileStorage::WRITE);
  if (!fs.isOpened()) throw std::runtime_error(path + ": cannot write camera file");
  fs << "image_width" << k.width << "image_height" << k.height;
  cv::Mat M = (cv::Mat_<double>(3, 3) << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
  fs << "camera_matrix" << M;
  fs << "distortion_coefficients" << cv::Mat::zeros(1, 5, CV_64F);
}

}  // namespace phomo
