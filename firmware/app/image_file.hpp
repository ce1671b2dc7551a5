// Image files read with OpenCV into an owned grayscale buffer the core can view.
#pragma once

#include <string>
#include <opencv2/core.hpp>

#include "image.hpp"

namespace phomo {

struct LoadedImage {
  cv::Mat mat;  // CV_8UC1 or CV_16UC1
  ImageView view() const;
};

// 8- and 16-bit files keep their depth; colour is converted to gray (BT.601, OpenCV's
// weights). Throws std::runtime_error with a one-line message on anything else.
LoadedImage load_gray_image(const std::string& path);

}  // namespace phomo
