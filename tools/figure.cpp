#include "figure.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace phomo::fig {

namespace {
constexpr int kW = 900, kH = 560, kLeft = 90, kRight = 30, kTop = 50, kBottom = 70;
const cv::Scalar kInk(30, 30, 30), kGrid(225, 225, 225);

std::string fmt(double v) {
  char b[32];
  std::snprintf(b, sizeof b, std::fabs(v) >= 1e4 || (std::fabs(v) < 1e-2 && v != 0) ? "%.2g" : "%.3g", v);
  return b;
}

void text(cv::Mat& img, const std::string& s, cv::Point p, double scale = 0.5, int align = 0) {
  int base = 0;
  const cv::Size sz = cv::getTextSize(s, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &base);
  if (align == 1) p.x -= sz.width / 2;
  if (align == 2) p.x -= sz.width;
  cv::putText(img, s, p, cv::FONT_HERSHEY_SIMPLEX, scale, kInk, 1, cv::LINE_AA);
}

void vertical_text(cv::Mat& img, const std::string& s, cv::Point centre) {
  int base = 0;
  const cv::Size sz = cv::getTextSize(s, cv::FONT_HERSHEY_SIMPLEX, 0.5, 1, &base);
  cv::Mat t(sz.height + base + 4, sz.width + 4, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::putText(t, s, cv::Point(2, sz.height + 2), cv::FONT_HERSHEY_SIMPLEX, 0.5, kInk, 1, cv::LINE_AA);
  cv::Mat r;
  cv::rotate(t, r, cv::ROTATE_90_COUNTERCLOCKWISE);
  const cv::Rect roi(centre.x - r.cols / 2, centre.y - r.rows / 2, r.cols, r.rows);
  r.copyTo(img(roi & cv::Rect(0, 0, img.cols, img.rows)));
}

// "Nice" tick positions covering [lo, hi].
std::vector<double> ticks(double lo, double hi, int n = 6) {
  const double span = hi - lo;
  if (!(span > 0)) return {lo};
  const double raw = span / n, mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double step = raw / mag < 1.5 ? mag : raw / mag < 3.5 ? 2 * mag : raw / mag < 7.5 ? 5 * mag : 10 * mag;
  std::vector<double> t;
  for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * span; v += step) t.push_back(std::fabs(v) < 1e-12 * span ? 0 : v);
  return t;
}

void axes(cv::Mat& img, const std::string& title, const std::string& xl, const std::string& yl, double x0, double x1,
          double y0, double y1, int right) {
  const int pw = img.cols - kLeft - right, ph = img.rows - kTop - kBottom;
  auto X = [&](double x) { return kLeft + static_cast<int>(std::lround((x - x0) / (x1 - x0) * pw)); };
  auto Y = [&](double y) { return kTop + ph - static_cast<int>(std::lround((y - y0) / (y1 - y0) * ph)); };
  for (double t : ticks(x0, x1)) {
    cv::line(img, {X(t), kTop}, {X(t), kTop + ph}, kGrid, 1);
    text(img, fmt(t), {X(t), kTop + ph + 20}, 0.45, 1);
  }
  for (double t : ticks(y0, y1)) {
    cv::line(img, {kLeft, Y(t)}, {kLeft + pw, Y(t)}, kGrid, 1);
    text(img, fmt(t), {kLeft - 8, Y(t) + 5}, 0.45, 2);
  }
  cv::rectangle(img, {kLeft, kTop}, {kLeft + pw, kTop + ph}, kInk, 1);
  text(img, title, {img.cols / 2, 30}, 0.6, 1);
  text(img, xl, {kLeft + pw / 2, img.rows - 20}, 0.5, 1);
  vertical_text(img, yl, {22, kTop + ph / 2});
}
}  // namespace

cv::Mat line_plot(const std::string& title, const std::string& xlabel, const std::string& ylabel,
                  const std::vector<Series>& series, const std::vector<std::pair<double, std::string>>& marks) {
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  for (const Series& s : series)
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.y[i])) continue;
      x0 = std::min(x0, s.x[i]);
      x1 = std::max(x1, s.x[i]);
      y0 = std::min(y0, s.y[i]);
      y1 = std::max(y1, s.y[i]);
    }
  if (!(x1 > x0)) x1 = x0 + 1;
  if (!(y1 > y0)) y1 = y0 + 1;
  const double pad = 0.05 * (y1 - y0);
  y0 -= pad;
  y1 += pad;
  cv::Mat img(kH, kW, CV_8UC3, cv::Scalar(255, 255, 255));
  axes(img, title, xlabel, ylabel, x0, x1, y0, y1, kRight);
  const int pw = kW - kLeft - kRight, ph = kH - kTop - kBottom;
  auto P = [&](double x, double y) {
    return cv::Point(kLeft + static_cast<int>(std::lround((x - x0) / (x1 - x0) * pw)),
                     kTop + ph - static_cast<int>(std::lround((y - y0) / (y1 - y0) * ph)));
  };
  if (y0 < 0 && y1 > 0) cv::line(img, P(x0, 0), P(x1, 0), cv::Scalar(150, 150, 150), 1);
  for (const Series& s : series)
    for (std::size_t i = 1; i < s.x.size(); ++i)
      if (std::isfinite(s.y[i]) && std::isfinite(s.y[i - 1]))
        cv::line(img, P(s.x[i - 1], s.y[i - 1]), P(s.x[i], s.y[i]), s.colour, 2, cv::LINE_AA);
  int k = 0;
  for (const auto& [x, label] : marks) {
    const cv::Point a = P(x, y1), b = P(x, y0);
    for (int y = a.y; y < b.y; y += 10) cv::line(img, {a.x, y}, {a.x, std::min(y + 5, b.y)}, cv::Scalar(40, 40, 200), 1);
    text(img, label, {a.x + 4, a.y + 16 + 16 * (k++ % 3)}, 0.45);
  }
  return img;
}

cv::Mat heat_map(const std::string& title, const std::string& xlabel, const std::string& ylabel, const cv::Mat& z,
                 double x0, double x1, double y0, double y1,
                 const std::vector<std::pair<cv::Point2d, std::string>>& points) {
  const int bar = 110;
  cv::Mat img(kH + 140, kW - 100, CV_8UC3, cv::Scalar(255, 255, 255));
  const int pw = img.cols - kLeft - bar, ph = img.rows - kTop - kBottom;
  double lo, hi;
  cv::minMaxLoc(z, &lo, &hi);
  cv::Mat z8;
  z.convertTo(z8, CV_8U, hi > lo ? 255.0 / (hi - lo) : 1.0, hi > lo ? -lo * 255.0 / (hi - lo) : 0.0);
  cv::Mat flipped, colour, scaled;
  cv::flip(z8, flipped, 0);  // row 0 of z is y0: draw it at the bottom
  cv::applyColorMap(flipped, colour, cv::COLORMAP_VIRIDIS);
  cv::resize(colour, scaled, cv::Size(pw, ph), 0, 0, cv::INTER_NEAREST);
  scaled.copyTo(img(cv::Rect(kLeft, kTop, pw, ph)));
  axes(img, title, xlabel, ylabel, x0, x1, y0, y1, bar);
  // colour bar
  cv::Mat ramp(256, 1, CV_8U);
  for (int i = 0; i < 256; ++i) ramp.at<std::uint8_t>(i) = static_cast<std::uint8_t>(255 - i);
  cv::Mat rc, rs;
  cv::applyColorMap(ramp, rc, cv::COLORMAP_VIRIDIS);
  cv::resize(rc, rs, cv::Size(20, ph), 0, 0, cv::INTER_LINEAR);
  const int bx = kLeft + pw + 20;
  rs.copyTo(img(cv::Rect(bx, kTop, 20, ph)));
  cv::rectangle(img, {bx, kTop}, {bx + 20, kTop + ph}, kInk, 1);
  text(img, fmt(hi), {bx + 24, kTop + 10}, 0.45);
  text(img, fmt(lo), {bx + 24, kTop + ph}, 0.45);
  for (const auto& [p, label] : points) {
    const cv::Point c(kLeft + static_cast<int>((p.x - x0) / (x1 - x0) * pw), kTop + ph - static_cast<int>((p.y - y0) / (y1 - y0) * ph));
    cv::drawMarker(img, c, cv::Scalar(255, 255, 255), cv::MARKER_TILTED_CROSS, 16, 3);
    cv::drawMarker(img, c, cv::Scalar(0, 0, 220), cv::MARKER_TILTED_CROSS, 14, 2);
    text(img, label, c + cv::Point(10, -8), 0.45);
  }
  return img;
}

void save(const std::string& path, const cv::Mat& img) {
  if (!cv::imwrite(path, img)) throw std::runtime_error(path + ": cannot write figure");
}

}  // namespace phomo::fig
