#include "image_file.hpp"

#include <fstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace phomo {

ImageView LoadedImage::view() const {
  return ImageView{mat.data, mat.cols, mat.rows, mat.step[0],
                   mat.depth() == CV_16U ? PixelType::u16 : PixelType::u8};
}

LoadedImage load_gray_image(const std::string& path) {
  if (!std::ifstream(path).good()) throw std::runtime_error(path + ": cannot read image");
  cv::Mat m;
  try {
    m = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception&) {
    m.release();
  }
  if (m.empty()) throw std::runtime_error(path + ": cannot read image");
  if (m.depth() != CV_8U && m.depth() != CV_16U)
    throw std::runtime_error(path + ": only 8- and 16-bit images are supported");
  LoadedImage out;
  switch (m.channels()) {
    case 1: out.mat = m; break;
    case 3: cv::cvtColor(m, out.mat, cv::COLOR_BGR2GRAY); break;
    case 4: cv::cvtColor(m, out.mat, cv::COLOR_BGRA2GRAY); break;
    default: throw std::runtime_error(path + ": unsupported channel count");
  }
  return out;
}

}  // namespace phomo
