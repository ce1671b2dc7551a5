#include "camera.hpp"

#include <algorithm>
#include <cmath>

namespace phomo {

double Intrinsics::x_extent() const {
  return std::max(std::fabs(x_of_u(0)), std::fabs(x_of_u(width - 1)));
}

double Intrinsics::y_extent() const {
  return std::max(std::fabs(y_of_v(0)), std::fabs(y_of_v(height - 1)));
}

double Intrinsics::r_border() const {
  // The closest border line to the optical axis bounds the disc that stays inside.
  const double dx = std::min(std::fabs(x_of_u(0)), std::fabs(x_of_u(width - 1)));
  const double dy = std::min(std::fabs(y_of_v(0)), std::fabs(y_of_v(height - 1)));
  return std::min(dx, dy);
}

double Intrinsics::r_corner() const { return std::hypot(x_extent(), y_extent()); }

Intrinsics intrinsics_from_fovy(int width, int height, double fovy_deg) {
  Intrinsics k;
  k.width = width;
  k.height = height;
  const double half = 0.5 * fovy_deg * M_PI / 180.0;
  k.fy = 0.5 * height / std::tan(half);
  k.fx = k.fy;
  k.cx = 0.5 * (width - 1);
  k.cy = 0.5 * (height - 1);
  return k;
}

}  // namespace phomo
