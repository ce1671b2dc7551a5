// The luminance baseline (pure photometric visual servoing, thesis 1.86-1.92): the
// feature is every (or every k-th) pixel's intensity, L_I = -[Ix Iy] L_x(x, y, Z) with
// image gradients in normalized units (Ix = fx dI/du), and the camera twist is
//   Gauss-Newton:         v = -lambda H^-1 L^T (I - I*),              H = L^T L
//   Levenberg-Marquardt:  v = -lambda (H + mu diag H)^-1 L^T (I - I*).
// L with the current image's gradients ("current") or the desired image's ("desired",
// whose H is constant and built once). Depth from a plane 1/Z = A x + B y + C (Z* when
// no better estimate).
#pragma once

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <vector>

#include "camera.hpp"
#include "image.hpp"
#include "interaction.hpp"
#include "moments.hpp"

namespace phomo {

enum class LuminanceLaw { gauss_newton = 0, levenberg_marquardt = 1 };

struct LuminanceParams {
  LuminanceLaw law = LuminanceLaw::gauss_newton;
  bool desired_L = false;  // L from the desired image (constant H) instead of the current
  double mu = 0.01;        // Levenberg-Marquardt damping
  int step = 1;            // use every step-th pixel in u and v
  // Pyramid level: the images are averaged over scale x scale blocks before anything else
  // (a coarser, smoother cost with a wider basin); the camera becomes the coarse one,
  // fx / scale and the principal point at the block centres.
  int scale = 1;
};

// The image in [0, 1] averaged over k x k blocks into a W x H buffer, W = width / k and
// H = height / k (the last partial row and column dropped; k = 1: the image as is).
// Every pixel of the used blocks is read once, a row at a time. Allocation-free.
void image_to_level(const ImageView& img, int k, double* out, int W, int H);

// The camera of images averaged over k x k blocks (the last partial row and column dropped):
// the centre of block i is full-resolution pixel k i + (k - 1) / 2.
Intrinsics coarse_camera(const Intrinsics& full, int k);

using Matrix6d = Eigen::Matrix<double, 6, 6>;

struct LuminanceModel {
  Intrinsics full;              // the camera of the images it is given
  Intrinsics camera;            // the camera of the level it works on (full when scale 1)
  LuminanceParams params;
  Plane desired_plane;          // the plane the desired L and H use (Z*)
  std::vector<double> desired;  // I* in [0, 1], width x height
  std::vector<double> x, y;     // normalized coordinates of columns and rows
  Matrix6d H_star = Matrix6d::Zero();  // L*^T L*, for desired_L
  int pixels = 0;                      // pixels used per frame
};

struct LuminanceData {
  std::vector<double> current;  // I in [0, 1], width x height of the level
};

struct LuminanceResult {
  Eigen::Matrix<double, 6, 1> gradient = Eigen::Matrix<double, 6, 1>::Zero();  // L^T e
  Matrix6d H = Matrix6d::Zero();
  double ssd = 0;  // mean (I - I*)^2 over the used pixels, 0-255 scale
};

// The desired image is copied (any pixel type/stride). Throws on a size mismatch.
LuminanceModel make_luminance_model(const Intrinsics& camera, const LuminanceParams& params,
                                    const ImageView& desired, const Plane& desired_plane);
LuminanceData make_luminance_data(const LuminanceModel& model);

// H and L^T e for the image (plane used with current L). Allocation-free.
MomentStatus luminance_terms(const LuminanceModel& model, LuminanceData& data, const ImageView& image,
                             const Plane& plane, LuminanceResult* out);

// v = -gain (H [+ mu diag H])^-1 L^T e with the law of the model, over the n controlled
// twist components cols[0..n) (the rows and columns of H and L^T e of those components;
// the others are zero: a 4-DOF task solves the 4 x 4 system of vx, vy, vz, wz). Condition
// of the solved n x n matrix. Above max_condition the solve is damped (mu = smax /
// max_condition, as control_step does): the gain of every direction stays bounded.
Eigen::Matrix<double, 6, 1> luminance_twist(const LuminanceModel& model, const LuminanceResult& r, double gain,
                                            const std::array<int, 6>& cols, int n, double* condition,
                                            double max_condition = INFINITY);

// Reference implementation of luminance_terms with explicit 6-vectors per pixel (tests).
void luminance_terms_reference(const LuminanceModel& model, const ImageView& image, const Plane& plane,
                               LuminanceResult* out);

}  // namespace phomo
