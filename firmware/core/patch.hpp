// Photometric moments of the taught patch: the moments of the current image over the part of
// the target plane the taught image shows, carried into the frame by the homography alignment
// (homography.hpp), and six visual features of them that pin the pose down.
//
// Why the patch. The moments of a whole image drop a border term: at the image's edge, scene
// enters and leaves the view, and the interaction matrix of the zero-border derivation holds
// only as far as the weight hides that (thesis 3.2). Over a region R(t) that moves with the
// scene, the transport theorem gives d/dt int_R f = int_R df/dt + (border flux of f), and the
// flux cancels the term that integration by parts leaves: the zero-border L_mpq holds
// exactly, for every moment, with no weight. The alignment gives that region: the taught
// image's rectangle mapped by G (desired -> current normalized coordinates).
//
// The sums are taken on the taught level's grid, by the change of variables x = g(u),
// g(u) = (G u~)_xy / (G u~)_z, dx = det G / (G u~)_z^3 du:
//   m_pq = sum_u x^p y^q I_n(u) det G / w(u)^3 du,   x, y = g(u), w(u) = (G u~)_z
// I_n(u) = (I(g(u)) - c3) / (c0 + c1 u_x + c2 u_y): the frame's level sampled at g(u)
// (bilinear) with the alignment's light model undone (a gain, a gradient, a bias between
// teach and servo change no feature); a taught pixel that lands outside the frame takes its
// taught value T(u) (the scene's brightness where the camera does not see it). Near the goal
// every sample is measured; at G = I the sums are the taught image's own.
//
// The features (a 6-DOF set whose rows separate at the goal):
//   xn, yn, an  the centroid and area of the whole patch (thesis 2.59): an = Z* sqrt(a* / a)
//   tx = (a_right - a_left) / a,  ty = (a_bottom - a_top) / a
//               a_*: m00 of the patch's halves (u_x >= 0 / < 0, u_y >= 0 / < 0): the
//               perspective of a tilted plane makes one half's image larger (1/Z = A x + B y
//               + C: area density (A x + B y + C)^3), a translation parallel to the plane
//               does not: tx, ty read the tilt (wx, wy) apart from the shift (vx, vy)
//   alpha       the patch's orientation (thesis 2.115), defined on any texture: the taught
//               rectangle's own anisotropy (16 : 9 for 4 : 3) is in its moments
// and L from the exact L_mpq of each physical region (interaction.hpp, no weight) for the
// current plane (the alignment's: n = R e3, d = Z* + n.t in the current frame).
#pragma once

#include "features.hpp"
#include "homography.hpp"
#include "interaction.hpp"

namespace phomo {

// The features use moments of order <= 2 (m00, m10, m01 of the halves), whose L needs order <= 3
// (interaction.hpp: one order more without a weight).
constexpr int kPatchOrder = 3;
constexpr int kPatchMoments = moment_count(kPatchOrder);  // 10

struct PatchSums {
  double m[kPatchMoments] = {};  // the whole patch's raw moments, current normalized coordinates
  // m00, m10, m01 of the patch's four quarters: 0 left-top, 1 right-top, 2 left-bottom,
  // 3 right-bottom (left: u_x < 0, top: u_y < 0)
  double quarter[4][3] = {};
  long samples = 0;  // taught pixels summed
  long in_view = 0;  // of them, those in the frame
  long occluded = 0; // of those, the ones beyond the cut or clipped (they took T, like those out of view)
  bool ok = false;   // every sample in front of the camera, the sums finite, m00 > 0
};

// The sums at G and photo (HomographyResult's) over the taught level `level` against the
// frame's level of the same index (after prepare_homography_frame). cut: the alignment's robust
// cut (HomographyResult::cut): a sample seen with |compensated error| (I - (c0 + c1 u_x + c2 u_y)
// T - c3) / c0 at least this is what the taught image and the light do not explain (an occluder)
// and takes T(u) like a sample out of view; INFINITY: every sample seen is measured. So does a
// sample clipped (black or white) in the frame or in the taught image: it tells nothing of the
// light (the alignment leaves the same pixels out).
// Allocation-free.
PatchSums patch_sums(const HomographyModel& model, const HomographyData& data, int level,
                     const Eigen::Matrix3d& G, const double photo[4], double cut = INFINITY);

// The plain definition: one sample at a time, every moment by pow(); the independent
// reference the kernel is tested against.
PatchSums reference_patch_sums(const HomographyModel& model, const HomographyData& data, int level,
                               const Eigen::Matrix3d& G, const double photo[4], double cut = INFINITY);

struct PatchModel {
  InteractionModel interaction;  // no weight, moments of order <= kPatchOrder: L of order <= 2
  InteractionModel area;         // no weight, order <= 1: L of m00
  FeatureParams params;          // the 4-DOF set (xn, yn, an, alpha) with a* and alpha's branch
  int level = 0;
};
// a_star, alpha_ref: from the taught sums (make_servo_model); z_star the goal depth.
PatchModel make_patch_model(double z_star, int level);

// s = (xn, yn, an, tx, ty, alpha) and L (6 x 6) from the sums, for the plane in the current frame.
void patch_features(const PatchModel& model, const PatchSums& sums, const Plane& plane, FeatureVector* s,
                    FeatureMatrix* L);
// The 4-DOF task's rows (vx vy vz wz): xn, yn, an, alpha in rows 0-3 (tx, ty read a tilt the
// task does not drive), rows 4 and 5 zero.
void patch_rows_4dof(FeatureVector* s, FeatureMatrix* L);
// The feature names, in order.
const char* patch_feature_name(int i);

// The plane of the alignment in the current frame: n = R e3, d = Z* + n.t of cMc*.
Plane plane_of(const Pose& cMc_star, double z_star);

}  // namespace phomo
