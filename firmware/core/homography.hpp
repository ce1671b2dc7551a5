// Dense alignment of the taught image to the current one by the homography of the target
// plane, and the camera displacement it implies: a direct method (every pixel of the
// taught image, no feature detected, matched or tracked) whose result is a pose, so that
// the law can be position-based and its basin is that of the image registration, not of a
// linearized image error.
//
// With X_c = R X_c* + t (the desired camera frame c* seen from the current one) and the
// target plane n*^T X_c* = d* in the desired frame, a point of the plane satisfies
//   X_c = (R + t n*^T / d*) X_c*,   so   x_c ~ G x_c*,   G = R + t n*^T / d*
// in normalized coordinates. phomo teaches a parallel plane at Z* (n* = e3, d* = Z*):
// G's first two columns are those of R, the third R e3 + t / Z* (decompose_homography).
//
// The registration (inverse compositional Gauss-Newton, Baker & Matthews 2004, on the
// eight parameters of G - I with G(2,2) fixed) runs coarse to fine on a pyramid of 2 x 2
// block averages smoothed by a [1 2 1] filter, over the taught pixels that land inside the
// current image. The steepest-descent images of the taught image are built once; the
// Hessian is summed over the pixels in view on a level's first iteration. Each frame starts
// from the previous frame's G; a first frame (or one after a failure) is acquired by a
// search at the coarsest level over rotations about the optical axis (up to
// acquisition_max_rotation) and shifts (up to acquisition_range, then beyond while min_overlap
// allows), its best candidates
// refined coarse to fine until one fits the finest level (docs/method.md).
//
// Light changes between teach and servo: the frame is modelled as
//   I(G x) = (c0 + c1 x + c2 y) T(x) + c3
// (a gain, a gain gradient across the view, a bias; x, y normalized coordinates of the taught
// pixel), the four coefficients fitted in closed form on every pass over the pixels and the
// geometry fitted to the compensated error (I - (c0 + c1 x + c2 y) T - c3) / c0. Residuals are
// in the taught image's units (divided by c0), so a residual threshold means the same in any
// light, and a frame uncorrelated with the taught image cannot score well by a gain near 0.
//
// Pixels the taught image and the light do not explain (an occluder, a reflection, a changed
// part of the scene) are left out by robust weights (Tukey's biweight at a scale from the
// median absolute error of the previous pass): they neither move the pose nor the light.
//
// A fit is trusted only when verified by a measure it did not minimise: the finest level's
// taught pixels are split into cells, and in each textured cell in view the zero-mean
// normalized cross-correlation of T(x) and I(G x) is taken. A mirrored, occluded, outline-
// locked or wrong fit leaves cells uncorrelated; the right one correlates in every cell, in
// any light (ZNCC is invariant to a gain and a bias per cell).
//
// A clipped pixel (at the type's black or white, in the frame or the taught image) tells
// nothing of the light or the geometry: the level pixels whose support is more than 10 %
// clipped are left out of every sum (they still count as in view).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <vector>

#include "camera.hpp"
#include "image.hpp"
#include "moments.hpp"
#include "pose.hpp"

namespace phomo {

struct HomographyParams {
  int coarsest_width = 24;    // the coarsest level is the first at most this wide
  int finest_width = 320;     // the finest level used: the first at most this wide (0: full resolution)
  int iterations = 15;        // Gauss-Newton iterations per level, at most
  double tolerance = 0.01;    // a level stops once an update moves no image corner by more than this (level pixels)
  int acquisition_starts = 18;  // rotations about the optical axis tried on acquisition (360 / n apart) ...
  double acquisition_max_rotation = M_PI / 2;  // ... up to this from the taught orientation (rad)
  // with shifts in x and y of up to this (normalized units: 0.4 is 22 deg of view), one
  // coarsest-level pixel apart
  double acquisition_range = 0.4;
  // When no candidate within acquisition_range fits, the search goes on over the shifts beyond
  // it, out to where min_overlap of the taught pixels can stay in view (a frame that sees half
  // the taught view), as a stage of its own after the moment candidates: what the near search
  // acquires is acquired as without it.
  bool acquisition_widen = true;
  // Before it, when nothing fitted verified, the near shifts at the rotations halfway between
  // acquisition_starts' (a sparse texture turned between two of them).
  bool acquisition_half_turns = true;
  // and scales (the camera nearer or farther than taught) up to this factor either way,
  // acquisition_scale_steps per factor of 2 (2: 0.5, 0.71, 1, 1.41, 2); 1: no scale search
  double acquisition_max_scale = 2.0;
  int acquisition_scale_steps = 2;
  // The search also starts from the affine maps that carry the taught image's intensity
  // centroid and covariance onto the frame's, at this many rotations (360 / n apart, within
  // acquisition_max_rotation): the covariances fix the map up to a rotation. On a target wholly
  // in view on a plain background (the thesis's zero border assumption) one of them is near the
  // answer at any scale and shift, where the grid stops at acquisition_max_scale and
  // acquisition_range. 0: none.
  int acquisition_moment_starts = 36;
  double min_overlap = 0.3;   // fraction of the taught pixels in view below which the alignment fails
  // An alignment whose residual (RMS, 0-255) at the finest level exceeds this is not
  // trusted: the next frame is acquired afresh.
  double max_residual = 40.0;
  // On acquisition, the coarsest level's best starts are refined in turn until one ends
  // with a residual (RMS, 0-255) below this at the finest level.
  double accept_residual = 3.0;
  // The photometric model of the frame against the taught image: 0 none (I = T), 1 gain and
  // bias, 2 gain, bias and a gain gradient across the view (default).
  int photometric = 2;
  // A fitted gain outside [1 / max_gain, max_gain], or a gradient that changes the gain by
  // more than max_gradient (relative) at the level's image corners, is not a change of
  // light: the alignment is not trusted.
  double max_gain = 4.0;
  double max_gradient = 0.5;
  // Verification: verify_cells x verify_cells cells of the finest level; a cell is textured
  // when the std of T in it is at least verify_texture (0-255) and in view when at least half
  // of its pixels are; it agrees when the ZNCC of T and I(G x) in it is at least verify_zncc.
  // The alignment is verified when at least verify_fraction of the textured cells in view
  // (and at least 3 of them) agree. verify_cells 0: no verification.
  // A disagreeing cell with more than a tenth of its pixels left out by the robust weights
  // is occluded and not judged, up to verify_occluded of the textured cells (beyond: not
  // verified), and each such cell asks one more agreeing cell than the 3.
  int verify_cells = 6;
  double verify_texture = 2.0;
  double verify_zncc = 0.6;
  double verify_fraction = 0.9;
  double verify_occluded = 1.0 / 3.0;
  // Robust weights (Tukey's biweight) at robust x sigma, sigma 1.4826 x the median absolute
  // compensated error of the previous pass, at least robust_floor (0-255): pixels that the
  // taught image and the light do not explain (an occluder, a change of the scene) are left
  // out of the pose and of the light. robust 0: every pixel weighs 1.
  double robust = 4.685;
  double robust_floor = 1.0;
  // Matched: the views agree as far as the images' noise tells, the residual at most
  // match_noise x the residual their noise alone leaves (noise_residual) plus match_residual
  // (0-255: what rendering, interpolation and the light model leave between two clean images).
  // The right alignment near the goal is matched; a fit a period off on a periodic target, or
  // onto a changed scene, verifies cell by cell but is not (the views differ brick by brick).
  // CONVERGED requires it.
  double match_noise = 1.5;
  double match_residual = 1.0;
};

constexpr int kMaxVerifyCells = 8;
// While nothing is found, the search's costly stages run on one first frame in this many (a view
// that held nothing a moment ago seldom holds it now: a camera held by a fault sees the same view;
// studies' held starts ran 600 full searches of 1 s each)
constexpr int kFullSearchEvery = 8;
// A level pixel is clipped when more than this fraction of its support is (the finest level:
// any; coarser: half), in the frame or in the taught image.
constexpr double kMaxClippedFinest = 0.0, kMaxClippedCoarse = 0.5;

struct HomographyLevel {
  Intrinsics camera;   // the camera of the level
  int k = 1;           // block size relative to full resolution
  int index = 0;       // 0: the finest level
  std::vector<double> desired;  // T, smoothed, in [0, 1]
  std::vector<double> x, y;     // normalized coordinates of columns and rows
  // desired and x in single precision for the pass's float lanes, each padded with 8 zeros (a
  // row's last group of lanes reads past its end)
  std::vector<float> desired_f, xf;
  // steepest-descent images in single precision (they set the step's direction, not its fixed
  // point: the error is exact, in double; half the bytes are half the memory a frame streams
  // through, and locks): per interior row, sd_stride pixels (the interior ones, padded with zeros
  // to a multiple of 8 for the kernel's lanes) in groups of 8, each group's 8 parameters' 8 values
  // in turn (the kernel reads a group's 64 from one address)
  std::vector<float> sd;
  int sd_stride = 0;
  // where parameter i's value of interior pixel (u, v) (1 <= u < width - 1, 1 <= v < height - 1) is in sd
  std::size_t sd_index(int u, int v, int i) const {
    return static_cast<std::size_t>(v - 1) * 8 * sd_stride + static_cast<std::size_t>((u - 1) / 8) * 64 +
           static_cast<std::size_t>(i) * 8 + static_cast<std::size_t>((u - 1) % 8);
  }
  // the template Hessian: sum of SD^T SD over every interior pixel (the upper triangle, row by
  // row); an unweighted pass takes it less the pixels it does not use
  double hessian[36] = {};
  // the clipped fraction of the taught pixel's support (single precision, padded with 8 zeros as
  // desired_f). Compared with 0 at the finest level (exact in float) and with 0.5 above it, where
  // a fraction smoothed over several levels can round: only one within 3e-8 of 0.5 reads otherwise
  std::vector<float> clipped;
};

// An image's intensity moments above its dark floor (the 5th percentile plus three times its
// smoothed noise), in normalized coordinates: mass, centroid, covariance (acquisition's moment
// candidates). ok: mass enough for a covariance (at least 16 pixels' worth, positive definite).
struct IntensitySpread {
  double mass = 0, xg = 0, yg = 0, sxx = 0, sxy = 0, syy = 0;
  bool ok = false;
};
IntensitySpread intensity_spread(const double* image, const Intrinsics& camera, double noise);

struct HomographyModel {
  Intrinsics full;
  HomographyParams params;
  double z_star = 1.0;
  std::vector<HomographyLevel> levels;  // finest first
  double noise = NAN;  // the taught image's noise std at the finest level before smoothing (0-1; NaN: none estimated)
  IntensitySpread spread;  // the taught finest level's (acquisition_moment_starts)
  // The taught view matches itself elsewhere (homography_self_match, set by the caller that ran
  // it: the controller, studies): a rest there cannot be told from the goal by the images, so
  // CONVERGED is never claimed (false: not found, or not checked).
  bool ambiguous = false;
};

// How a tracked frame (HomographyData::valid) is aligned: from a start near the finest
// levels and, when that does not verify, coarse to fine from the top from the same start
// (whole: both, the default); the near start alone, leaving the run from the top to the caller
// when it is needed (near: HomographyData::retry set, the levels kept prepared, the result not
// ok); or the run from the top alone (from_top). The controller runs the near start on the
// frame path and the run from the top beside it (firmware/app/acquirer.hpp).
//
// The near stage is bounded: its run from three levels up stops once its passes, the finest-level
// start's included, have gone through kNearBudgetPixels level pixels (retry_near set: the caller runs the rest,
// stage rest: that run in full, then from the top when needed, from the same start: what whole
// computes after a finest-level start that failed, bit for bit).
enum class TrackStage { whole = 0, near = 1, from_top = 2, rest = 3 };
// the near stage's budget, in pixels of its passes (the finest-level start's and the run's from
// three levels up): 8 plain passes over the default's finest level at 640 x 480 (320 x 240); a
// time budget in effect (a pass costs its pixels, a weighted one that sums the Hessian
// kHessianPassCost times them), whatever the camera's size
constexpr double kNearBudgetPixels = 8.0 * 320 * 240;
constexpr double kHessianPassCost = 2.3;

// A taught pixel on the search's grid of shifts at one scale and rotation (align_homography's
// acquisition): the shifts (i, j) of whole frame pixels that keep it in view, i in [ilo, ihi] and
// j in [jlo, jhi], and its place at shift 0 (top-left pixel col, row of its bilinear support and
// the weights fu, fv, the same at every shift).
struct ShiftPixel {
  int ilo = 0, ihi = -1, jlo = 0, jhi = -1, col = 0, row = 0;
  float fu = 0, fv = 0;
};

struct HomographyData {
  std::vector<std::vector<double>> current;  // per level, smoothed
  std::vector<double> scratch;               // the finest level before smoothing
  std::vector<std::vector<double>> clipped;  // per level: the clipped fraction of the frame's supports
  // the pass's copies in single precision: current, and the worst clipped fraction of each pixel's
  // 2 x 2 neighbourhood (its bilinear support) stored at its top-left pixel (built when clipped);
  // each level's pixels start a row and two groups of lanes into its buffer, with as many zeros
  // after them (the search's rows of shifts read lanes that far beyond a level's edges)
  std::vector<std::vector<float>> current_f, clipped4_f;
  // the search's grid: every interior pixel of the largest taught level it searches on, and the
  // taught sums' differences along its widest row of shifts
  std::vector<ShiftPixel> shift_pixels;
  std::vector<double> shift_diff;
  bool unclipped = false;                    // the frame has no clipped pixel (clipped not built: all zero)
  Eigen::Matrix3d G = Eigen::Matrix3d::Identity();  // the last alignment (desired -> current)
  double photo[4] = {1, 0, 0, 0};            // its photometric coefficients (c0, c1, c2, c3)
  bool valid = false;                        // G is a trusted start for the next frame
  // the alignment of the frame before G's, when both were tracked (tracked): the next frame's
  // start continues their motion
  Eigen::Matrix3d G_before = Eigen::Matrix3d::Identity();
  bool tracked = false;
  // first-frame searches in a row that found nothing, modulo kFullSearchEvery: the search's later
  // stages (the half turns, the widened shifts) run when it is 0
  int failed_searches = 0;
  bool prepared = false;                     // current and clipped hold a frame not yet aligned
  double noise = NAN;                        // that frame's noise (0-1; prepare_homography_frame)
  TrackStage stage = TrackStage::whole;      // how a tracked frame is aligned (set by the caller)
  bool retry = false;                        // stage near: the frame is to be run from the top
  bool retry_near = false;                   // ... and its run from three levels up too (over the budget)
  // the search keeps no fit within kSelfMatchPixels of the identity (homography_self_match)
  bool self_match = false;
};

struct HomographyResult {
  Eigen::Matrix3d G = Eigen::Matrix3d::Identity();
  // RMS of the compensated error (I(G x) - (c0 + c1 x + c2 y) T(x) - c3) / c0 over the pixels
  // in view at the finest level, 0-255 scale of the taught image
  double residual = 0;
  double overlap = 0;    // fraction of the finest level's taught pixels in view
  // the photometric coefficients: c0 gain, c1 and c2 its gradient in x and y (per normalized
  // unit), c3 bias (0-1 scale: 255 c3 gray levels)
  double photo[4] = {1, 0, 0, 0};
  int cells_textured = 0;  // textured cells in view at the finest level
  int cells_agreeing = 0;  // of them, those whose ZNCC reaches verify_zncc
  int cells_occluded = 0;  // of the others, those largely left out by the robust weights
  double outliers = 0;     // the fraction of the finest level's pixels used left out by the robust weights
  // the robust weights' cut of the pass judged (|compensated error|, 0-1 scale): a pixel beyond it
  // is not explained by the taught image and the light (an occluder); INFINITY: unweighted
  double cut = INFINITY;
  double min_zncc = 0;     // the lowest ZNCC of a textured cell in view (1 when there is none)
  // The frame's noise std at the finest level before smoothing (0-255, Immerkaer's estimate;
  // NaN when too few unclipped pixels), and the residual that the two images' noise alone
  // leaves after the levels' smoothing (0-255): what the right alignment scores, near the goal.
  double noise = NAN;
  double noise_residual = NAN;
  bool matched = false;    // ok, and the residual within what noise explains (HomographyParams::match_noise)
  bool verified = false;   // the verification passed (or verify_cells is 0)
  int iterations = 0;    // Gauss-Newton iterations over all levels (acquisition included)
  // stage near: the budget its passes spent (level pixels, a weighted pass that sums the Hessian
  // counted kHessianPassCost times): at most kNearBudgetPixels before its last pass; 0 otherwise
  double near_spent = 0;
  bool acquired = false; // this frame started from the acquisition search
  bool flat = false;     // ... and was not searched: nothing in it varies (its finest level's std under 1 grey level)
  bool ok = false;
};

// Levels from the desired image (any pixel type). Throws on a size mismatch or an image
// too small for one level of 8 x 8 pixels.
HomographyModel make_homography_model(const Intrinsics& camera, const HomographyParams& params,
                                      const ImageView& desired, double z_star);
HomographyData make_homography_data(const HomographyModel& model);

// The alignment of the current image. Allocation-free. On failure (overlap, residual,
// photometric coefficients out of bounds, verification, non-finite) ok is false and the next
// frame is acquired afresh.
MomentStatus align_homography(const HomographyModel& model, HomographyData& data, const ImageView& image,
                              HomographyResult* out);

// align_homography in two parts: the frame's levels (bounded work, a millisecond or two at
// the default's 320 pixels), then the alignment on them, which is a search (acquisition) when
// data.valid is false. The parts let the levels be built on the frame path and the search run
// beside it (the controller's acquisition worker) on the same data, with no copy of the frame:
// the result is the same bit for bit. Allocation-free.
MomentStatus prepare_homography_frame(const HomographyModel& model, HomographyData& data, const ImageView& image);
MomentStatus align_prepared_homography(const HomographyModel& model, HomographyData& data, HomographyResult* out);

// The taught view's self-match: the whole first-frame search run on the taught image itself,
// keeping no fit whose corners lie within kSelfMatchPixels finest-level pixels of the identity's.
// A result that is ok is a place elsewhere that verifies as the taught view (a periodic target a
// period off, a symmetric one turned); matched as well, its residual is within what the images'
// noise explains there: a camera resting at that place sees what it sees at the goal, and the
// goal is ambiguous (HomographyModel::ambiguous). Verified but not matched, a rest there is
// held as a goal mismatch. A whole search's cost (tens of ms); allocates: run it once, at start.
// A fit is a place elsewhere only when the view fits worse on the way to it (at kSelfMatchPath - 1
// points between the identity and it: more than twice its residual plus match_residual), not on
// the goal's own basin; the search goes on past fits that are not.
constexpr double kSelfMatchPixels = 2.0;
constexpr int kSelfMatchPath = 8;
HomographyResult homography_self_match(const HomographyModel& model, const ImageView& desired);
// Whether that self-match makes the goal ambiguous: ok, and matched by the frames' own rule once a
// camera's noise is added to it (the self-match's residual and its noise_residual, which is what a
// frame with the taught image's noise leaves, added in quadrature).
bool homography_ambiguous(const HomographyParams& params, const HomographyResult& self_match);
// Both, as a caller runs them at start: the self-match of the taught image, model.ambiguous set
// from it (the controller, studies, the Python binding).
HomographyResult mark_self_match(HomographyModel& model, const ImageView& desired);
// Where a self-match puts the taught image's centre (finest-level pixels from the goal's) and how
// far it turns it (deg).
struct SelfMatchPlace {
  double u = 0, v = 0, rotation_deg = 0;
};
SelfMatchPlace self_match_place(const HomographyModel& model, const HomographyResult& self_match);

// The frame's level `level` as the passes read it (after prepare_homography_frame): in single
// precision, padded (a row and two groups of lanes readable before and after), and its clipped map,
// each pixel's worst clipped fraction over its 2 x 2 bilinear support at its top-left pixel
// (nullptr: nothing in the frame is clipped).
const float* homography_pass_level(const HomographyModel& model, const HomographyData& data, int level);
const float* homography_pass_clip(const HomographyModel& model, const HomographyData& data, int level);

// One pass of the alignment's kernel at a level (the taught level against the frame's
// level of the same index, after prepare_homography_frame): the sums its Gauss-Newton step and
// photometric fit are made of, for tests that check the vectorized kernel against plain loops.
// cut: the robust weights' cut (INFINITY: unweighted, H the template's less the pixels not used);
// probe: beyond counts the pixels used with |compensated error| >= probe (0-1 scale).
struct HomographyPassSums {
  Eigen::Matrix<double, 8, 8> H = Eigen::Matrix<double, 8, 8>::Zero();
  Eigen::Matrix<double, 8, 1> b = Eigen::Matrix<double, 8, 1>::Zero();
  long count = 0, in_view = 0, outliers = 0, beyond = 0;
  double wsum = 0, ii = 0, covered = 0;
  double P[10] = {}, q[4] = {};
};
HomographyPassSums homography_pass(const HomographyModel& model, const HomographyData& data, int level,
                                   const Eigen::Matrix3d& G, const double photo[4], double cut, double probe);
// The same pass with the taught level and the frame's level apart (the search scores a scale on
// two levels), G the taught level's normalized coordinates to the frame level's.
HomographyPassSums homography_pass(const HomographyModel& model, const HomographyData& data, int taught_level,
                                   int frame_level, const Eigen::Matrix3d& G, const double photo[4], double cut,
                                   double probe);
// The search's scores of a grid of shifts at once (the acquisition's candidates at one scale and
// rotation): for every shift (i, j), |i| <= wu, |j| <= wv, row by row (i fastest), the sums of the
// unweighted pass in unit light (the counts, wsum, P, q, ii, covered; H and b left zero) at
// G = [a -b i / fx; b a j / fy; 0 0 1] (fx, fy the frame level's), as homography_pass gives them,
// with outliers set to 1 (a score's pass has none: it marks the shifts summed). ring_u >= 0: the
// widened stage's grid, the shifts |i| <= ring_u and |j| <= ring_v not summed (left all zero).
// (ou, ov): a grid about that shift instead (|i - ou| <= wu, |j - ov| <= wv, no ring), as the
// widened stage's windows around its coarse candidates.
std::vector<HomographyPassSums> homography_shift_sums(const HomographyModel& model, HomographyData& data,
                                                      int taught_level, int frame_level, double a, double b,
                                                      int wu, int wv, int ring_u = -1, int ring_v = -1, int ou = 0,
                                                      int ov = 0);

// cMc* from G = lambda (R + t e3^T / z_star): R's first two columns from the polar
// factor of G's first two, lambda their mean singular value with the sign that puts the
// desired image centre in front of the camera, t = z_star (G e3 / lambda - R e3).
Pose decompose_homography(const Eigen::Matrix3d& G, double z_star);
// The homography of a displacement cMc* for the parallel plane at z_star (tests, tools).
Eigen::Matrix3d homography_of(const Pose& cMc_star, double z_star);

}  // namespace phomo
