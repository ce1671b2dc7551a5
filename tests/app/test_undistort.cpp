// Lens undistortion inside the controller (issue 14): the core's fixed remap with maps from
// OpenCV's model, checked against OpenCV's own cv::undistort on a distorted image, against
// the undistorted truth, and on a dot whose position is known in both images (pixel
// centres); the controller servoes the same on a distorted stream as on the pinhole one.
#include <gtest/gtest.h>

#include <sstream>

#include <cmath>
#include <fstream>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "atomic_file.hpp"
#include "camera_file.hpp"
#include "config.hpp"
#include "controller.hpp"
#include "remap.hpp"
#include "test_pattern.hpp"

using namespace phomo;

namespace {

constexpr int W = 320, H = 240;

Calibration barrel() {
  Calibration c;
  c.camera.width = W;
  c.camera.height = H;
  c.camera.fx = 300;
  c.camera.fy = 302;
  c.camera.cx = 161.3;
  c.camera.cy = 118.2;
  c.distortion = {-0.28, 0.09, 0.0012, -0.0007, -0.012};
  return c;
}

cv::Mat Kmat(const Intrinsics& k) { return (cv::Mat_<double>(3, 3) << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1); }

// The distorted image a lens makes of `truth` (the pinhole image): each distorted pixel
// takes the truth at the undistorted position of that pixel (cv::undistortPoints, the
// inverse model solved iteratively: independent of the maps under test).
cv::Mat distort(const cv::Mat& truth, const Calibration& c) {
  std::vector<cv::Point2f> px, und;
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) px.emplace_back(static_cast<float>(u), static_cast<float>(v));
  cv::undistortPoints(px, und, Kmat(c.camera), c.distortion, cv::noArray(), Kmat(c.camera),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-9));
  cv::Mat mx(H, W, CV_32F), my(H, W, CV_32F);
  for (int i = 0; i < W * H; ++i) {
    mx.at<float>(i / W, i % W) = und[i].x;
    my.at<float>(i / W, i % W) = und[i].y;
  }
  cv::Mat out;
  cv::remap(truth, out, mx, my, cv::INTER_CUBIC, cv::BORDER_REFLECT);
  return out;
}

cv::Mat smooth_texture(int seed) {
  cv::Mat noise(H, W, CV_32F);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::UNIFORM, 0.0, 255.0);
  cv::Mat blurred, out;
  cv::GaussianBlur(noise, blurred, cv::Size(0, 0), 3.0);
  cv::normalize(blurred, blurred, 20, 235, cv::NORM_MINMAX);
  blurred.convertTo(out, CV_8U);
  return out;
}

cv::Mat ours(const cv::Mat& in, const RemapModel& m) {
  RemapData d = make_remap_data(m);
  ImageView out;
  EXPECT_TRUE(remap(m, d, ImageView{in.data, in.cols, in.rows, in.step[0], PixelType::u8}, &out));
  return cv::Mat(H, W, CV_8U, const_cast<std::uint8_t*>(out.data), out.stride).clone();
}

}  // namespace

TEST(Undistort, AgreesWithOpenCVsUndistortOnADistortedImage) {
  const Calibration c = barrel();
  const cv::Mat truth = smooth_texture(7);
  const cv::Mat dist = distort(truth, c);
  const cv::Mat mine = ours(dist, undistort_model(c));
  cv::Mat theirs;
  cv::undistort(dist, theirs, Kmat(c.camera), c.distortion);
  cv::Mat diff;
  cv::absdiff(mine, theirs, diff);
  double worst = 0;
  cv::minMaxLoc(diff, nullptr, &worst);
  const double mean = cv::mean(diff)[0];
  std::printf("ours vs cv::undistort: max %.0f, mean %.3f gray levels\n", worst, mean);
  EXPECT_LE(worst, 2.0);  // OpenCV quantizes sub-pixel positions to 1/32; ours to 2^-14
  EXPECT_LT(mean, 0.3);
  // and both recover the truth (inside a margin where the distorted image reflected its border)
  const cv::Rect inner(12, 12, W - 24, H - 24);
  cv::absdiff(mine(inner), truth(inner), diff);
  const double to_truth = cv::mean(diff)[0];
  cv::absdiff(dist(inner), truth(inner), diff);
  const double uncorrected = cv::mean(diff)[0];
  std::printf("mean |ours - truth| %.3f, |distorted - truth| %.3f\n", to_truth, uncorrected);
  EXPECT_LT(to_truth, 1.0);
  EXPECT_GT(uncorrected, 10 * to_truth);
}

TEST(Undistort, MatchesOpenCVsRemapPastTheBorder) {
  // positions beyond every edge (a zoom out with a shift), where taps read 0: the bilinear
  // definition computed here in double precision, and cv::remap with a constant 0 border
  // (which quantizes positions to 1/32 pixel: several gray levels where the edge meets 0)
  const cv::Mat img = smooth_texture(5);
  cv::Mat mx(H, W, CV_32F), my(H, W, CV_32F);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      mx.at<float>(v, u) = static_cast<float>(1.13 * u - 17.3);
      my.at<float>(v, u) = static_cast<float>(1.17 * v - 11.6);
    }
  const cv::Mat mine = ours(img, make_remap_model(W, H, mx.ptr<float>(), my.ptr<float>()));
  cv::Mat theirs, diff;
  cv::remap(img, theirs, mx, my, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::absdiff(mine, theirs, diff);
  double worst = 0;
  cv::minMaxLoc(diff, nullptr, &worst);
  std::printf("past the border: max %.0f, mean %.3f gray levels from cv::remap\n", worst, cv::mean(diff)[0]);
  EXPECT_LE(worst, 8.0);
  const auto px = [&](int u, int v) { return u < 0 || v < 0 || u >= W || v >= H ? 0.0 : double(img.at<std::uint8_t>(v, u)); };
  double exact_worst = 0;
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const double x = mx.at<float>(v, u), y = my.at<float>(v, u);
      const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
      const double a = x - x0, b = y - y0;
      const double ref = (1 - a) * (1 - b) * px(x0, y0) + a * (1 - b) * px(x0 + 1, y0) + (1 - a) * b * px(x0, y0 + 1) +
                         a * b * px(x0 + 1, y0 + 1);
      exact_worst = std::max(exact_worst, std::abs(mine.at<std::uint8_t>(v, u) - ref));
    }
  std::printf("past the border: max %.3f gray levels from the exact bilinear value\n", exact_worst);
  EXPECT_LE(exact_worst, 0.52);  // rounding to the 8-bit output, and 14-bit weights
  EXPECT_EQ(mine.at<std::uint8_t>(0, 0), 0);  // wholly outside: black
  EXPECT_GT(cv::countNonZero(mine == 0), W + H);  // the band outside the input
}

TEST(Undistort, ADotLandsWhereThePinholeModelPutsIt) {
  // a dot at a known pinhole pixel p_u; the lens puts it at p_d (cv::projectPoints, the
  // forward model); drawn there analytically, undistorted, its centroid is back at p_u
  const Calibration c = barrel();
  for (const cv::Point2d pu : {cv::Point2d(62.4, 41.7), cv::Point2d(250.2, 190.6), cv::Point2d(161.3, 118.2)}) {
    const std::vector<cv::Point3d> X{{(pu.x - c.camera.cx) / c.camera.fx, (pu.y - c.camera.cy) / c.camera.fy, 1.0}};
    std::vector<cv::Point2d> pd;
    cv::projectPoints(X, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), Kmat(c.camera), c.distortion, pd);
    cv::Mat img(H, W, CV_8U);
    for (int v = 0; v < H; ++v)
      for (int u = 0; u < W; ++u) {
        const double r2 = (u - pd[0].x) * (u - pd[0].x) + (v - pd[0].y) * (v - pd[0].y);
        img.at<std::uint8_t>(v, u) = static_cast<std::uint8_t>(std::lround(250 * std::exp(-r2 / (2 * 1.6 * 1.6))));
      }
    const cv::Mat und = ours(img, undistort_model(c));
    const cv::Moments m = cv::moments(und);
    const cv::Point2d got(m.m10 / m.m00, m.m01 / m.m00);
    std::printf("dot at (%.2f, %.2f) distorted to (%.2f, %.2f), undistorted centroid (%.3f, %.3f)\n", pu.x, pu.y, pd[0].x,
                pd[0].y, got.x, got.y);
    EXPECT_NEAR(got.x, pu.x, 0.1);
    EXPECT_NEAR(got.y, pu.y, 0.1);
    if (std::hypot(pu.x - c.camera.cx, pu.y - c.camera.cy) > 50) {
      EXPECT_GT(cv::norm(pd[0] - pu), 3.0);  // the lens moved it
    }
  }
}

TEST(Undistort, SixteenBitAndFloatImagesKeepTheirType) {
  const Calibration c = barrel();
  const RemapModel m = undistort_model(c);
  const cv::Mat t8 = distort(smooth_texture(3), c);
  cv::Mat t16, tf;
  t8.convertTo(t16, CV_16U, 257.0);
  t8.convertTo(tf, CV_32F, 1.0 / 255);
  const cv::Mat o8 = ours(t8, m);
  RemapData d = make_remap_data(m);
  ImageView o;
  ASSERT_TRUE(remap(m, d, ImageView{t16.data, W, H, t16.step[0], PixelType::u16}, &o));
  ASSERT_EQ(o.type, PixelType::u16);
  int worst16 = 0;
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) worst16 = std::max(worst16, static_cast<int>(std::abs(o.at(u, v) / 257.0 - o8.at<std::uint8_t>(v, u)) + 0.5));
  EXPECT_LE(worst16, 1);
  ASSERT_TRUE(remap(m, d, ImageView{tf.data, W, H, tf.step[0], PixelType::f32}, &o));
  ASSERT_EQ(o.type, PixelType::f32);
  double worstf = 0;
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) worstf = std::max(worstf, std::abs(o.at(u, v) * 255 - o8.at<std::uint8_t>(v, u)));
  EXPECT_LE(worstf, 0.51);
  // a wrong size is refused, the output untouched
  ImageView before = o;
  EXPECT_FALSE(remap(m, d, ImageView{t8.data, W - 1, H, t8.step[0], PixelType::u8}, &o));
  EXPECT_EQ(o.data, before.data);
}

TEST(Undistort, MapsAreOpenCVsModel) {
  // the core's maps (no OpenCV in the controller) against cv::initUndistortRectifyMap
  for (const std::vector<double>& d : {barrel().distortion, std::vector<double>{0.05, -0.01, 0.002, 0.001},
                                       std::vector<double>{-0.3, 0.1, 0.001, 0.002, -0.02, 0.01, 0.005, -0.001}}) {
    Calibration c = barrel();
    c.distortion = d;
    std::vector<float> mx(W * H), my(W * H);
    undistort_maps(c.camera, d.data(), static_cast<int>(d.size()), mx.data(), my.data());
    cv::Mat cx, cy;
    cv::initUndistortRectifyMap(Kmat(c.camera), d, cv::Mat(), Kmat(c.camera), cv::Size(W, H), CV_32FC1, cx, cy);
    double worst = 0;
    for (int i = 0; i < W * H; ++i)
      worst = std::max({worst, static_cast<double>(std::abs(mx[i] - cx.at<float>(i / W, i % W))),
                        static_cast<double>(std::abs(my[i] - cy.at<float>(i / W, i % W)))});
    std::printf("%zu coefficients: largest map difference %.2e px\n", d.size(), worst);
    EXPECT_LT(worst, 2e-3);
  }
  std::vector<float> mx(W * H), my(W * H);
  const double six[6] = {0.1, 0, 0, 0, 0, 0};
  EXPECT_THROW(undistort_maps(barrel().camera, six, 6, mx.data(), my.data()), std::invalid_argument);
}

TEST(Undistort, CalibrationFilesWithDistortion) {
  const Calibration c = barrel();
  const std::string p = ::testing::TempDir() + "/dist_cam.yml";
  save_camera_file(p, c.camera, c.distortion);
  {  // what phomo writes, OpenCV's FileStorage reads as the same calibration
    cv::FileStorage fs(p, cv::FileStorage::READ);
    ASSERT_TRUE(fs.isOpened());
    cv::Mat K, D;
    fs["camera_matrix"] >> K;
    fs["distortion_coefficients"] >> D;
    EXPECT_EQ(static_cast<int>(fs["image_width"]), W);
    EXPECT_EQ(cv::norm(K, Kmat(c.camera), cv::NORM_INF), 0.0);
    ASSERT_EQ(D.total(), 5u);
    for (int i = 0; i < 5; ++i) EXPECT_EQ(D.at<double>(i), c.distortion[i]);
  }
  {  // OpenCV's XML (as calibrateCamera's samples write it) reads as the same calibration
    const std::string x = ::testing::TempDir() + "/dist_cam.xml";
    cv::FileStorage fs(x, cv::FileStorage::WRITE);
    fs << "image_width" << W << "image_height" << H << "camera_matrix" << Kmat(c.camera) << "distortion_coefficients"
       << cv::Mat(c.distortion).reshape(1, 1);
    fs.release();
    const Calibration fromxml = load_calibration(x);
    EXPECT_EQ(fromxml.camera.width, W);
    EXPECT_EQ(fromxml.camera.height, H);
    EXPECT_EQ(fromxml.camera.fx, c.camera.fx);
    EXPECT_EQ(fromxml.camera.cy, c.camera.cy);
    ASSERT_EQ(fromxml.distortion.size(), 5u);
    for (int i = 0; i < 5; ++i) EXPECT_EQ(fromxml.distortion[i], c.distortion[i]);
  }
  const Calibration r = load_calibration(p);
  EXPECT_TRUE(r.distorted());
  ASSERT_EQ(r.distortion.size(), 5u);
  for (int i = 0; i < 5; ++i) EXPECT_DOUBLE_EQ(r.distortion[i], c.distortion[i]);
  // a tool that needs an undistorted image refuses it, naming why
  try {
    load_camera_file(p);
    ADD_FAILURE() << "accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("phomo-ctl undistorts"), std::string::npos) << e.what();
  }
  // a coefficient that folds the image over itself is not a lens; a count OpenCV has no model for
  for (const std::vector<double>& bad : {std::vector<double>{-3.0, 0, 0, 0, 0}, std::vector<double>{0.1, 0, 0, 0, 0, 0}}) {
    save_camera_file(p, c.camera, bad);
    try {
      load_calibration(p);
      ADD_FAILURE() << "accepted " << bad.size();
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("distortion_coefficients"), std::string::npos) << e.what();
    }
  }
}

// Calibration files an integrator gets wrong (issue 21): each refused with the reason named,
// none read past the size limit (a 2 MB file, /dev/zero), none accepted with a duplicate key.
TEST(Undistort, CalibrationFilesThatAreNoCameraAreRefusedWithTheReason) {
  const std::string p = ::testing::TempDir() + "/bad_cam.yml";
  const auto refusal = [&](const std::string& text) {
    FILE* f = std::fopen(p.c_str(), "w");
    std::fputs(text.c_str(), f);
    std::fclose(f);
    try {
      load_calibration(p);
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  const auto yml = [](double fx, double fy, double cx, double cy, int w = 640, int h = 480) {
    std::ostringstream o;
    o << "image_width: " << w << "\nimage_height: " << h << "\ncamera_matrix: {rows: 3, cols: 3, data: [" << fx << ", 0, "
      << cx << ", 0, " << fy << ", " << cy << ", 0, 0, 1]}\n";
    return o.str();
  };
  EXPECT_EQ(refusal(yml(580, 580, 319.5, 239.5)), "");
  struct Bad {
    std::string text;
    const char* says;
  };
  for (const Bad& b : {Bad{yml(580, 580, 5120, -2880), "principal point (5120"},
                       Bad{yml(1e9, 1e9, 319.5, 239.5), "are no lens's"},
                       Bad{yml(0.5, 0.5, 319.5, 239.5), "are no lens's"},
                       Bad{yml(580, 580, 2, 2, 4, 4), "is not a camera's"},
                       Bad{yml(580, 580, 319.5, 239.5) + "image_width: 1280\n", "image_width given twice"},
                       Bad{std::string(kMaxSettingsFile + 10, '#'), "larger than 1048576 bytes"}}) {
    const std::string e = refusal(b.text);
    EXPECT_NE(e.find(b.says), std::string::npos) << "gave '" << e << "'";
    EXPECT_NE(e.find(p), std::string::npos) << "the file is named: '" << e << "'";
  }
  // an XML element twice
  const std::string x = ::testing::TempDir() + "/bad_cam.xml";
  {
    FILE* f = std::fopen(x.c_str(), "w");
    std::fputs("<?xml version=\"1.0\"?>\n<opencv_storage><image_width>640</image_width><image_width>64</image_width>"
               "<image_height>480</image_height><camera_matrix type_id=\"opencv-matrix\"><rows>3</rows><cols>3</cols>"
               "<dt>d</dt><data>580 0 319.5 0 580 239.5 0 0 1</data></camera_matrix></opencv_storage>\n",
               f);
    std::fclose(f);
  }
  try {
    load_calibration(x);
    ADD_FAILURE() << "accepted a duplicate element";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("image_width given twice"), std::string::npos) << e.what();
  }
  // a device that never ends and a directory: refused at once, not read
  for (const std::string& dev : {std::string("/dev/zero"), ::testing::TempDir()}) {
    try {
      load_calibration(dev);
      ADD_FAILURE() << "accepted " << dev;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("not a regular file"), std::string::npos) << e.what();
    }
  }
}

TEST(Undistort, TheControllerServoesADistortedStreamAsThePinholeOne) {
  // the same scene seen through the lens (with the calibration) and through a pinhole: the
  // taught image and the live frame are the pinhole images; the distorted controller sees
  // them through the lens. Twists agree; without undistortion they do not.
  const Calibration c = barrel();
  const cv::Mat desired = smooth_texture(11);
  cv::Mat shifted;
  const cv::Mat A = (cv::Mat_<double>(2, 3) << std::cos(0.05), -std::sin(0.05), 6, std::sin(0.05), std::cos(0.05), -4);
  cv::warpAffine(desired, shifted, A, desired.size(), cv::INTER_CUBIC, cv::BORDER_REFLECT);
  const cv::Mat lens_frame = distort(shifted, c);
  const ControllerConfig cfg = load_config("");
  const ImageView dv{desired.data, W, H, desired.step[0], PixelType::u8};
  Controller pinhole(cfg, c.camera, dv), lens(cfg, c.camera, dv, undistort_model(c)), blind(cfg, c.camera, dv);
  const auto feed = [&](Controller& ctl, const cv::Mat& img, bool must_align = true) {
    std::vector<std::uint8_t> px(img.data, img.data + W * H);
    ctl.on_image(test::gray_message(W, H, px, 1000), 0, 0);  // the search (MODE_ACQUIRING) ...
    ctl.on_image(test::gray_message(W, H, px, 34333), 0, 0);  // ... and the frame tracked from it, a frame time on
    if (must_align) EXPECT_EQ(ctl.status.fault, 0) << fault_name(ctl.status.fault);
    else std::printf("without undistortion: fault %s\n", fault_name(ctl.status.fault));
    return Eigen::Vector3d(ctl.twist.linear[0], ctl.twist.linear[1], ctl.twist.linear[2]);
  };
  const Eigen::Vector3d vp = feed(pinhole, shifted), vl = feed(lens, lens_frame), vb = feed(blind, lens_frame, false);
  std::printf("|v| pinhole %.4g, lens undistorted: off by %.3g, lens not undistorted: off by %.3g\n", vp.norm(),
              (vl - vp).norm(), (vb - vp).norm());
  ASSERT_GT(vp.norm(), 1e-3);
  EXPECT_LT((vl - vp).norm(), 0.05 * vp.norm());
  EXPECT_GT((vb - vp).norm(), 4 * (vl - vp).norm());
}
