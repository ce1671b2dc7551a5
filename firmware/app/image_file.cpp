#include "image_file.hpp"
#include "png_file.hpp"

#include <cstring>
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
  std::ifstream probe(path, std::ios::binary);
  if (!probe.good()) throw std::runtime_error(path + ": cannot read image");
  char sig[8] = {};
  probe.read(sig, 8);
  if (probe.gcount() == 8 && std::memcmp(sig, "\x89PNG\r\n\x1a\n", 8) == 0) {  // one PNG reader: the controller's
    const GrayImage g = read_png_gray(path);
    LoadedImage out;
    out.mat = cv::Mat(g.height, g.width, g.type == PixelType::u16 ? CV_16UC1 : CV_8UC1, const_cast<std::uint8_t*>(g.data()),
                      g.stride())
                  .clone();
    return out;
  }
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
