// Pinhole intrinsics and the pixel <-> normalized-coordinate convention used everywhere.
//
// Pixel (u, v): u = column, v = row, integer pixel centres (pixel (0,0) is centred at
// u = 0, v = 0). Normalized coordinates x = (u - cx)/fx, y = (v - cy)/fy in the vision
// frame (x right, y down, z forward). One pixel covers D = 1/(fx*fy) in normalized units.
#pragma once

namespace phomo {

struct Intrinsics {
  int width = 0;
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;

  double x_of_u(double u) const { return (u - cx) / fx; }
  double y_of_v(double v) const { return (v - cy) / fy; }
  double u_of_x(double x) const { return cx + fx * x; }
  double v_of_y(double y) const { return cy + fy * y; }
  double pixel_area() const { return 1.0 / (fx * fy); }
  // Largest |x|, |y| and r over the pixel centres of the image.
  double x_extent() const;
  double y_extent() const;
  double r_border() const;  // smallest r on the image border (inscribed radius)
  double r_corner() const;  // largest r over the pixel centres
  bool valid() const {
    return width > 0 && height > 0 && fx > 0 && fy > 0;
  }
};

// The intrinsics of a renderer with a vertical field of view (degrees) and square pixels,
// principal point at the image centre with integer pixel centres: ((W-1)/2, (H-1)/2).
Intrinsics intrinsics_from_fovy(int width, int height, double fovy_deg);

}  // namespace phomo
