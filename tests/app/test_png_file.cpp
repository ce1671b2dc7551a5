// The controller's PNG reader and writer (libpng) against OpenCV's codecs (independent):
// gray 8- and 16-bit written by one are read by the other pixel for pixel, colour PNG becomes
// the gray OpenCV's cvtColor gives (8-bit: the same bytes), and bad files are named.
#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "png_file.hpp"

using namespace phomo;

namespace {
cv::Mat pattern(int type) {
  cv::Mat m(37, 53, type);
  cv::RNG rng(5);
  rng.fill(m, cv::RNG::UNIFORM, 0, type == CV_16UC1 || type == CV_16UC3 ? 65536 : 256);
  return m;
}
std::string tmp(const std::string& name) { return ::testing::TempDir() + name; }
cv::Mat as_mat(const GrayImage& g) {
  return cv::Mat(g.height, g.width, g.type == PixelType::u16 ? CV_16UC1 : CV_8UC1, const_cast<std::uint8_t*>(g.data()),
                 g.stride());
}
}  // namespace

TEST(PngFile, GrayRoundTripsWithOpenCV) {
  for (int type : {CV_8UC1, CV_16UC1}) {
    const cv::Mat m = pattern(type);
    ASSERT_TRUE(cv::imwrite(tmp("cv.png"), m));
    const GrayImage g = read_png_gray(tmp("cv.png"));
    ASSERT_EQ(g.type, type == CV_16UC1 ? PixelType::u16 : PixelType::u8);
    EXPECT_EQ(cv::norm(as_mat(g), m, cv::NORM_INF), 0.0);
    write_png_gray(tmp("ours.png"), g.view());
    const cv::Mat back = cv::imread(tmp("ours.png"), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(back.type(), type);
    EXPECT_EQ(cv::norm(back, m, cv::NORM_INF), 0.0);
  }
}

TEST(PngFile, ColourBecomesOpenCVsGray) {
  for (int type : {CV_8UC3, CV_16UC3}) {
    const cv::Mat bgr = pattern(type);
    ASSERT_TRUE(cv::imwrite(tmp("c.png"), bgr));
    const GrayImage g = read_png_gray(tmp("c.png"));
    cv::Mat gray;
    cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
    const double worst = cv::norm(as_mat(g), gray, cv::NORM_INF);
    std::printf("colour %s: largest difference from cvtColor %.0f\n", type == CV_8UC3 ? "8-bit" : "16-bit", worst);
    EXPECT_LE(worst, type == CV_8UC3 ? 0.0 : 1.0);
  }
}

TEST(PngFile, BadFilesAreNamed) {
  auto error_of = [](const std::string& path) {
    try {
      read_png_gray(path);
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(error_of(tmp("missing.png")).find("cannot read"), std::string::npos);
  std::ofstream(tmp("text.png")) << "not an image";
  EXPECT_NE(error_of(tmp("text.png")).find("not a PNG"), std::string::npos);
  ASSERT_TRUE(cv::imwrite(tmp("whole.png"), pattern(CV_8UC1)));
  std::ifstream in(tmp("whole.png"), std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::ofstream(tmp("cut.png"), std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  EXPECT_NE(error_of(tmp("cut.png")).find("damaged PNG"), std::string::npos) << error_of(tmp("cut.png"));
  bytes[bytes.size() / 2] ^= 0x5a;  // a flipped byte in the compressed data: its CRC fails
  std::ofstream(tmp("flip.png"), std::ios::binary) << bytes;
  EXPECT_NE(error_of(tmp("flip.png")).find(tmp("flip.png")), std::string::npos);
}
