// Small figures drawn with OpenCV (the tools stay C++-only): line plots with axes, ticks,
// labels and markers, and heat maps with a colour bar. The host package makes the
// report-grade figures with matplotlib.
#pragma once

#include <string>
#include <vector>
#include <opencv2/core.hpp>

namespace phomo::fig {

struct Series {
  std::vector<double> x, y;
  cv::Scalar colour{200, 80, 20};
};

// Line plot; `marks` are x positions drawn as vertical dashed lines with their labels.
cv::Mat line_plot(const std::string& title, const std::string& xlabel, const std::string& ylabel,
                  const std::vector<Series>& series, const std::vector<std::pair<double, std::string>>& marks = {});

// Heat map of z (rows along y, columns along x) over [x0, x1] x [y0, y1], with a colour
// bar and optional marked points.
cv::Mat heat_map(const std::string& title, const std::string& xlabel, const std::string& ylabel,
                 const cv::Mat& z, double x0, double x1, double y0, double y1,
                 const std::vector<std::pair<cv::Point2d, std::string>>& points = {});

void save(const std::string& path, const cv::Mat& img);

}  // namespace phomo::fig
