// OpenCV calibration YAML: round trip, and each kind of bad file named in the error.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <string>

#include "camera_file.hpp"

using namespace phomo;

namespace {
std::string write_tmp(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + name;
  std::ofstream(path) << text;
  return path;
}

std::string error_of(const std::string& path) {
  try {
    load_camera_file(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

const char* kGood = R"(%YAML:1.0
---
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 579.4, 0., 319.5, 0., 579.4, 239.5, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
)";
}  // namespace

TEST(CameraFile, ReadsOpenCvCalibrationAndRoundTrips) {
  const Intrinsics k = load_camera_file(write_tmp("good.yml", kGood));
  EXPECT_EQ(k.width, 640);
  EXPECT_EQ(k.height, 480);
  EXPECT_DOUBLE_EQ(k.fx, 579.4);
  EXPECT_DOUBLE_EQ(k.cy, 239.5);
  const std::string out = ::testing::TempDir() + "rt.yml";
  save_camera_file(out, k);
  const Intrinsics r = load_camera_file(out);
  EXPECT_EQ(r.width, k.width);
  EXPECT_DOUBLE_EQ(r.fx, k.fx);
  EXPECT_DOUBLE_EQ(r.cx, k.cx);
}

TEST(CameraFile, BadFilesGiveNamedErrors) {
  EXPECT_NE(error_of("/nonexistent/cam.yml").find("cannot read camera file (no such file)"), std::string::npos);
  std::string s = kGood;
  EXPECT_NE(error_of(write_tmp("nowidth.yml", std::string(s).replace(s.find("image_width"), 11, "image_widht")))
                .find("image_width"),
            std::string::npos);
  std::string dist = s;
  dist.replace(dist.rfind("0., 0., 0., 0., 0."), 18, "0.1, 0., 0., 0., 0.");
  EXPECT_NE(error_of(write_tmp("dist.yml", dist)).find("distortion"), std::string::npos);
  std::string neg = s;
  neg.replace(neg.find("579.4"), 5, "-1.0");
  EXPECT_NE(error_of(write_tmp("neg.yml", neg)).find("positive"), std::string::npos);
  EXPECT_FALSE(error_of(write_tmp("garbage.yml", "this: [is: not")).empty());
  // XML: each problem named too
  EXPECT_NE(error_of(write_tmp("cam.xml", "<?xml version=\"1.0\"?>\n<opencv_storage>\n</opencv_storage>\n"))
                .find("missing image_width"),
            std::string::npos);
  EXPECT_NE(error_of(write_tmp("bad.xml", "<?xml version=\"1.0\"?>\n<opencv_storage><image_width>6")).find("XML"),
            std::string::npos);
}

// A ROS camera_info YAML as camera_calibration_parsers writes it (issue 14: it was refused
// as "not a readable OpenCV YAML/XML file"): the same intrinsics as the OpenCV file.
TEST(CameraFile, ReadsRosCameraInfo) {
  const char* ros = R"(image_width: 640
image_height: 480
camera_name: head_camera
camera_matrix:
  rows: 3
  cols: 3
  data: [579.4, 0, 319.5, 0, 579.4, 239.5, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0, 0, 0, 0, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [579.4, 0, 319.5, 0, 0, 579.4, 239.5, 0, 0, 0, 1, 0]
)";
  const Intrinsics a = load_camera_file(write_tmp("ros.yaml", ros));
  const Intrinsics b = load_camera_file(write_tmp("good2.yml", kGood));
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  EXPECT_EQ(a.fx, b.fx);
  EXPECT_EQ(a.fy, b.fy);
  EXPECT_EQ(a.cx, b.cx);
  EXPECT_EQ(a.cy, b.cy);
  std::string bad = ros;
  bad.replace(bad.find("data: [579.4"), 12, "data: [579.4, 1");  // 10 values
  EXPECT_NE(error_of(write_tmp("ros_bad.yaml", bad)).find("3x3"), std::string::npos);
  std::string fisheye = ros;
  fisheye.replace(fisheye.find("data: [0, 0, 0, 0, 0]"), 21, "data: [0.1, 0, 0, 0, 0]");
  fisheye.replace(fisheye.find("plumb_bob"), 9, "equidistant");
  EXPECT_NE(error_of(write_tmp("ros_fish.yaml", fisheye)).find("equidistant"), std::string::npos);
  std::string typo = ros;
  typo.replace(typo.find("image_width: 640"), 16, "image_width: abc");
  EXPECT_NE(error_of(write_tmp("ros_type.yaml", typo)).find("wrong type"), std::string::npos);
}
