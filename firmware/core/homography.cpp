#include "homography.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "luminance.hpp"  // coarse_camera, image_to_level
#include "simd.hpp"      // PHOMO_HOT

namespace phomo {

namespace {

// A level pixel whose support is clipped for more than this fraction is left out: strictly
// at the finest level, where the pose is decided; loosely on the coarser ones, whose wide
// supports would otherwise leave nothing of a partly overexposed view to acquire on.

using Vector8d = Eigen::Matrix<double, 8, 1>;
using Matrix8d = Eigen::Matrix<double, 8, 8>;

// 2 x 2 block averages of a W x H buffer into (W / 2) x (H / 2).
PHOMO_HOT void halve(const double* in, int W, double* out, int w, int h) {
  for (int v = 0; v < h; ++v) {
    const double* a = in + static_cast<std::size_t>(2 * v) * W;
    const double* b = a + W;
    double* o = out + static_cast<std::size_t>(v) * w;
    for (int u = 0; u < w; ++u) o[u] = 0.25 * (a[2 * u] + a[2 * u + 1] + b[2 * u] + b[2 * u + 1]);
  }
}

// Separable [1 2 1] / 4 smoothing, the border replicated. tmp: W x H.
PHOMO_HOT void smooth(const double* in, int W, int H, double* tmp, double* out) {
  for (int v = 0; v < H; ++v) {
    const double* r = in + static_cast<std::size_t>(v) * W;
    double* t = tmp + static_cast<std::size_t>(v) * W;
    t[0] = 0.25 * (r[0] + 2.0 * r[0] + r[W > 1 ? 1 : 0]);
    for (int u = 1; u < W - 1; ++u) t[u] = 0.25 * (r[u - 1] + 2.0 * r[u] + r[u + 1]);
    if (W > 1) t[W - 1] = 0.25 * (r[W - 2] + 2.0 * r[W - 1] + r[W - 1]);
  }
  for (int v = 0; v < H; ++v) {
    const double* a = tmp + static_cast<std::size_t>(v > 0 ? v - 1 : 0) * W;
    const double* c = tmp + static_cast<std::size_t>(v) * W;
    const double* b = tmp + static_cast<std::size_t>(v + 1 < H ? v + 1 : H - 1) * W;
    double* o = out + static_cast<std::size_t>(v) * W;
    for (int u = 0; u < W; ++u) o[u] = 0.25 * (a[u] + 2.0 * c[u] + b[u]);
  }
}

std::size_t pixels(const Intrinsics& c) { return static_cast<std::size_t>(c.width) * c.height; }

// The levels' geometry: the finest at most finest_width wide, then halved down to the
// coarsest at most coarsest_width wide (and at least 8 x 8).
std::vector<std::pair<int, Intrinsics>> level_cameras(const Intrinsics& full, const HomographyParams& p) {
  int k = 1;
  if (p.finest_width > 0)
    while (full.width / k > p.finest_width && full.width / (2 * k) >= 8 && full.height / (2 * k) >= 8) k *= 2;
  std::vector<std::pair<int, Intrinsics>> out;
  out.push_back({k, k == 1 ? full : coarse_camera(full, k)});
  while (full.width / k > p.coarsest_width && full.width / (2 * k) >= 8 && full.height / (2 * k) >= 8) {
    k *= 2;
    out.push_back({k, coarse_camera(full, k)});
  }
  return out;
}

// The pyramid of an image into levels[i] (smoothed); raw and tmp hold the unsmoothed
// level and the filter's pass (sized for the finest level).
// The levels from the finest level's unsmoothed values in raw (overwritten).
void build_levels(const HomographyModel& m, double* raw, double* raw2, double* tmp, std::vector<double>* levels) {
  const Intrinsics& c0 = m.levels[0].camera;
  smooth(raw, c0.width, c0.height, tmp, levels[0].data());
  for (std::size_t l = 1; l < m.levels.size(); ++l) {
    const Intrinsics& p = m.levels[l - 1].camera;
    const Intrinsics& c = m.levels[l].camera;
    halve(raw, p.width, raw2, c.width, c.height);
    std::copy(raw2, raw2 + pixels(c), raw);
    smooth(raw, c.width, c.height, tmp, levels[l].data());
  }
}

// The std of the noise of a level before smoothing (Immerkaer 1996, "Fast noise variance
// estimation": sqrt(pi / 2) / 6 x the mean |I * N| for the Laplacian difference
// N = [1 -2 1; -2 4 -2; 1 -2 1], which cancels planes and first-order texture), over the
// interior pixels whose 3 x 3 window holds no clipped pixel (clipped: the level's smoothed
// clipped fraction, zero exactly when the window is clear): a clipped run is flat, not
// noiseless. Every other row, which estimates as well at half the cost. NaN when fewer than
// kMinNoisePixels count (no estimate: the caller takes none).
constexpr long kMinNoisePixels = 256;
// The std of white noise after the levels' separable [1 2 1] / 4 smoothing, per unit std:
// ((1 + 4 + 1) / 16) per axis, over both.
constexpr double kSmoothedNoise = 6.0 / 16.0;
// (Four columns at a time, each lane its own sum: a single sum in double is a chain of dependent
// additions that the compiler may not reorder, 12 instructions a pixel at the latency of an add.)
PHOMO_HOT double noise_of(const double* I, const double* clipped, int W, int H) {
  Quad sumq = {};
  LQuad nq = {};
  double sum = 0;
  long n = 0;
  for (int v = 1; v < H - 1; v += 2) {
    const double* a = I + static_cast<std::size_t>(v - 1) * W;
    const double* b = a + W;
    const double* c = b + W;
    const double* cl = clipped ? clipped + static_cast<std::size_t>(v) * W : nullptr;
    auto lap = [](const double* r, int u) { return load4(r + u - 1) - 2.0 * load4(r + u) + load4(r + u + 1); };
    int u = 1;
    for (; u + kQuad <= W - 1; u += kQuad) {
      const Quad e = lap(a, u) - 2.0 * lap(b, u) + lap(c, u);
      const LQuad use = cl ? load4(cl + u) == 0.0 : LQuad{} - 1;
      sumq += use ? (e < 0 ? -e : e) : quad(0.0);
      nq -= use;
    }
    for (; u < W - 1; ++u) {
      const double ha = a[u - 1] - 2.0 * a[u] + a[u + 1];
      const double hb = b[u - 1] - 2.0 * b[u] + b[u + 1];
      const double hc = c[u - 1] - 2.0 * c[u] + c[u + 1];
      const bool use = !cl || cl[u] == 0.0;
      sum += use ? std::abs(ha - 2.0 * hb + hc) : 0.0;
      n += use ? 1 : 0;
    }
  }
  sum += hsum(sumq);
  for (int l = 0; l < kQuad; ++l) n += nq[l];
  return n >= kMinNoisePixels ? std::sqrt(M_PI / 2.0) / 6.0 * sum / static_cast<double>(n) : NAN;
}

// The pyramid of an image; noise (when not null): the finest level's noise before smoothing,
// clipped0 the finest level's clipped fractions (build_clipped first).
void build_pyramid(const HomographyModel& m, const ImageView& img, double* raw, double* raw2, double* tmp,
                   std::vector<double>* levels, double* noise = nullptr, const double* clipped0 = nullptr) {
  const Intrinsics& c0 = m.levels[0].camera;
  image_to_level(img, m.levels[0].k, raw, c0.width, c0.height);
  if (noise) *noise = noise_of(raw, clipped0, c0.width, c0.height);
  build_levels(m, raw, raw2, tmp, levels);
}

// The photometric coefficients of I(G x) = (c0 + c1 x + c2 y) T(x) + c3.
struct Photo {
  double c[4] = {1, 0, 0, 0};
};

// The verification's sums over one cell of the finest level.
struct CellSums {
  double n = 0, t = 0, i = 0, tt = 0, ii = 0, ti = 0;
  long total = 0;     // interior taught pixels of the cell, in view or not
  long outliers = 0;  // of the pixels used, those the robust weights left out
};

// Robust weights (Tukey's biweight): w = (1 - (e / cut)^2)^2 for |e| < cut, 0 beyond, with
// cut = robust x sigma, sigma the scale of the previous pass: 1.4826 x the median absolute
// compensated error (consistent for Gaussian noise), at least robust_floor. The median comes
// from a histogram of |e| (kErrorBins per unit of the 0-1 scale), so that a pass stays
// allocation-free and linear. A pixel of an occluder, a reflection or a changed part of the
// scene is left out of the geometry and of the light alike.
constexpr int kErrorBins = 1024, kErrorHistogram = 512;  // |e| up to 0.5 binned, beyond in the last
constexpr double kMadToSigma = 1.4826;
// A tracked frame starts on the pair this many levels above the finest (align_homography),
// unless it converges at the finest pair alone first, within kFineIterations Gauss-Newton
// steps, its first step moving no corner more than kFineReach finest-level pixels.
constexpr int kTrackLevels = 3;
constexpr int kFineIterations = 5;
constexpr double kFineReach = 1.0;
// The finest-level start stops once a step moves no corner more than this many times the
// tolerance (the step taken all the same): its passes are most of a tracked frame's time, and the
// step it stops on is taken, so that what it leaves is what that step's error is, not the step
// (phomo-compare's approach: 2-3 passes a frame -> 1-2, the corner errors the same to 1e-3 px;
// a frame at rest converges over frames, one pass each, to the same optimum).
constexpr double kFineToleranceScale = 5.0;
// (kHessianPassCost, homography.hpp: a weighted pass that sums the Hessian, its 36 products a
// pixel, took 11.8 M instructions over a 320 x 240 level, a plain one 5.1 M; callgrind, the v3 clone)
// A tracked frame is weighted when at least this fraction of its start's pixels are outliers.
constexpr double kMinOutliers = 0.02;
// A cell that disagrees with more than this fraction of its pixels left out is occluded (a card
// edge across a cell leaves out a part of it and darkens its correlation). A wrong fit still needs
// verify_fraction of the cells not occluded, and at most verify_occluded of them are.
constexpr double kOccludedCell = 0.1;
// Acquisition: grid candidates that put the taught centre this close (coarsest-level pixels),
// at neighbouring scales and rotations, are one place (align_homography).
constexpr double kAlikePixels = 2.5;
// The robust scale is the informative pixels' (accumulate): a taught pixel is flat below this
// gradient (grey levels a pixel, |T_x| + |T_y| of the smoothed level), and the scale falls back
// to every pixel used when fewer than kMinInformative are informative.
constexpr double kFlatGrey = 0.5;
// Acquisition's moment candidates: scored this many levels below the pair of their scale, the
// best this many distinct rotations refined.
// A frame whose finest level varies less than this (std, grey levels) is flat: nothing to align.
constexpr double kFlatFrame = 1.0;
// The std of a level's values (0-1 scale), in four lanes.
PHOMO_HOT double frame_spread(const std::vector<double>& I) {
  Quad s = {}, ss = {};
  std::size_t i = 0;
  for (; i + kQuad <= I.size(); i += kQuad) {
    const Quad x = load4(I.data() + i);
    s += x;
    ss += x * x;
  }
  double sum = hsum(s), sum2 = hsum(ss);
  for (; i < I.size(); ++i) {
    sum += I[i];
    sum2 += I[i] * I[i];
  }
  const double n = static_cast<double>(I.size()), mean = sum / n;
  return std::sqrt(std::max(0.0, sum2 / n - mean * mean));
}
constexpr int kMomentFiner = 2;
constexpr int kMomentCandidates = 3;
constexpr long kMinInformative = 64;

// The fraction of each k x k block of an integer image at the type's black or white; returns
// whether any pixel is.
template <typename P>
PHOMO_HOT bool clipped_blocks(const ImageView& img, int k, P hi, double* out, int W, int H) {
  const double s = 1.0 / (k * k);
  if (k == 2) {  // the pyramids' common case: the same counts, in a loop that vectorizes
    int any = 0;
    for (int v = 0; v < H; ++v) {
      double* o = out + static_cast<std::size_t>(v) * W;
      const P* a = reinterpret_cast<const P*>(img.row(2 * v));
      const P* b = reinterpret_cast<const P*>(img.row(2 * v + 1));
      for (int u = 0; u < W; ++u) {
        const int c = ((a[2 * u] == 0) | (a[2 * u] == hi)) + ((a[2 * u + 1] == 0) | (a[2 * u + 1] == hi)) +
                      ((b[2 * u] == 0) | (b[2 * u] == hi)) + ((b[2 * u + 1] == 0) | (b[2 * u + 1] == hi));
        any |= c;
        o[u] = static_cast<double>(c) * s;
      }
    }
    return any != 0;
  }
  bool any = false;
  for (int v = 0; v < H; ++v) {
    double* o = out + static_cast<std::size_t>(v) * W;
    for (int u = 0; u < W; ++u) o[u] = 0;
    for (int j = 0; j < k; ++j) {
      const P* r = reinterpret_cast<const P*>(img.row(k * v + j));
      // a row with no pixel at black or white adds nothing: told by one pass over its pixels that
      // vectorizes (a frame at 1280 x 960 to 320 took 24 M instructions here, counting each block)
      int row_any = 0;
      for (int x = 0; x < k * W; ++x) row_any |= (r[x] == 0) | (r[x] == hi);
      if (!row_any) continue;
      any = true;
      if (k == 4) {  // (a fixed count a block: the loop vectorizes)
        for (int u = 0; u < W; ++u) {
          int c = 0;
          for (int i = 0; i < 4; ++i) c += (r[4 * u + i] == 0) | (r[4 * u + i] == hi);
          o[u] += c;
        }
        continue;
      }
      for (int u = 0; u < W; ++u) {
        int c = 0;
        for (int i = 0; i < k; ++i) c += !(r[k * u + i] > 0) | !(r[k * u + i] < hi);
        o[u] += c;
      }
    }
    for (int u = 0; u < W; ++u) o[u] *= s;
  }
  return any;
}

// The clipped fraction of every level's support (smoothed and halved as the image is); false
// when no pixel is clipped (the levels then left as they are: all = true builds them zero anyway).
bool build_clipped(const HomographyModel& m, const ImageView& img, double* raw, double* raw2, double* tmp,
                   std::vector<double>* levels, bool all) {
  const Intrinsics& c0 = m.levels[0].camera;
  bool any = false;
  switch (img.type) {
    case PixelType::u8: any = clipped_blocks<std::uint8_t>(img, m.levels[0].k, 255, raw, c0.width, c0.height); break;
    case PixelType::u16: any = clipped_blocks<std::uint16_t>(img, m.levels[0].k, 65535, raw, c0.width, c0.height); break;
    case PixelType::f32:
    case PixelType::f64:  // a float image has no sensor limits: nothing is clipped
      std::fill(raw, raw + pixels(c0), 0.0);
      break;
  }
  if (any || all) build_levels(m, raw, raw2, tmp, levels);
  return any;
}

struct Accum {
  Matrix8d H = Matrix8d::Zero();
  Vector8d b = Vector8d::Zero();
  long count = 0;    // pixels used (in view, neither clipped)
  double wsum = 0;   // their robust weights' sum (count when unweighted)
  long outliers = 0;  // pixels used with weight 0
  double median_abs = 0;  // the median |e| of the pixels used (their weights aside); NaN when not asked for
  long beyond = 0;  // of the pixels used, those with |e| at the probe or beyond
  long in_view = 0;  // taught pixels in view
  double covered = 0;  // the fraction of the frame's level they cover
  // the photometric normal equations: P (upper triangle of phi phi^T, phi = (T, x T, y T, 1)),
  // q = sum I phi, ii = sum I^2
  double P[10] = {}, q[4] = {}, ii = 0;
};

// One pass over the level's interior taught pixels at G: H = sum w SD^T SD, b = sum w SD^T e
// with the compensated error e = (I(G x) - (c0 + c1 x + c2 y) T(x) - c3) / c0 of the
// coefficients c and the robust weight w of e (cut: infinite for none), the weighted sums
// that fit the coefficients again, and (median: when asked, for the next pass's cut) the
// median |e|. cells: the verification's sums
// (ncell x ncell cells), or nullptr. gradient false: b is not summed (a score: the light's sums,
// the residual and the counts alone).
// L: the taught level; I, clip and c: the frame's level (the same level, or another on
// acquisition at another scale).
PHOMO_HOT void accumulate(const HomographyLevel& L, const float* I, const float* clip, const Intrinsics& c,
                const Eigen::Matrix3d& G, const Photo& ph, bool with_H, bool median, Accum* a, double cut = INFINITY,
                CellSums* cells = nullptr, int ncell = 0, double probe = INFINITY, long* hist_out = nullptr,
                bool gradient = true) {
  // The pixels of a row in groups of kOct: the warp and the view test in double (two four-lane
  // halves: which pixels are in view is decided as a plain double loop decides it), the
  // interpolation, the error, the weight and every sum in float lanes (one vector instruction per
  // eight pixels and operation on AVX2), each sum in per-lane float accumulators over one row,
  // added to double per row: a fixed order of additions, the same bits on every CPU. An
  // unweighted pass's H is the level's template Hessian less the pixels not used (out of view,
  // clipped), summed only where a group has some.
  // Single precision: intensities in [0, 1] (8-bit data: steps of 4e-3) and their errors to 6e-8,
  // each row's sums (at most a few hundred terms a lane) to about 1e-6 of their size, before the
  // pass adds them in double; a level's warp to 1e-12 pixel as before.
  const int W = L.camera.width, Hh = L.camera.height;  // the taught level's
  const int Wc = c.width, Hc = c.height;                 // the frame's
  const int Wp = L.sd_stride;
  const double umax = Wc - 1, vmax = Hc - 1;
  const bool weighted = std::isfinite(cut);
  const float icut = weighted ? static_cast<float>(1.0 / cut) : 0.0f;
  const float probef = std::isfinite(probe) ? static_cast<float>(probe) : INFINITY;
  // |e| binned over the pixels used, each bin twice: 2 bin + 1 counts the informative pixels, 2 bin
  // the others (one count a lane, not two); the last bin: the lanes not used. The histogram of
  // every pixel used sums the pair, the robust scale's reads the odd counts. Informative pixels:
  // those whose taught neighbourhood has a gradient (|T_x| + |T_y| at least kFlatGrey grey levels a pixel; the steepest-descent images' x and y
  // rows are fx T_x and fy T_y). The robust scale is theirs: a flat taught pixel (a black floor
  // around a target, a clear sky) has no error whatever the geometry, and a median over a view
  // that is mostly floor is about 0 (a 0.6 m target on black seen from 1.2 m: the cut fell to
  // the floor's 4.7 grey levels and left out the target's own pixels as outliers, so that a fit
  // turned a quarter turn on the target's square outline scored a residual of 0.4).
  long hist2[2 * (kErrorHistogram + 2)];
  if (median) std::fill(hist2, hist2 + 2 * (kErrorHistogram + 2), 0L);
  const float flat = static_cast<float>(kFlatGrey / 255.0 * std::min(L.camera.fx, L.camera.fy));
  IOct informq = {};
  const float lim = static_cast<float>(L.index == 0 ? kMaxClippedFinest : kMaxClippedCoarse);
  const double c0 = ph.c[0], c1 = ph.c[1], c2 = ph.c[2], c3 = ph.c[3];
  const float c1f = static_cast<float>(c1), c3f = static_cast<float>(c3), ic0f = static_cast<float>(1.0 / c0);
  const double g00 = G(0, 0), g10 = G(1, 0), g20 = G(2, 0);
  // H: summed (weighted), or the template's less the unused pixels' (unweighted)
  const bool h_sum = with_H && weighted, h_less = with_H && !weighted;
  double hd[36] = {}, bd[8] = {};
  double iid = 0, wsumd = 0, aread = 0;
  IOct viewq = {}, usedq = {}, outq = {}, beyondq = {};
  double P[10] = {}, q[4] = {};
  const IOct lane = {0, 1, 2, 3, 4, 5, 6, 7};
  const LQuad lane4 = {0, 1, 2, 3};
  // A pixel out of view adds nothing to any sum but the cells' pixel counts and, unweighted, the
  // Hessian of the pixels not used: without those, a row's groups of lanes that cannot be in
  // view are skipped (a search's candidate shifted half a view, a camera nearer than taught).
  // The warp maps a taught row to a segment, and w > 0 and each edge of the frame are linear
  // inequalities in x along it: the pixels in view are an interval of the row, taken a pixel
  // wider each side and to whole groups, so that the lanes and the sums are those of the full
  // row, bit for bit.
  const bool cull = !h_less && cells == nullptr;
  // the steepest-descent images are read for b (gradient), H and the median's informative pixels;
  // a search's score needs none of them (b left zero)
  const bool sd = gradient || with_H || median;
  // a row's b and H, lane by lane: zeroed here and after each row that used them (zeroed per row,
  // they were a tenth of a search's instructions, whose passes use neither)
  FOct rb[8] = {};
  FOct rh[36] = {};
  for (int v = 1; v < Hh - 1; ++v) {
    const double y = L.y[v];
    const float* T = L.desired_f.data() + static_cast<std::size_t>(v) * W;
    const float* Tc = L.clipped.data() + static_cast<std::size_t>(v) * W;
    const float* sdr = L.sd.data() + static_cast<std::size_t>(v - 1) * 8 * Wp;
    const double wy = G(2, 1) * y + G(2, 2), ny = G(0, 1) * y + G(0, 2), my = G(1, 1) * y + G(1, 2);
    int u_begin = 1, u_end = W - 1;
    if (cull) {
      double x0 = -INFINITY, x1 = INFINITY;
      auto bound = [&](double alpha, double beta) {  // alpha x + beta >= 0
        if (alpha > 0)
          x0 = std::max(x0, -beta / alpha);
        else if (alpha < 0)
          x1 = std::min(x1, -beta / alpha);
        else if (beta < 0)
          x1 = -INFINITY;
      };
      bound(g20, wy);
      const double au = c.fx * g00 + c.cx * g20, bu = c.fx * ny + c.cx * wy;
      const double av = c.fy * g10 + c.cy * g20, bv = c.fy * my + c.cy * wy;
      bound(au, bu);
      bound(umax * g20 - au, umax * wy - bu);
      bound(av, bv);
      bound(vmax * g20 - av, vmax * wy - bv);
      if (!(x0 <= x1)) continue;  // no pixel of the row in view (a NaN bound keeps the row whole)
      const double ulo = L.camera.cx + L.camera.fx * x0 - 2, uhi = L.camera.cx + L.camera.fx * x1 + 2;
      if (ulo > 1) u_begin = ulo >= W ? W : 1 + (static_cast<int>(ulo) - 1) / kOct * kOct;
      if (uhi < W - 1) u_end = uhi < 1 ? 1 : static_cast<int>(uhi) + 1;
      if (u_begin >= u_end) continue;
    }
    const float gyf = static_cast<float>(c0 + c2 * y);
    // this row's sums, lane by lane: the photometric ones (y is constant along the row), the
    // counts' real-valued companions, b and H
    FOct rTT = {}, rxTT = {}, rT = {}, rxxTT = {}, rxT = {}, rIT = {}, rIxT = {}, rI = {};
    FOct rii = {}, rwsum = {}, rarea = {};
    bool row_h = false;  // rh touched this row
    CellSums* crow = cells ? cells + static_cast<std::size_t>(v) * ncell / Hh * ncell : nullptr;
    // the verification's sums of the row's current cell (u ncell / W), lane by lane
    int cu = 0, cnext = cells ? (W + ncell - 1) / ncell : 0;  // the cell column and where the next starts
    FOct cq[6] = {};  // n, t, i, tt, ii, ti
    IOct ctotal = {}, cout = {};
    auto flush = [&]() {
      CellSums& cs = crow[cu];
      cs.n += hsum(cq[0]);
      cs.t += hsum(cq[1]);
      cs.i += hsum(cq[2]);
      cs.tt += hsum(cq[3]);
      cs.ii += hsum(cq[4]);
      cs.ti += hsum(cq[5]);
      cs.total += hsum(ctotal);
      cs.outliers += hsum(cout);
      for (FOct& x : cq) x = FOct{};
      ctotal = IOct{};
      cout = IOct{};
    };
    // the lanes in the current cell (mask) go to it; the group's others start the next
    auto cell_add = [&](const IOct& mask, const FOct& t, const FOct& Iw, const IOct& used, const IOct& out) {
      const IOct mu = mask & used;
      const FOct one = mu ? oct(1.0f) : oct(0.0f), tu = mu ? t : oct(0.0f), iu = mu ? Iw : oct(0.0f);
      cq[0] += one;
      cq[1] += tu;
      cq[2] += iu;
      cq[3] += tu * tu;
      cq[4] += iu * iu;
      cq[5] += tu * iu;
      ctotal -= mask;
      cout -= mask & out;
    };
    for (int u = u_begin; u < u_end; u += kOct) {
      const int n = std::min(kOct, W - 1 - u);
      // the warp and the view test in double, four lanes at a time (a half with no pixel of the
      // row reads the group's first x: its lanes are not in view)
      Quad ucq[2], vcq[2], iwq[2];
      LQuad viewh[2];
      for (int h = 0; h < 2; ++h) {
        const int nh = std::clamp(n - kQuad * h, 0, kQuad);
        const Quad x = load_lanes(L.x.data() + u + (nh > 0 ? kQuad * h : 0), nh > 0 ? nh : 1);
        const Quad w = g20 * x + wy;
        const LQuad front = (w > 1e-9) & (lane4 < nh);
        const Quad iw = 1.0 / (front ? w : quad(1.0));
        const Quad ucr = c.cx + c.fx * (g00 * x + ny) * iw;
        const Quad vcr = c.cy + c.fy * (g10 * x + my) * iw;
        viewh[h] = front & (ucr >= 0) & (ucr <= umax) & (vcr >= 0) & (vcr <= vmax);
        ucq[h] = viewh[h] ? ucr : quad(0.0);
        vcq[h] = viewh[h] ? vcr : quad(0.0);
        iwq[h] = viewh[h] ? iw : quad(0.0);
      }
      const IOct view = to_ioct(viewh[0], viewh[1]);
      const FOct x = load8f(L.xf.data() + u), t = load8f(T + u), tc = load8f(Tc + u);
      // bilinear samples of the frame's level at the eight positions (each lane's 2 x 2
      // neighbourhood: its top-left pixel clamped so that the neighbourhood is inside)
      IQuad u0[2], v0[2];
      for (int h = 0; h < 2; ++h) {  // (truncated in double, as a plain loop's floor of u >= 0)
        u0[h] = to_iquad(ucq[h]);
        v0[h] = to_iquad(vcq[h]);
        u0[h] = u0[h] >= Wc - 1 ? IQuad{} + (Wc - 2) : u0[h];
        v0[h] = v0[h] >= Hc - 1 ? IQuad{} + (Hc - 2) : v0[h];
      }
      const FOct fu = to_foct(ucq[0] - to_quad(u0[0]), ucq[1] - to_quad(u0[1]));
      const FOct fv = to_foct(vcq[0] - to_quad(v0[0]), vcq[1] - to_quad(v0[1]));
      const IOct at = to_ioct(v0[0] * Wc + u0[0], v0[1] * Wc + u0[1]);
      // the corners as vectors built whole (an initializer), never lane by lane: a vector written
      // a lane at a time through memory is read back only after the stores drain
      const float *p0 = I + at[0], *p1 = I + at[1], *p2 = I + at[2], *p3 = I + at[3], *p4 = I + at[4],
                  *p5 = I + at[5], *p6 = I + at[6], *p7 = I + at[7];
      auto corner = [&](int off) {
        return FOct{p0[off], p1[off], p2[off], p3[off], p4[off], p5[off], p6[off], p7[off]};
      };
      const FOct i00 = corner(0), i01 = corner(1), i10 = corner(Wc), i11 = corner(Wc + 1);
      // the frame's clipped fraction: the worst of each 2 x 2, stored at its top-left pixel
      const FOct cl = clip ? FOct{clip[at[0]], clip[at[1]], clip[at[2]], clip[at[3]], clip[at[4]], clip[at[5]],
                                  clip[at[6]], clip[at[7]]}
                           : FOct{};
      const FOct Ib = (1 - fv) * ((1 - fu) * i00 + fu * i01) + fv * ((1 - fu) * i10 + fu * i11);
      const IOct used = view & (tc <= lim) & (cl <= lim);
      const FOct Iw = view ? Ib : oct(0.0f);
      const FOct xt = x * t;
      const FOct e = used ? (Iw - (gyf + c1f * x) * t - c3f) * ic0f : oct(0.0f);
      const FOct ae = e < 0 ? -e : e;
      IOct inlier = used;
      FOct wt = used ? oct(1.0f) : oct(0.0f);
      if (weighted) {
        const FOct r = ae * icut;
        inlier = used & ~(r >= 1);
        wt = inlier ? (1 - r * r) * (1 - r * r) : oct(0.0f);
      }
      viewq -= view;
      usedq -= used;
      outq -= used & ~inlier;
      beyondq -= used & (ae >= probef);
      {
        const FOct iw = to_foct(iwq[0], iwq[1]);
        rarea += iw * iw * iw;  // |d(x_c)/d(x*)| = det(G) / w^3 (0 out of view)
      }
      rwsum += wt;
      const FOct we = wt * e, wtt = wt * t, wxt = wt * xt, wI = wt * Iw;
      rTT += wtt * t;
      rxTT += wxt * t;
      rT += wtt;
      rxxTT += wxt * xt;
      rxT += wxt;
      rIT += wI * t;
      rIxT += wI * xt;
      rI += wI;
      rii += wI * Iw;
      if (sd) {
        // each steepest-descent row read where it is used (from L1): the eight held through the
        // pass's other sums were spilled and reloaded; a group's 8 rows are adjacent (one address)
        const float* sdg = sdr + (u - 1) * 8;
        auto sd_row = [&](int i) { return load8f(sdg + i * kOct); };
        for (int i = 0; i < 8; ++i) rb[i] += sd_row(i) * we;
        if (h_sum) {
          FOct s[8];
          for (int i = 0; i < 8; ++i) s[i] = sd_row(i);
          int k = 0;
          for (int i = 0; i < 8; ++i) {
            const FOct ws = wt * s[i];
            for (int j = i; j < 8; ++j) rh[k++] += ws * s[j];
          }
          row_h = true;
        } else if (h_less) {
          const IOct unused = (lane < n) & ~used;
          if (any(unused)) {
            FOct s[8];
            for (int i = 0; i < 8; ++i) s[i] = sd_row(i);
            int k = 0;
            for (int i = 0; i < 8; ++i) {
              const FOct us = unused ? s[i] : oct(0.0f);
              for (int j = i; j < 8; ++j) rh[k++] += us * s[j];
            }
            row_h = true;
          }
        }
        if (median) {
          const FOct bf = ae * static_cast<float>(kErrorBins);
          IOct bin = to_ioct(bf < static_cast<float>(kErrorHistogram) ? bf : oct(static_cast<float>(kErrorHistogram)));
          bin = used != 0 ? bin : IOct{} + (kErrorHistogram + 1);
          const FOct s2 = sd_row(2), s5 = sd_row(5);
          const FOct gsum = (s2 < 0 ? -s2 : s2) + (s5 < 0 ? -s5 : s5);
          const IOct informative = used & (gsum >= flat);
          informq -= informative;
          const IOct slot = 2 * bin - informative;  // (all bits set: -1)
          for (int l = 0; l < kOct; ++l) ++hist2[slot[l]];
        }
      }
      if (crow) {
        // the ZNCC judges every pixel used: an outlier still counts there
        const IOct out = used & ~inlier, pix = lane + u;
        IOct todo = lane < n;
        // a group wholly in the current cell (four groups in five at 8 cells a row): the loop's
        // first turn, without its tests
        if (u + n <= cnext) {
          cell_add(todo, t, Iw, used, out);
          continue;
        }
        for (;;) {
          const IOct here = todo & (pix < cnext);
          if (any(here)) cell_add(here, t, Iw, used, out);
          todo &= ~here;
          if (!any(todo)) break;
          flush();
          ++cu;
          cnext = ((cu + 1) * W + ncell - 1) / ncell;
        }
      }
    }
    if (crow) flush();
    const double sTT = hsum(rTT), sxTT = hsum(rxTT), sT = hsum(rT), sIT = hsum(rIT);
    // phi = (T, x T, y T, 1): P00 TT, P01 xTT, P02 yTT, P03 T, P11 xxTT, P12 xyTT, P13 xT,
    // P22 yyTT, P23 yT (P33 is the count)
    P[0] += sTT;
    P[1] += sxTT;
    P[2] += y * sTT;
    P[3] += sT;
    P[4] += hsum(rxxTT);
    P[5] += y * sxTT;
    P[6] += hsum(rxT);
    P[7] += y * y * sTT;
    P[8] += y * sT;
    q[0] += sIT;
    q[1] += hsum(rIxT);
    q[2] += y * sIT;
    q[3] += hsum(rI);
    iid += hsum(rii);
    wsumd += hsum(rwsum);
    aread += hsum(rarea);
    if (sd)
      for (int i = 0; i < 8; ++i) {
        bd[i] += hsum(rb[i]);
        rb[i] = FOct{};
      }
    if (row_h)
      for (int k = 0; k < 36; ++k) {
        hd[k] += hsum(rh[k]);
        rh[k] = FOct{};
      }
  }
  int k = 0;
  for (int i = 0; i < 8; ++i) {
    a->b[i] = bd[i];
    if (with_H)
      for (int j = i; j < 8; ++j, ++k) {
        const double h = h_less ? L.hessian[k] - hd[k] : hd[k];
        a->H(i, j) = a->H(j, i) = h;
      }
  }
  const long count = hsum(usedq), in_view = hsum(viewq), outliers = hsum(outq);
  a->count = count;
  a->wsum = wsumd;
  a->outliers = outliers;
  a->in_view = in_view;
  a->median_abs = NAN;
  if (median) {
    // over the informative pixels when there are enough of them, else over every pixel used
    const long informative = hsum(informq);
    const bool inf = informative >= kMinInformative;
    const long total = inf ? informative : count;
    auto count_at = [&](int bin) { return inf ? hist2[2 * bin + 1] : hist2[2 * bin] + hist2[2 * bin + 1]; };
    long seen = 0;
    int bin = 0;
    for (; bin < kErrorHistogram && 2 * (seen + count_at(bin)) < total; ++bin) seen += count_at(bin);
    a->median_abs = (bin + 0.5) / kErrorBins;
    if (hist_out)
      for (int b = 0; b <= kErrorHistogram; ++b) hist_out[b] = hist2[2 * b] + hist2[2 * b + 1];
  }
  a->beyond = hsum(beyondq);
  // the view covered: det(G) / w^3 per taught pixel, in frame pixels
  a->covered = std::abs(G.determinant()) * aread * (c.fx * c.fy) / (L.camera.fx * L.camera.fy) /
               (static_cast<double>(Wc - 2) * (Hc - 2));
  for (int i = 0; i < 10; ++i) a->P[i] = P[i];
  for (int i = 0; i < 4; ++i) a->q[i] = q[i];
  a->ii = iid;
}

// The overlap of an alignment: the larger of the fraction of the taught pixels in view and
// the fraction of the view they cover (a camera nearer than taught sees a part of the taught
// image, and nothing else).
double overlap_of(const Accum& a, long interior) {
  const double taught = static_cast<double>(a.in_view) / interior;
  return std::max(taught, std::isfinite(a.covered) ? std::min(1.0, a.covered) : 0.0);
}

// The least overlap a level's passes and the search's candidates go on with: min_overlap less
// the share the border of the frame's level takes (its view ends a pixel short of each edge:
// half the taught view in sight, 0.36 at the finest level, reads 0.295 at 20 x 15 pixels, and
// the right candidate was dropped there). Trust is judged at the finest level on min_overlap.
double level_min_overlap(const HomographyParams& p, const Intrinsics& frame) {
  return p.min_overlap * (1.0 - 2.0 / frame.width) * (1.0 - 2.0 / frame.height);
}

// The frame's pass levels are padded (HomographyData::current_f): a level's pixels start this many
// floats into its buffer, and as many follow them.
// whether a pass of taught level Lt against frame camera c saw enough of the view to go on
bool enough_view(const Accum& a, const HomographyLevel& Lt, const Intrinsics& c, const HomographyParams& p) {
  return !(overlap_of(a, static_cast<long>(Lt.camera.width - 2) * (Lt.camera.height - 2)) < level_min_overlap(p, c));
}

int pass_pad(int width) { return width + 2 * kOct; }

// The search's grid at one scale and rotation (align_homography's acquisition): the candidates
// G = [a -b i / fx; b a j / fy; 0 0 1] for whole pixels (i, j) of the frame's level. From one
// shift to the next a taught pixel's place moves by a whole pixel: its bilinear weights are the
// same at every shift, and its samples along a row of shifts are adjacent in the frame's level.
// So the grid is summed a row of shifts at a time with the shifts in the lanes (contiguous loads,
// no gathers, no warp per candidate), and the taught sums of each shift's pixels in view (P, the
// counts: fixed per pixel, only the set changes) by differences along the row. shift_pixels: each
// interior taught pixel's place and the shifts that keep it in view, decided by the pass's own
// formula (accumulate's warp at w = 1), so that a shift's pixels are the pass's; shift_row: a row
// of shifts' sums, those of accumulate's unweighted score pass in unit light (the counts, P, q, ii).
constexpr int kShiftChunk = 128;  // shifts of a row summed at once (16 groups of 8 lanes)
constexpr int kShiftDiff = 12;    // doubles a shift's taught differences take (shift_row)
static_assert(kOct == 8, "shift_row takes a lane's group as lane >> 3");

struct ShiftSums {
  double P[9][kShiftChunk];  // accumulate's P[0..8] (P[9] unused), q, ii, per shift
  double q[4][kShiftChunk];
  double ii[kShiftChunk];
  long count[kShiftChunk], in_view[kShiftChunk];
};

// The similarity part of the grid's candidates: their G at shift (0, 0).
Eigen::Matrix3d grid_similarity(double a, double b) {
  Eigen::Matrix3d G;
  G << a, -b, 0, b, a, 0, 0, 0, 1;
  return G;
}

// The grid's scales: step si of 2 nscale + 1 (1, then nearer and farther in turn: 2^(1/steps),
// 2^(-1/steps), ...), scored on the level pair of its scale (taught lt, frame lc), a level finer
// when wide. Returns the scale.
int grid_scales(const HomographyParams& p) {
  return static_cast<int>(std::round(std::log2(p.acquisition_max_scale) * p.acquisition_scale_steps));
}
double grid_pair(const HomographyModel& m, int si, bool wide, int* lt, int* lc) {
  const int top = static_cast<int>(m.levels.size()) - 1;
  const int e = (si + 1) / 2 * (si % 2 ? 1 : -1);
  const double sc = std::exp2(static_cast<double>(e) / m.params.acquisition_scale_steps);
  const int off = std::clamp(static_cast<int>(std::lround(std::log2(sc))), -top, top);
  *lc = top - std::max(0, -off);
  *lt = *lc - off;
  const int dn = std::min({wide ? 1 : 0, *lt, *lc});
  *lt -= dn;
  *lc -= dn;
  return sc;
}

// The grid's shifts on a frame level c: whole pixels within acquisition_range (shu, shv); widened,
// those beyond it out to where min_overlap of the view (at this scale) can stay in view (wu, wv:
// the grid's extent, |i| <= wu, |j| <= wv; shu, shv when not wide).
void grid_shifts(const HomographyParams& p, const Intrinsics& cc, bool wide, int* shu, int* shv, int* wu, int* wv) {
  *shu = static_cast<int>(std::ceil(p.acquisition_range * cc.fx));
  *shv = static_cast<int>(std::ceil(p.acquisition_range * cc.fy));
  *wu = wide ? std::max(*shu, static_cast<int>(std::ceil((1.0 - p.min_overlap) * cc.width))) : *shu;
  *wv = wide ? std::max(*shv, static_cast<int>(std::ceil((1.0 - p.min_overlap) * cc.height))) : *shv;
}

// The chunks' differences of a row of 2 wu + 1 shifts (shift_row), in doubles: a chunk of n shifts
// takes n + 1 lanes, and a row is at most three segments (the widened grid's, around the near one's)
std::size_t shift_diff_size(int wu) {
  const int n = 2 * wu + 1, chunks = (n + kShiftChunk - 1) / kShiftChunk + 2;
  return static_cast<std::size_t>(kShiftDiff) * (n + chunks);
}

void shift_pixels(const HomographyLevel& L, const Intrinsics& c, const Eigen::Matrix3d& S, int ou, int ov, int wu, int wv,
                  ShiftPixel* px) {
  const int W = L.camera.width, Hh = L.camera.height;
  const double umax = c.width - 1, vmax = c.height - 1;
  const double g00 = S(0, 0), g01 = S(0, 1), g10 = S(1, 0), g11 = S(1, 1);
  // accumulate's place at G(0, 2) = i / fx (ny = G(0, 1) y + G(0, 2); w = 1 and 1 / w = 1 exactly)
  auto place_u = [&](double x, double y, int i) { return c.cx + c.fx * (g00 * x + (g01 * y + i / c.fx)) * 1.0; };
  auto place_v = [&](double x, double y, int j) { return c.cy + c.fy * (g10 * x + (g11 * y + j / c.fy)) * 1.0; };
  // the shifts in [o - w, o + w] whose place is within [0, top], an interval (the place grows
  // with the shift): from the estimate at shift 0, moved to where the formula says
  auto range = [](auto place, double p0, double top, int o, int w, int* lo, int* hi) {
    const int a = o - w, b = o + w;
    *lo = static_cast<int>(std::clamp(std::ceil(-p0), a + 0.0, b + 1.0));
    while (*lo > a && place(*lo - 1) >= 0) --*lo;
    while (*lo <= b && !(place(*lo) >= 0)) ++*lo;
    *hi = static_cast<int>(std::clamp(std::floor(top - p0), a - 1.0, b + 0.0));
    while (*hi < b && place(*hi + 1) <= top) ++*hi;
    while (*hi >= a && !(place(*hi) <= top)) --*hi;
  };
  for (int v = 1; v < Hh - 1; ++v) {
    const double y = L.y[v];
    for (int u = 1; u < W - 1; ++u) {
      const double x = L.x[u];
      ShiftPixel& s = px[static_cast<std::size_t>(v - 1) * (W - 2) + (u - 1)];
      const double u0 = place_u(x, y, 0), v0 = place_v(x, y, 0);
      s = ShiftPixel{};  // never in view, unless its ranges say otherwise
      if (!(std::abs(u0) < 1e6 && std::abs(v0) < 1e6)) continue;
      range([&](int i) { return place_u(x, y, i); }, u0, umax, ou, wu, &s.ilo, &s.ihi);
      range([&](int j) { return place_v(x, y, j); }, v0, vmax, ov, wv, &s.jlo, &s.jhi);
      if (s.ilo > s.ihi || s.jlo > s.jhi) {
        s = ShiftPixel{};
        continue;
      }
      const double fu = std::floor(u0), fv = std::floor(v0);
      s.col = static_cast<int>(fu);
      s.row = static_cast<int>(fv);
      s.fu = static_cast<float>(u0 - fu);
      s.fv = static_cast<float>(v0 - fv);
    }
  }
}

// The sums of the shifts (i0 + l, j), 0 <= l < n <= kShiftChunk, into out. I and clip: the
// frame's padded pass level (clip nullptr: nothing clipped). diff: the chunk's differences
// (kShiftDiff (n + 1) doubles), kept from one row of shifts to the next: a chunk's rows are summed
// in increasing j, prev the row summed before j (kNoRow: none; the differences are zeroed).
//
// The taught sums of the pixels in view are differences along the row: + K at a pixel's first
// shift in view, - K past its last, K = (T^2, x T^2, y T^2, T, x^2 T^2, x y T^2, x T, y^2 T^2, y T,
// used, in view) (a pixel clipped in the taught image: in view, not used), summed along the row.
// A pixel's range of shifts is the same in every row it is in view in: its K is added on the first
// row summed that has it in view and taken away on the first that has it no longer, once each.
constexpr int kNoRow = -(1 << 30);
PHOMO_HOT void shift_row(const HomographyLevel& L, const float* I, const float* clip, const Intrinsics& c,
                         const ShiftPixel* px, int i0, int n, int j, int prev, double* diff, ShiftSums* out) {
  const int W = L.camera.width, Hh = L.camera.height, Wc = c.width;
  const float lim = static_cast<float>(L.index == 0 ? kMaxClippedFinest : kMaxClippedCoarse);
  const int nk = (n + kOct - 1) / kOct;
  if (prev == kNoRow) std::fill(diff, diff + static_cast<std::size_t>(kShiftDiff) * (n + 1), 0.0);
  // a template row's sums per shift lane: I T, I x T, I, I^2, and those of the pixels in view that
  // the frame's clipping leaves out (T^2, x T^2, T, x^2 T^2, x T, 1), added in double per row
  FOct racc[4][kShiftChunk / kOct], bacc[6][kShiftChunk / kOct];
  double bad[10][kShiftChunk];  // the frame-clipped pixels' P (the y factors applied) and count
  for (int k = 0; k < nk; ++k)
    for (int f = 0; f < 6; ++f) {
      if (f < 4) racc[f][k] = FOct{};
      bacc[f][k] = FOct{};
    }
  for (int l = 0; l < n; ++l) {
    for (double* f : {out->q[0], out->q[1], out->q[2], out->q[3], out->ii}) f[l] = 0;
    for (double* f : bad) f[l] = 0;
  }
  const IOct lane = {0, 1, 2, 3, 4, 5, 6, 7};
  for (int v = 1; v < Hh - 1; ++v) {
    const double y = L.y[v];
    const float* T = L.desired_f.data() + static_cast<std::size_t>(v) * W;
    const float* Tc = L.clipped.data() + static_cast<std::size_t>(v) * W;
    const ShiftPixel* pr = px + static_cast<std::size_t>(v - 1) * (W - 2);
    int klo = nk, khi = -1;
    bool clipped_row = false;
    for (int u = 1; u < W - 1; ++u) {
      const ShiftPixel& s = pr[u - 1];
      const bool now = s.jlo <= j && j <= s.jhi, before = s.jlo <= prev && prev <= s.jhi;
      const bool enter = now && !before, leave = before && !now;
      if (!now && !leave) continue;
      const int lo = std::max(s.ilo, i0) - i0, hi = std::min(s.ihi, i0 + n - 1) - i0;  // lanes
      if (lo > hi) continue;
      const bool used_t = Tc[u] <= lim;
      const float t = T[u];
      if (enter || leave) {
        const double x = L.x[u], td = t, tt = td * td, sign = enter ? 1.0 : -1.0;
        const double K[kShiftDiff] = {tt, x * tt, y * tt, td, x * x * tt, x * y * tt, x * td, y * y * tt, y * td, 1, 1, 0};
        double* a = diff + static_cast<std::size_t>(kShiftDiff) * lo;
        double* b = diff + static_cast<std::size_t>(kShiftDiff) * (hi + 1);
        if (used_t) {
          for (int f = 0; f < kShiftDiff; ++f) {
            a[f] += sign * K[f];
            b[f] -= sign * K[f];
          }
        } else {
          a[10] += sign;
          b[10] -= sign;
        }
        if (leave) continue;
      }
      if (!used_t) continue;
      const float xt = L.xf[u] * t;
      // the bilinear support's top-left at lane 0 (shift i0); the right or lower neighbour read only
      // when it has weight (a place on a pixel's column or row: the same pixel again, so that a place
      // on the level's last column or row reads nothing beyond it)
      const std::ptrdiff_t at = static_cast<std::ptrdiff_t>(s.row + j) * Wc + s.col + i0;
      const float* r0 = I + at;
      const float* r1 = r0 + (s.fv > 0 ? Wc : 0);
      const int du = s.fu > 0 ? 1 : 0;
      const float fu = s.fu, fv = s.fv;
      const int k0i = lo >> 3, k1i = hi >> 3;  // (kOct lanes a group)
      for (int k = k0i; k <= k1i; ++k) {
        const IOct l = lane + k * kOct;
        IOct m = (l >= lo) & (l <= hi);
        const float *a = r0 + k * kOct, *b = r1 + k * kOct;
        const FOct i00 = load8f(a), i01 = load8f(a + du), i10 = load8f(b), i11 = load8f(b + du);
        const FOct Ib = (1 - fv) * ((1 - fu) * i00 + fu * i01) + fv * ((1 - fu) * i10 + fu * i11);
        if (clip) {
          const IOct out_ = m & (load8f(clip + at + k * kOct) > lim);
          if (any(out_)) {
            const FOct one = out_ ? oct(1.0f) : oct(0.0f), tb = one * t, xtb = one * xt;
            bacc[0][k] += tb * t;
            bacc[1][k] += xtb * t;
            bacc[2][k] += tb;
            bacc[3][k] += xtb * xt;
            bacc[4][k] += xtb;
            bacc[5][k] += one;
            clipped_row = true;
            m &= ~out_;
          }
        }
        const FOct Iw = m ? Ib : oct(0.0f);
        racc[0][k] += Iw * t;
        racc[1][k] += Iw * xt;
        racc[2][k] += Iw;
        racc[3][k] += Iw * Iw;
      }
      klo = std::min(klo, k0i);
      khi = std::max(khi, k1i);
    }
    for (int k = klo; k <= khi; ++k) {
      for (int e = 0; e < kOct && k * kOct + e < n; ++e) {
        const int l = k * kOct + e;
        const double it = racc[0][k][e];
        out->q[0][l] += it;
        out->q[1][l] += racc[1][k][e];
        out->q[2][l] += y * it;
        out->q[3][l] += racc[2][k][e];
        out->ii[l] += racc[3][k][e];
      }
      for (int f = 0; f < 4; ++f) racc[f][k] = FOct{};
    }
    if (clipped_row)
      for (int k = 0; k < nk; ++k) {
        for (int e = 0; e < kOct && k * kOct + e < n; ++e) {
          const int l = k * kOct + e;
          const double tt = bacc[0][k][e], xtt = bacc[1][k][e], t1 = bacc[2][k][e];
          bad[0][l] += tt;
          bad[1][l] += xtt;
          bad[2][l] += y * tt;
          bad[3][l] += t1;
          bad[4][l] += bacc[3][k][e];
          bad[5][l] += y * xtt;
          bad[6][l] += bacc[4][k][e];
          bad[7][l] += y * y * tt;
          bad[8][l] += y * t1;
          bad[9][l] += bacc[5][k][e];
        }
        for (int f = 0; f < 6; ++f) bacc[f][k] = FOct{};
      }
  }
  double view[kShiftDiff] = {};
  for (int l = 0; l < n; ++l) {
    const double* dl = diff + static_cast<std::size_t>(kShiftDiff) * l;
    for (int f = 0; f < kShiftDiff; ++f) view[f] += dl[f];
    out->count[l] = std::lround(view[9] - bad[9][l]);
    out->in_view[l] = std::lround(view[10]);
    // (no pixel used: the differences' rounding, 1e-16 of the row's sums, is not a sum)
    for (int f = 0; f < 9; ++f) out->P[f][l] = out->count[l] > 0 ? view[f] - bad[f][l] : 0.0;
  }
}

// A shift's sums as the score pass's Accum (the fields fit_photometric, relative_score and
// overlap_of read). det: G's determinant (the shift does not change it).
void shift_accum(const ShiftSums& s, int l, const HomographyLevel& L, const Intrinsics& c, double det, Accum* a) {
  a->count = s.count[l];
  a->wsum = static_cast<double>(s.count[l]);
  a->in_view = s.in_view[l];
  a->outliers = 0;
  a->covered = std::abs(det) * static_cast<double>(s.in_view[l]) * (c.fx * c.fy) / (L.camera.fx * L.camera.fy) /
               (static_cast<double>(c.width - 2) * (c.height - 2));
  for (int f = 0; f < 9; ++f) a->P[f] = s.P[f][l];
  a->P[9] = 0;
  for (int f = 0; f < 4; ++f) a->q[f] = s.q[f][l];
  a->ii = s.ii[l];
}

// Every shift of the grid |i - ou| <= wu, |j - ov| <= wv (px from shift_pixels with the same
// grid), row by row (i increasing), through shift_row: each (i, j, e) once its row's sums are in
// *sums (lane e); with ring_u >= 0 (a grid about 0: ou = ov = 0), not those with |i| <= ring_u and
// |j| <= ring_v (the near grid's shifts, 36-39 % of a widened grid's at the default's levels,
// scored by the near stage). A row is summed in segments (left of the skipped shifts, between
// them above or below, right of them), each in chunks of kShiftChunk with its own differences.
template <typename Each>
void shift_grid(const HomographyLevel& Lt, const float* I, const float* clip, const Intrinsics& cc, const ShiftPixel* px,
                double* diff, int ou, int ov, int wu, int wv, int ring_u, int ring_v, ShiftSums* sums, Each&& each) {
  const bool ring = ring_u >= 0 && ou == 0 && ov == 0;
  const int seg[3][2] = {{ou - wu, ring ? -ring_u - 1 : ou + wu}, {-ring_u, ring_u}, {ring_u + 1, ou + wu}};
  const int nseg = ring ? 3 : 1;
  int prev[3] = {kNoRow, kNoRow, kNoRow};
  for (int j = ov - wv; j <= ov + wv; ++j)
    for (int g = 0, chunk = 0; g < nseg; ++g) {
      if (g == 1 && std::abs(j) <= ring_v) {  // (its chunks keep their indices: their differences are theirs)
        chunk += (seg[1][1] - seg[1][0] + kShiftChunk) / kShiftChunk;
        continue;
      }
      for (int i0 = seg[g][0]; i0 <= seg[g][1]; i0 += kShiftChunk, ++chunk) {
        const int n = std::min(kShiftChunk, seg[g][1] + 1 - i0);
        shift_row(Lt, I, clip, cc, px, i0, n, j, prev[g],
                  diff + static_cast<std::size_t>(kShiftDiff) * (i0 - ou + wu + chunk), sums);
        for (int e = 0; e < n; ++e) each(i0 + e, j, e);
      }
      prev[g] = j;
    }
}

Eigen::Matrix3d normalized(const Eigen::Matrix3d& G) {
  const double d = G.determinant();
  return d > 0 ? Eigen::Matrix3d(G / std::cbrt(d)) : G;
}

// G after the inverse compositional update by D = I + [p0 p1 p2; p3 p4 p5; p6 p7 0]: G D^-1, det 1.
Eigen::Matrix3d updated(const Eigen::Matrix3d& G, const Vector8d& dp) {
  Eigen::Matrix3d D;
  D << 1 + dp[0], dp[1], dp[2], dp[3], 1 + dp[4], dp[5], dp[6], dp[7], 1;
  return normalized(G * D.inverse());
}

// The largest motion (level pixels) of the level's image corners under the update
// D = I + [p0 p1 p2; p3 p4 p5; p6 p7 0], to first order.
double corner_motion(const Intrinsics& c, const Vector8d& p) {
  double m = 0;
  for (double x : {c.x_of_u(0), c.x_of_u(c.width - 1)})
    for (double y : {c.y_of_v(0), c.y_of_v(c.height - 1)}) {
      const double q = p[6] * x + p[7] * y;
      m = std::max(m, c.fx * std::abs(p[0] * x + p[1] * y + p[2] - x * q));
      m = std::max(m, c.fy * std::abs(p[3] * x + p[4] * y + p[5] - y * q));
    }
  return m;
}

// The largest distance (pixels of c) between a corner of c's image and its place under G.
double corner_distance(const Intrinsics& c, const Eigen::Matrix3d& G) {
  double m = 0;
  for (double x : {c.x_of_u(0), c.x_of_u(c.width - 1)})
    for (double y : {c.y_of_v(0), c.y_of_v(c.height - 1)}) {
      const Eigen::Vector3d q = G * Eigen::Vector3d(x, y, 1.0);
      m = std::max(m, std::hypot(c.fx * (q[0] / q[2] - x), c.fy * (q[1] / q[2] - y)));
    }
  return std::isfinite(m) ? m : INFINITY;
}

// Cholesky factor of an N x N SPD matrix (lower triangle, in place of a copy), and the
// solve. Written out: Eigen's fixed-size LDLT under -march with AVX-512 trips a GCC 12 false
// positive (-Wmaybe-uninitialized inside its packet reduction).
template <int N>
struct Cholesky {
  double l[N][N] = {};
  bool ok = false;
  template <class M>
  void compute(const M& A) {
    ok = true;
    for (int j = 0; j < N; ++j) {
      double d = A(j, j);
      for (int k = 0; k < j; ++k) d -= l[j][k] * l[j][k];
      if (!(d > 1e-12 * std::abs(A(j, j))) || !(d > 0)) {
        ok = false;
        return;
      }
      l[j][j] = std::sqrt(d);
      for (int i = j + 1; i < N; ++i) {
        double v = A(i, j);
        for (int k = 0; k < j; ++k) v -= l[i][k] * l[j][k];
        l[i][j] = v / l[j][j];
      }
    }
  }
  Eigen::Matrix<double, N, 1> solve(const Eigen::Matrix<double, N, 1>& b) const {
    Eigen::Matrix<double, N, 1> y, x;
    for (int i = 0; i < N; ++i) {
      double v = b[i];
      for (int k = 0; k < i; ++k) v -= l[i][k] * y[k];
      y[i] = v / l[i][i];
    }
    for (int i = N - 1; i >= 0; --i) {
      double v = y[i];
      for (int k = i + 1; k < N; ++k) v -= l[k][i] * x[k];
      x[i] = v / l[i][i];
    }
    return x;
  }
};

// The photometric coefficients that fit the pass best under the configured model (falling
// back to a simpler one when the taught pixels in view cannot fix it), and the compensated
// mean square residual in the taught image's units. False (ms infinite) when no model fits
// or the fit is not a change of light (gain or gradient out of bounds).
bool fit_photometric(const HomographyParams& p, const Intrinsics& cam, const Accum& a, Photo* out, double* ms) {
  *ms = INFINITY;
  if (a.count < 16 || !(a.wsum >= 16)) return false;
  const double n = a.wsum;
  Eigen::Matrix4d A;
  A << a.P[0], a.P[1], a.P[2], a.P[3], a.P[1], a.P[4], a.P[5], a.P[6], a.P[2], a.P[5], a.P[7], a.P[8], a.P[3], a.P[6],
      a.P[8], n;
  const Eigen::Vector4d q(a.q[0], a.q[1], a.q[2], a.q[3]);
  Eigen::Vector4d c(1, 0, 0, 0);
  bool solved = false;
  if (p.photometric >= 2) {
    Cholesky<4> ch;
    ch.compute(A);
    if (ch.ok) {
      c = ch.solve(q);
      solved = c.allFinite();
    }
  }
  if (!solved && p.photometric >= 1) {
    Eigen::Matrix2d A2;
    A2 << A(0, 0), A(0, 3), A(3, 0), A(3, 3);
    Cholesky<2> ch;
    ch.compute(A2);
    if (ch.ok) {
      const Eigen::Vector2d c2 = ch.solve(Eigen::Vector2d(q[0], q[3]));
      c << c2[0], 0, 0, c2[1];
      solved = c.allFinite();
    }
  }
  if (!solved) c << 1, 0, 0, 0;
  if (!(c[0] >= 1.0 / p.max_gain && c[0] <= p.max_gain)) return false;
  double grad = 0;  // the gradient's largest relative change of the gain at the image corners
  for (double x : {cam.x_of_u(0), cam.x_of_u(cam.width - 1)})
    for (double y : {cam.y_of_v(0), cam.y_of_v(cam.height - 1)}) grad = std::max(grad, std::abs(c[1] * x + c[2] * y));
  if (!(grad <= p.max_gradient * c[0])) return false;
  const double ssd = a.ii - 2.0 * c.dot(q) + c.dot(A * c);
  *ms = std::max(0.0, ssd) / (n * c[0] * c[0]);
  for (int i = 0; i < 4; ++i) out->c[i] = c[i];
  return std::isfinite(*ms);
}

// The robust cut of a pass after one with this median |e| (infinite when robust is off).
double robust_cut(const HomographyParams& p, double median_abs) {
  if (!(p.robust > 0)) return INFINITY;
  return p.robust * std::max(p.robust_floor / 255.0, kMadToSigma * median_abs);
}

// Gauss-Newton at one level from G and the photometric coefficients ph; returns the
// iterations run. a: the last pass. The Hessian of the pixels in view is summed on the first
// iteration and kept for the others (the set in view barely changes once the steps are
// small; the residual is exact, and with robust weights the fixed point, where the weighted
// gradient vanishes, does not depend on the Hessian). The coefficients are fitted again on
// every pass; a first pass that changes them much (a new light, a new candidate) only updates
// them, so that no geometric step is taken on an error of the wrong light. cut: the robust
// cut of the first pass, updated from every pass's errors; nullptr: unweighted throughout.
// start_cut (unweighted, cut nullptr): the robust cut of the first pass's errors, stored. reach:
// a first step that moves a corner more than this (level pixels) ends the run (the motion is
// beyond the level's reach). converged: set when a step ended under the tolerance.
// budget: pixels left for the passes (each pass spends its level's interior, a weighted pass that
// sums the Hessian kHessianPassCost times that; nullptr: none); a run that finds it spent stops
// before its next pass.
int align_level(const HomographyModel& m, const HomographyLevel& L, const float* I, const float* clip,
                const Intrinsics& ic, int iterations, Eigen::Matrix3d* G, Photo* ph, Accum* a, double* cut,
                double* start_cut = nullptr, double reach = INFINITY, bool* converged = nullptr,
                double* budget = nullptr) {
  const long interior = static_cast<long>(L.camera.width - 2) * (L.camera.height - 2);
  int it = 0;
  Cholesky<8> solver;
  bool stepped = false;
  if (converged) *converged = false;
  for (; it < iterations; ++it) {
    if (budget) {
      if (*budget <= 0) return it;
      *budget -= static_cast<double>(interior) * (it == 0 && cut ? kHessianPassCost : 1.0);
    }
    const bool first_median = start_cut && !cut && it == 0;
    accumulate(L, I, clip, ic, *G, *ph, it == 0, cut != nullptr || first_median, a, cut ? *cut : INFINITY);
    if (cut) *cut = robust_cut(m.params, a->median_abs);
    if (first_median) *start_cut = robust_cut(m.params, a->median_abs);
    if (a->count < 16 || overlap_of(*a, interior) < level_min_overlap(m.params, ic)) return it + 1;
    if (it == 0) solver.compute(a->H);
    if (!solver.ok) return it + 1;  // no texture in view to fix the eight parameters
    Photo fit = *ph;
    double ms = 0;
    const bool fitted = fit_photometric(m.params, L.camera, *a, &fit, &ms);
    const bool jump = fitted && (std::abs(fit.c[0] - ph->c[0]) > 0.02 * ph->c[0] || std::abs(fit.c[3] - ph->c[3]) > 0.02);
    const Vector8d dp = solver.solve(a->b);
    if (fitted) *ph = fit;
    if (jump && it + 1 < iterations) continue;
    if (!dp.allFinite()) return it + 1;
    const Eigen::Matrix3d Gn = updated(*G, dp);
    if (!Gn.allFinite()) return it + 1;
    const double motion = corner_motion(L.camera, dp);
    if (!stepped && motion > reach) return it + 1;
    stepped = true;
    *G = Gn;
    if (motion < m.params.tolerance) {
      if (converged) *converged = true;
      return it + 1;
    }
  }
  return it;
}

// A candidate's score on any level pair: the compensated mean square over the variance of the
// taught pixels used, (1 - rho^2) / rho^2 for their correlation rho with the frame, so that
// pairs of coarser (smoother) levels do not score better for being smooth.
double relative_score(const Accum& a, double ms) {
  const double n = a.wsum, mt = a.P[3] / n, vt = a.P[0] / n - mt * mt;
  return vt > 0 ? ms / vt : INFINITY;
}

// An acquisition candidate: the homography, its light, the level offset of its scale, its score.
struct Candidate {
  Eigen::Matrix3d G = Eigen::Matrix3d::Identity();
  Photo ph;
  double score = INFINITY;
  double rotation = 0, log_scale = 0;  // of the grid point it started from (acquisition)
  int grid = 0;  // that grid's scale step (acquisition: grid_pair's si)
  int lt = 0, lc = 0;  // the level pair it was scored on (taught, frame), and is refined from
};

// The N best (smallest score) candidates, sorted.
template <int N>
struct Best {
  Candidate at[N];
  int n = 0;
  void keep(const Candidate& c) {
    if (n == N && !(c.score < at[N - 1].score)) return;
    int pos = n < N ? n++ : N - 1;
    for (; pos > 0 && at[pos - 1].score > c.score; --pos) at[pos] = at[pos - 1];
    at[pos] = c;
  }
  // keep, one per neighbourhood: a candidate like a kept one (similar(kept, c)) replaces it
  // when better and is dropped otherwise, so that the N are N places, not the N shifts of one
  template <typename Similar>
  void keep_distinct(const Candidate& c, const Similar& similar) {
    if (n == N && !(c.score < at[N - 1].score)) return;  // (most of a grid: no neighbour to look for)
    for (int k = 0; k < n; ++k)
      if (similar(at[k], c)) {
        if (!(c.score < at[k].score)) return;
        for (int j = k; j + 1 < n; ++j) at[j] = at[j + 1];
        --n;
        break;
      }
    keep(c);
  }
};

// The finest level's final pass: the compensated residual, the overlap, the verification.
struct Verdict {
  double ms = INFINITY;  // compensated mean square (0-1 scale)
  double overlap = 0;
  Photo ph;
  bool photometric_ok = false;
  int textured = 0, agreeing = 0, occluded = 0;
  double min_zncc = 1;
  double outliers = 0;  // the fraction of the pixels used that the robust weights left out
  double cut = INFINITY;  // the robust weights' cut of the pass judged
  bool verified = false;
};

// The trust rule: a light that is a light, verified, enough of the taught image in view, and
// a residual under max_residual (the tracked frame's fallback and the result both use it).
bool trusted(const HomographyParams& p, const Eigen::Matrix3d& G, const Verdict& v) {
  return G.allFinite() && v.photometric_ok && v.verified && v.overlap >= p.min_overlap &&
         255.0 * std::sqrt(v.ms) <= p.max_residual;
}

Verdict verdict_of(const HomographyModel& m, const Accum& a, const CellSums* cells, const Eigen::Matrix3d& G,
                   const Photo& ph, int lt = 0);

// The judged pass: the taught level lt (0, or the one matching a frame much farther than taught)
// against the frame's finest level I. probe: a->beyond counts the pixels used with |e| at least
// this (INFINITY: not counted)
Verdict judge_alignment(const HomographyModel& m, int lt, const float* I, const float* clip, const Eigen::Matrix3d& G,
                        const Photo& ph, double cut, Accum* a, double probe = INFINITY) {
  const HomographyParams& p = m.params;
  const HomographyLevel& L = m.levels[lt];
  const int nc = std::min(p.verify_cells, kMaxVerifyCells);
  CellSums cells[kMaxVerifyCells * kMaxVerifyCells];
  accumulate(L, I, clip, m.levels[0].camera, G, ph, false, false, a, cut, nc > 0 ? cells : nullptr, nc, probe);
  Verdict v = verdict_of(m, *a, cells, G, ph, lt);
  v.cut = cut;
  return v;
}

// The verdict on a pass over the taught level lt (the finest, or the one matching a frame much
// farther than taught) at G in the light ph: its sums a, its cells' sums (verify_cells x
// verify_cells of them).
Verdict verdict_of(const HomographyModel& m, const Accum& a, const CellSums* cells, const Eigen::Matrix3d& G,
                   const Photo& ph, int lt) {
  const HomographyParams& p = m.params;
  const HomographyLevel& L = m.levels[lt];
  const int nc = std::min(p.verify_cells, kMaxVerifyCells);
  Verdict v;
  v.outliers = a.count > 0 ? static_cast<double>(a.outliers) / a.count : 0.0;
  v.overlap = overlap_of(a, static_cast<long>(L.camera.width - 2) * (L.camera.height - 2));
  v.ph = ph;
  v.photometric_ok = G.allFinite() && fit_photometric(p, L.camera, a, &v.ph, &v.ms);
  if (!v.photometric_ok) return v;
  if (nc == 0) {
    v.verified = true;
    return v;
  }
  // A cell informs when its texture stands out of the noise: its std at least verify_texture
  // and twice the median over the cells of their residual after a gain and bias of their own
  // (what noise and blur leave: a median, so that an occluder over a part of the view does
  // not raise it and hide the cells it covers). A fit that leaves fewer than half of the
  // textured cells informing is not verified: a wrong fit raises every cell's residual.
  constexpr int kCells = kMaxVerifyCells * kMaxVerifyCells;
  double sdt[kCells], zc[kCells], rc[kCells], oc[kCells];
  bool inview[kCells] = {};
  int nr = 0;
  const double tex = p.verify_texture / 255.0;
  for (int i = 0; i < nc * nc; ++i) {
    const CellSums& c = cells[i];
    if (c.n < 16 || 2 * c.n < c.total) continue;
    const double mt = c.t / c.n, mi = c.i / c.n;
    const double vt = c.tt / c.n - mt * mt, vi = c.ii / c.n - mi * mi, cov = c.ti / c.n - mt * mi;
    if (!(vt > 0) || std::sqrt(vt) < tex) continue;
    inview[i] = true;
    sdt[i] = std::sqrt(vt);
    zc[i] = vi > 0 ? cov / std::sqrt(vt * vi) : 0.0;
    oc[i] = c.outliers / c.n;
    rc[nr++] = std::max(0.0, vi - cov * cov / vt) / (v.ph.c[0] * v.ph.c[0]);
  }
  double noise = 0;
  if (nr > 0) {
    std::nth_element(rc, rc + nr / 2, rc + nr);
    noise = std::sqrt(rc[nr / 2]);
  }
  for (int i = 0; i < nc * nc; ++i) {
    if (!inview[i] || sdt[i] < 2.0 * noise) continue;
    ++v.textured;
    v.min_zncc = std::min(v.min_zncc, zc[i]);
    if (zc[i] >= p.verify_zncc)
      ++v.agreeing;
    else if (oc[i] > kOccludedCell)
      ++v.occluded;
  }
  if (2 * v.textured < nr) return v;  // verified stays false
  // A disagreeing cell whose pixels the robust weights largely left out is occluded (an
  // object in front, a changed part): it does not count against the fit, up to
  // verify_occluded of the textured cells. A wrong fit leaves its errors large everywhere,
  // the scale with them, and few outliers: its cells disagree without being occluded. Each cell
  // excused costs an agreeing one: at least 3 agree beyond the excused (a mirrored view fitted
  // on 39 % of the taught one, six textured cells in view, four agreeing and two excused, was
  // verified; the right half-view fits agree in 9-13 of 9-13).
  const int judged = v.textured - v.occluded;
  v.verified = v.agreeing >= 3 + v.occluded && v.agreeing >= p.verify_fraction * judged &&
               v.occluded <= p.verify_occluded * v.textured;
  return v;
}

// sqrt of a 2 x 2 symmetric positive definite matrix [a b; b c]: (S + sqrt(det S) I) / sqrt(tr S + 2 sqrt(det S))
Eigen::Matrix2d sqrt_spd(double a, double b, double c) {
  const double r = std::sqrt(a * c - b * b);
  Eigen::Matrix2d S;
  S << a + r, b, b, c + r;
  return S / std::sqrt(a + c + 2 * r);
}

// The level offset of G's scale (frame over taught): floor(log2 s + kPairBias), s the linear
// magnification at the taught image centre (the area's, det G / G22^3, square-rooted); 0 when
// not defined. The pair it gives, the taught level `offset` octaves coarser than the frame's
// level (or the frame's that many finer), shows the taught level to the frame magnified by
// [2^-kPairBias, 2^(1 - kPairBias)): [0.84, 1.68). The taught level is never much finer than
// the frame sees it: detail the frame lacks is not fitted as a loss of contrast. Rounding
// (0.71 to 1.41) paired grass seen at 0.35-0.39 of its taught size, near the boundary, with the
// taught level it saw at 0.7-0.78: fits with a gain of 0.52-0.57 and a residual of 6 frame after
// frame, Gauss-Newton at its caps, tracking lost and the search's fit refused; at 1.4-1.56 the
// gain is 0.92-1.0 and the residual 1.7-2.4 (the thesis's 3.4.1 large motions, traced). Frames
// near the taught scale (0.84 to 1.68) keep the finest pair.
constexpr double kPairBias = 0.25;
int level_offset(const Eigen::Matrix3d& G) {
  const double mag = G.determinant() / (G(2, 2) * G(2, 2) * G(2, 2));
  return mag > 0 && std::isfinite(mag) ? static_cast<int>(std::floor(0.5 * std::log2(mag) + kPairBias)) : 0;
}

}  // namespace

IntensitySpread intensity_spread(const double* I, const Intrinsics& c, double noise) {
  IntensitySpread s;
  constexpr int kBins = 1024;
  long hist[kBins] = {};
  const long n = static_cast<long>(c.width) * c.height;
  for (long i = 0; i < n; ++i)
    if (I[i] >= 0) ++hist[static_cast<int>(std::min(I[i] * kBins, kBins - 1.0))];  // (any value: no overflow)
  long acc = 0;
  int b = 0;
  for (; b < kBins - 1; ++b)
    if ((acc += hist[b]) >= n / 20) break;
  const double floor = (b + 1.0) / kBins + 3.0 * kSmoothedNoise * (std::isfinite(noise) ? noise : 0.0);
  double m0 = 0, mx = 0, my = 0, mxx = 0, mxy = 0, myy = 0, peak = 0;
  for (int v = 0; v < c.height; ++v) {
    const double y = c.y_of_v(v);
    const double* row = I + static_cast<std::size_t>(v) * c.width;
    double r0 = 0, rx = 0, rxx = 0;
    for (int u = 0; u < c.width; ++u) {
      const double w = row[u] - floor;
      if (!(w > 0)) continue;
      const double x = c.x_of_u(u);
      r0 += w;
      rx += w * x;
      rxx += w * x * x;
      peak = std::max(peak, w);
    }
    m0 += r0;
    mx += rx;
    my += r0 * y;
    mxx += rxx;
    mxy += rx * y;
    myy += r0 * y * y;
  }
  if (!(m0 > 0) || !std::isfinite(m0) || m0 < 16 * peak) return s;
  s.mass = m0 * c.pixel_area();
  s.xg = mx / m0;
  s.yg = my / m0;
  s.sxx = mxx / m0 - s.xg * s.xg;
  s.sxy = mxy / m0 - s.xg * s.yg;
  s.syy = myy / m0 - s.yg * s.yg;
  s.ok = s.sxx > 0 && s.syy > 0 && s.sxx * s.syy - s.sxy * s.sxy > 1e-6 * (s.sxx + s.syy) * (s.sxx + s.syy);
  return s;
}

HomographyModel make_homography_model(const Intrinsics& camera, const HomographyParams& params,
                                      const ImageView& desired, double z_star) {
  if (!camera.valid()) throw std::invalid_argument("homography: invalid camera");
  if (!desired.consistent() || desired.width != camera.width || desired.height != camera.height)
    throw std::invalid_argument("homography: the desired image does not match the camera");
  if (camera.width < 8 || camera.height < 8) throw std::invalid_argument("homography: image smaller than 8 x 8");
  if (!(params.coarsest_width >= 8) || params.finest_width < 0 || params.iterations < 1 || params.acquisition_starts < 1 ||
      !(params.tolerance > 0) || !(params.acquisition_range >= 0 && params.acquisition_range <= 2) ||
      !(params.acquisition_max_rotation >= 0 && params.acquisition_max_rotation <= M_PI) || !(params.min_overlap > 0 && params.min_overlap <= 1) || !(params.max_residual > 0) ||
      params.photometric < 0 || params.photometric > 2 || !(params.max_gain >= 1) || !(params.max_gradient >= 0) ||
      params.verify_cells < 0 || params.verify_cells > kMaxVerifyCells || !(params.verify_zncc >= -1 && params.verify_zncc <= 1) ||
      !(params.verify_fraction >= 0 && params.verify_fraction <= 1) || !(params.verify_texture >= 0) ||
      !(params.acquisition_max_scale >= 1 && params.acquisition_max_scale <= 8) || params.acquisition_scale_steps < 1 ||
      params.acquisition_scale_steps > 8 || params.acquisition_moment_starts < 0 || params.acquisition_moment_starts > 360 ||
      !(params.match_noise >= 0 && std::isfinite(params.match_noise)) ||
      !(params.match_residual >= 0 && std::isfinite(params.match_residual)))
    throw std::invalid_argument("homography: parameters out of range");
  if (!(z_star > 0)) throw std::invalid_argument("homography: z_star must be positive");
  HomographyModel m;
  m.full = camera;
  m.params = params;
  m.z_star = z_star;
  for (const auto& [k, c] : level_cameras(camera, params)) {
    HomographyLevel L;
    L.k = k;
    L.index = static_cast<int>(m.levels.size());
    L.camera = c;
    L.desired.assign(pixels(c), 0.0);
    L.x.resize(c.width);
    L.y.resize(c.height);
    for (int u = 0; u < c.width; ++u) L.x[u] = c.x_of_u(u);
    for (int v = 0; v < c.height; ++v) L.y[v] = c.y_of_v(v);
    m.levels.push_back(std::move(L));
  }
  const std::size_t n0 = pixels(m.levels[0].camera);
  std::vector<double> raw(n0), raw2(n0), tmp(n0);
  std::vector<std::vector<double>> lv;
  for (const auto& L : m.levels) lv.emplace_back(L.desired.size());
  std::vector<std::vector<double>> cl;
  for (const auto& L : m.levels) cl.emplace_back(L.desired.size());
  build_clipped(m, desired, raw.data(), raw2.data(), tmp.data(), cl.data(), true);
  for (std::size_t l = 0; l < m.levels.size(); ++l) {
    m.levels[l].clipped.assign(cl[l].size() + kOct, 0.0f);
    std::copy(cl[l].begin(), cl[l].end(), m.levels[l].clipped.begin());
  }
  build_pyramid(m, desired, raw.data(), raw2.data(), tmp.data(), lv.data(), &m.noise, cl[0].data());
  m.spread = intensity_spread(lv[0].data(), m.levels[0].camera, m.noise);
  for (std::size_t l = 0; l < m.levels.size(); ++l) {
    HomographyLevel& L = m.levels[l];
    L.desired = lv[l];
    const int W = L.camera.width, H = L.camera.height;
    L.sd_stride = (W - 2 + kOct - 1) / kOct * kOct;
    auto padded = [](const std::vector<double>& from) {
      std::vector<float> to(from.size() + kOct, 0.0f);
      std::copy(from.begin(), from.end(), to.begin());
      return to;
    };
    L.desired_f = padded(L.desired);
    L.xf = padded(L.x);
    L.sd.assign(static_cast<std::size_t>(H - 2) * 8 * L.sd_stride, 0.0f);
    for (int v = 1; v < H - 1; ++v)
      for (int u = 1; u < W - 1; ++u) {
        const double* T = L.desired.data() + static_cast<std::size_t>(v) * W + u;
        const double gx = 0.5 * L.camera.fx * (T[1] - T[-1]);
        const double gy = 0.5 * L.camera.fy * (T[W] - T[-W]);
        const double x = L.x[u], y = L.y[v], r = gx * x + gy * y;
        // d(x', y') / dp at p = 0 for G = I + [p0 p1 p2; p3 p4 p5; p6 p7 0]
        const double s[8] = {gx * x, gx * y, gx, gy * x, gy * y, gy, -x * r, -y * r};
        static_assert(kOct == 8, "sd_index: groups of 8");
        double sf[8];
        for (int i = 0; i < 8; ++i) {
          L.sd[L.sd_index(u, v, i)] = static_cast<float>(s[i]);
          sf[i] = static_cast<float>(s[i]);
        }
        int k = 0;
        for (int i = 0; i < 8; ++i)
          for (int j = i; j < 8; ++j) L.hessian[k++] += sf[i] * sf[j];
      }
  }
  return m;
}

namespace {
// The frame's levels for the pass: in single precision, and each pixel's worst clipped fraction
// over its 2 x 2 bilinear support at its top-left pixel (the last row and column: their own).
PHOMO_HOT void to_pass_levels(const HomographyModel& m, HomographyData& d) {
  for (std::size_t l = 0; l < m.levels.size(); ++l) {
    const std::vector<double>& I = d.current[l];
    const int pad = pass_pad(m.levels[l].camera.width);
    float* o = d.current_f[l].data() + pad;
    for (std::size_t i = 0; i < I.size(); ++i) o[i] = static_cast<float>(I[i]);
    if (d.unclipped) continue;
    const int W = m.levels[l].camera.width, H = m.levels[l].camera.height;
    const double* c = d.clipped[l].data();
    float* w = d.clipped4_f[l].data() + pad;
    for (int v = 0; v < H; ++v) {
      const double* r0 = c + static_cast<std::size_t>(v) * W;
      const double* r1 = v + 1 < H ? r0 + W : r0;
      float* wr = w + static_cast<std::size_t>(v) * W;
      for (int u = 0; u + 1 < W; ++u)
        wr[u] = static_cast<float>(std::max(std::max(r0[u], r0[u + 1]), std::max(r1[u], r1[u + 1])));
      wr[W - 1] = static_cast<float>(std::max(r0[W - 1], r1[W - 1]));
    }
  }
}
}  // namespace

HomographyData make_homography_data(const HomographyModel& model) {
  HomographyData d;
  for (const auto& L : model.levels) d.current.emplace_back(L.desired.size(), 0.0);
  d.scratch.assign(3 * model.levels[0].desired.size(), 0.0);
  for (const auto& L : model.levels) d.clipped.emplace_back(L.desired.size(), 0.0);
  for (const auto& L : model.levels) d.current_f.emplace_back(L.desired.size() + 2 * pass_pad(L.camera.width), 0.0f);
  for (const auto& L : model.levels) d.clipped4_f.emplace_back(L.desired.size() + 2 * pass_pad(L.camera.width), 0.0f);
  // the search's grid: the largest taught level of its scales' pairs, near and widened
  std::size_t grid = 0, diff = 0;
  for (int si = 0; si <= 2 * grid_scales(model.params); ++si)
    for (bool wide : {false, true}) {
      int lt = 0, lc = 0, shu = 0, shv = 0, wu = 0, wv = 0;
      grid_pair(model, si, wide, &lt, &lc);
      const Intrinsics& ct = model.levels[static_cast<std::size_t>(lt)].camera;
      grid = std::max(grid, static_cast<std::size_t>(ct.width - 2) * (ct.height - 2));
      grid_shifts(model.params, model.levels[static_cast<std::size_t>(lc)].camera, wide, &shu, &shv, &wu, &wv);
      diff = std::max(diff, shift_diff_size(wu));
    }
  d.shift_pixels.assign(grid, ShiftPixel{});
  d.shift_diff.assign(diff, 0.0);
  return d;
}

MomentStatus prepare_homography_frame(const HomographyModel& m, HomographyData& d, const ImageView& image) {
  d.prepared = false;
  if (!image.consistent()) return MomentStatus::bad_image;
  if (image.width != m.full.width || image.height != m.full.height) return MomentStatus::size_mismatch;
  const std::size_t n0 = m.levels[0].desired.size();
  d.unclipped = !build_clipped(m, image, d.scratch.data(), d.scratch.data() + n0, d.scratch.data() + 2 * n0,
                                d.clipped.data(), false);
  d.noise = NAN;
  build_pyramid(m, image, d.scratch.data(), d.scratch.data() + n0, d.scratch.data() + 2 * n0, d.current.data(), &d.noise,
                d.unclipped ? nullptr : d.clipped[0].data());
  to_pass_levels(m, d);
  d.prepared = true;
  return MomentStatus::ok;
}

MomentStatus align_homography(const HomographyModel& m, HomographyData& d, const ImageView& image,
                              HomographyResult* out) {
  *out = HomographyResult{};
  if (const MomentStatus st = prepare_homography_frame(m, d, image); st != MomentStatus::ok) return st;
  return align_prepared_homography(m, d, out);
}

MomentStatus align_prepared_homography(const HomographyModel& m, HomographyData& d, HomographyResult* out) {
  *out = HomographyResult{};
  if (!d.prepared) return MomentStatus::bad_image;
  d.prepared = false;  // one alignment per frame prepared
  d.retry = d.retry_near = false;
  const double noise = d.noise;
  Accum a;
  Eigen::Matrix3d G = d.G;
  Photo ph;
  if (d.valid) std::copy(d.photo, d.photo + 4, ph.c);
  const int top = static_cast<int>(m.levels.size()) - 1;
  // the frame's clipped fractions at a level (nullptr: none clipped, nothing to look up)
  auto frame_clip = [&](int l) -> const float* {
    return d.unclipped ? nullptr : d.clipped4_f[l].data() + pass_pad(m.levels[l].camera.width);
  };
  auto frame_level = [&](int l) { return d.current_f[l].data() + pass_pad(m.levels[l].camera.width); };
  // one level pair: the taught level lt against the frame's level lc
  // the near stage's budget (pixels of passes left; infinite otherwise), spent by the passes of
  // refine and align_pair
  double budget = INFINITY;
  auto spend = [&](const HomographyLevel& L) {
    budget -= static_cast<double>(L.camera.width - 2) * (L.camera.height - 2);
  };
  auto align_pair = [&](int lt, int lc, int iterations, Eigen::Matrix3d* Gc, Photo* pc, double* cut) {
    out->iterations += align_level(m, m.levels[lt], frame_level(lc), frame_clip(lc), m.levels[lc].camera,
                                   iterations, Gc, pc, &a, cut, nullptr, INFINITY, nullptr,
                                   std::isfinite(budget) ? &budget : nullptr);
  };
  // coarse to fine from the pair (lt, lc) (lt = lc: the same level; a finer taught level for
  // a camera nearer than taught, a finer frame level for one farther), then the finest
  // levels paired and judged
  // levels, the robust scale carried from each level to the next. The first level's scale
  // comes from a pass at the start (the previous frame's alignment and light, or the
  // candidate's): an occluder that arrived since is left out from the first step, before it
  // can pull the light and the pose.
  // A tracked frame (tracking true) is weighted only when its start shows outliers: at least
  // kMinOutliers of the start level's pixels beyond the cut. A clean view is then the plain
  // least-squares fit, frame after frame (the weights, coming and going on a few pixels near
  // the cut, made the estimate jitter at the goal and tripled a frame's cost); a frame acquired
  // afresh is always weighted.
  auto refine = [&](Eigen::Matrix3d* Gc, Photo* pc, int lt, int lc, bool tracking = false) {
    const bool paired = lt == lc;
    double cut = INFINITY;
    bool start_done = false;  // the start pair already fitted plainly, and that is kept
    if (m.params.robust > 0) {
      const HomographyLevel& Ls = m.levels[lt];
      const Intrinsics& cl = m.levels[lc].camera;
      // A tracked frame is weighted only when its start pair, fitted plainly, shows outliers
      // (at least kMinOutliers beyond the cut). Counted at the unfitted start, the motion since
      // the last frame (a few pixels of a fast approach) made errors beyond the cut that are no
      // outliers: a fifth of the frames of a fast closed loop were weighted and ended on the
      // iteration cap unconverged (residual 0.7, 10 % "outliers"). A frame with outliers is
      // weighted from its start as before, not from the plain fit an occluder has pulled.
      // The cut is the start's (the scale of its errors, motion included), so that a plain fit
      // an occluder pulled far, whose errors are all large, does not set a scale that hides it.
      accumulate(Ls, frame_level(lc), frame_clip(lc), cl, *Gc, *pc, false, true, &a);
      spend(Ls);
      cut = robust_cut(m.params, a.median_abs);
      if (tracking) {
        const Eigen::Matrix3d G0 = *Gc;
        const Photo p0 = *pc;
        align_pair(lt, lc, m.params.iterations, Gc, pc, nullptr);
        accumulate(Ls, frame_level(lc), frame_clip(lc), cl, *Gc, *pc, false, false, &a, cut);
        spend(Ls);
        start_done = !(a.outliers >= kMinOutliers * a.count);
        if (start_done) {
          cut = INFINITY;
        } else {
          *Gc = G0;
          *pc = p0;
        }
      }
    }
    // unweighted stays unweighted for the frame: align_level's passes keep the cut they are given
    const bool weighted = std::isfinite(cut);
    if (start_done) --lt, --lc;
    // An acquisition's candidate whose light no longer fits at the end of a level (the gain or
    // its gradient beyond what a change of light is, or too little of the view left) is a wrong
    // place: it is given up there rather than refined through the finer levels, 15 passes each,
    // to be refused at the end (the bench's 1280 x 960 first frame: four such candidates, 340 M
    // instructions of passes; the one found came after them).
    for (; lt >= 0 && lc >= 0; --lt, --lc) {
      align_pair(lt, lc, m.params.iterations, Gc, pc, weighted ? &cut : nullptr);
      if (!tracking && (lt > 0 || lc > 0)) {
        Photo fit = *pc;
        double ms = INFINITY;
        if (!enough_view(a, m.levels[lt], m.levels[lc].camera, m.params) ||
            !fit_photometric(m.params, m.levels[lt].camera, a, &fit, &ms))
          return Verdict{};
      }
    }
    // A frame much farther than taught (its scale's level offset below 0: under 0.84 of the taught
    // size) ends, and is judged, on the pair that matches that scale: the frame's finest level
    // against the taught level that is as coarse as the frame sees the target. The taught image's
    // finer detail is not in such a frame; at the finest taught level it reads as a loss of
    // contrast (grass seen at 0.4 of its taught size: a gain of 0.39 and a bias of 73 grey levels
    // fitted, no cell judged, never verified). Any other frame ends on the finest pair.
    int jt = 0;
    if (!paired) {
      jt = std::clamp(-level_offset(*Gc), 0, top);
      align_pair(jt, 0, m.params.iterations, Gc, pc, weighted ? &cut : nullptr);
    }
    if (!(budget > 0)) return Verdict{};  // the near stage's budget spent: its caller runs the rest
    return judge_alignment(m, jt, frame_level(0), frame_clip(0), *Gc, *pc, cut, &a);
  };
  // the pair a scale s (frame over taught) starts on: the level offset floor(log2 s + kPairBias),
  // as coarse as the pyramid allows
  auto start_pair = [&](int offset, int* lt, int* lc) {
    offset = std::clamp(offset, -top, top);
    *lc = top - std::max(0, -offset);
    *lt = *lc - offset;
  };
  // A tracked frame first at the finest pair alone, unweighted: Gauss-Newton whose every pass
  // is also the judge's (the verification's cells summed in it), so that a frame converged at
  // once costs one pass. Converged when a step would move no corner more than kFineToleranceScale
  // times the tolerance: judged at that pass's G, the step then taken. True when trusted with no outliers
  // (fewer than kMinOutliers beyond the cut of the start's errors); false, G and ph left
  // anywhere, when the first step moves a corner more than kFineReach (the motion is beyond
  // the finest level's reach), kFineIterations do not converge, or the result is not trusted.
  auto fine_first = [&](Eigen::Matrix3d* Gc, Photo* pc, Verdict* v) {
    const HomographyLevel& L0 = m.levels[0];
    const Intrinsics& c0 = L0.camera;
    const long interior = static_cast<long>(c0.width - 2) * (c0.height - 2);
    const int nc = std::min(m.params.verify_cells, kMaxVerifyCells);
    const bool robust = m.params.robust > 0;
    CellSums cells[kMaxVerifyCells * kMaxVerifyCells];
    long hist[kErrorHistogram + 1];
    double cut0 = INFINITY;
    Cholesky<8> solver;
    bool stepped = false;
    for (int it = 0; it < kFineIterations; ++it) {
      std::fill(cells, cells + kMaxVerifyCells * kMaxVerifyCells, CellSums{});
      accumulate(L0, frame_level(0), frame_clip(0), c0, *Gc, *pc, it == 0, it == 0 && robust, &a, INFINITY,
                 nc > 0 ? cells : nullptr, nc, cut0, hist);
      spend(L0);  // (unweighted: the template's Hessian, a plain pass's cost)
      ++out->iterations;
      long beyond = a.beyond;
      if (it == 0 && robust) {  // the start's cut, and the pixels beyond it from the pass's histogram
        cut0 = robust_cut(m.params, a.median_abs);
        beyond = 0;
        for (int bin = std::min(kErrorHistogram, static_cast<int>(cut0 * kErrorBins)); bin <= kErrorHistogram; ++bin)
          beyond += hist[bin];
      }
      if (a.count < 16 || overlap_of(a, interior) < m.params.min_overlap) return false;
      if (it == 0) solver.compute(a.H);
      if (!solver.ok) return false;
      Photo fit = *pc;
      double ms = 0;
      const bool fitted = fit_photometric(m.params, c0, a, &fit, &ms);
      const bool jump = fitted && (std::abs(fit.c[0] - pc->c[0]) > 0.02 * pc->c[0] || std::abs(fit.c[3] - pc->c[3]) > 0.02);
      const Vector8d dp = solver.solve(a.b);
      if (!dp.allFinite()) return false;
      const double motion = corner_motion(c0, dp);
      if (!jump && motion < kFineToleranceScale * m.params.tolerance) {
        // judged at this pass's G; the last step taken all the same, so that the estimate follows
        // a camera that moves less than the tolerance a frame (without it the estimate froze
        // until the motion added up: brick's 4.5.1 took 137 frames to settle for 113)
        *v = verdict_of(m, a, cells, *Gc, *pc);
        const Eigen::Matrix3d Gn = updated(*Gc, dp);
        if (Gn.allFinite()) *Gc = Gn;
        return trusted(m.params, *Gc, *v) && !(robust && beyond >= kMinOutliers * a.count);
      }
      if (fitted) *pc = fit;
      if (jump) continue;  // no geometric step on an error of the wrong light
      if (!stepped && motion > kFineReach) return false;
      stepped = true;
      const Eigen::Matrix3d Gn = updated(*Gc, dp);
      if (!Gn.allFinite()) return false;
      *Gc = Gn;
    }
    return false;
  };
  Verdict best;
  if (d.valid) {
    // on the level pair of the previous frame's scale
    const int off = level_offset(G);
    int lt = top, lc = top;
    start_pair(off, &lt, &lc);
    // A tracked frame starts kTrackLevels above the finest pair: a frame's motion is a pixel or
    // two there, and the coarsest levels' wide supports, blurred and partly clipped, have optima
    // of their own that a start already at the answer can be pulled away to (a gain of 1.25 on
    // the astronaut: 0.1 of the view at the coarsest level, not recovered below). A start that
    // does not verify there runs again coarse to fine from the top, from the same start.
    // The two parts can run apart (TrackStage): the near start on the frame path, the run from
    // the top beside it. Neither level of the pair is more than kTrackLevels above the finest: a
    // frame at half the taught scale or less started on the coarsest taught level, where a 0.6 m
    // target seen from afar is a blob of 9 pixels, and every second frame was lost there (the
    // thesis's 3.4.1 large motions, traced) and acquired again.
    const int down = std::max(0, std::max(lt, lc) - kTrackLevels);
    const Eigen::Matrix3d G0 = G;
    const Photo ph0 = ph;
    const bool near = d.stage != TrackStage::from_top || down == 0;
    // First at the finest pair alone, unweighted, when the frame's scale is the taught one: a
    // frame that moved less than the finest level's reach (kFineReach: its first step tells)
    // converges there in a step or two, and is judged at once; one that moved more, or shows
    // outliers (beyond the cut of its start's errors), or is not trusted, starts again from G0
    // kTrackLevels above as before.
    bool fine = false;
    // The near stage's budget covers its every pass, the finest-level start's included: that start
    // runs whole (at most kFineIterations plain passes, 5 of the 8 the budget holds at the default's
    // 320 x 240 finest level), and what it spent the run from three levels up no longer has (a
    // refused frame's near part ran 5 passes more than the budget before: 11 ms on a quiet machine).
    if (d.stage == TrackStage::near) budget = kNearBudgetPixels;
    auto note_near = [&]() {
      if (d.stage == TrackStage::near && std::isfinite(budget)) out->near_spent = kNearBudgetPixels - budget;
    };
    if (near && lt == lc && d.stage != TrackStage::rest) {
      // from the motion of the last two frames continued (the camera's motion changes little
      // from a frame to the next); the runs from kTrackLevels up start from the last alignment
      if (d.tracked) {
        const Eigen::Matrix3d P = normalized(G * d.G_before.inverse() * G);
        if (P.allFinite()) G = P;
      }
      fine = fine_first(&G, &ph, &best);
      note_near();
      if (!fine) {
        G = G0;
        ph = ph0;
      }
    }
    if (near && !fine) {
      best = refine(&G, &ph, lt - down, lc - down, true);
      note_near();
      if (d.stage == TrackStage::near && budget <= 0) {
        // over its budget: the caller runs the rest (stage rest) on the same levels, from the same start
        d.retry = d.retry_near = true;
        d.prepared = true;
        out->ok = false;
        return MomentStatus::ok;
      }
      budget = INFINITY;
    }
    if (!fine && (!near || (!trusted(m.params, G, best) && down > 0))) {
      if (near && d.stage == TrackStage::near) {
        // not run here: the caller runs it (stage from_top) on the same levels, from the same start
        d.retry = true;
        d.prepared = true;
        out->ok = false;
        return MomentStatus::ok;
      }
      G = G0;
      ph = ph0;
      best = refine(&G, &ph, lt, lc, true);
    }
  } else {
    // acquisition: every start at the coarsest level; the candidates with the smallest
    // residuals there refined in turn, the first that fits at the finest level and is
    // verified kept (a wrong alignment on a few blurred pixels can fit the coarsest level best)
    out->acquired = true;
    // a grid of rotations about the optical axis, scales and shifts of whole coarsest pixels,
    // scored by the compensated residual alone; the best kGrid scored again with robust
    // weights (an occluder over a part of the view pulls every candidate's light fit), the
    // best kCandidates of them refined by Gauss-Newton there
    constexpr int kGrid = 32, kCandidates = 8;
    // the widened stage's places scored on the near stage's pair, and the shifts of the pair a
    // level finer within this many of its pixels of each, scored again there (grid_stage)
    constexpr int kWideCoarse = 64, kWideWindow = 2;
    constexpr int kHalfTurnPlaces = 128, kHalfTurnWindow = 4;
    // Neighbours on the grid score alike: the best 32 were the shifts, scales and rotations of
    // one place (texture9, a start of 4.5.1: 32 around a wrong place, the right one not among
    // them, never acquired). The grid keeps one per neighbourhood: candidates are alike when
    // their scales are a step apart or less, their rotations a step apart or less, and they
    // put the taught centre within kAlikePixels coarsest pixels of each other.
    const double step_rot = 2.0 * M_PI / m.params.acquisition_starts + 1e-9;
    const double step_scale = std::log(2.0) / m.params.acquisition_scale_steps + 1e-9;
    const double alike = kAlikePixels / m.levels[top].camera.fx;
    auto similar = [&](const Candidate& a, const Candidate& b) {
      return std::abs(std::remainder(a.rotation - b.rotation, 2.0 * M_PI)) <= step_rot &&
             std::abs(a.log_scale - b.log_scale) <= step_scale &&
             std::hypot(a.G(0, 2) - b.G(0, 2), a.G(1, 2) - b.G(1, 2)) <= alike;
    };
    const Photo unit;
    // a candidate's score on its level pair (lt, lc) after one pass in its fitted light (the robust cut
    // from its errors) and one weighted pass; false when it fits no longer
    auto rescore = [&](Candidate* c, double cut) {
      const int lt = c->lt, lc = c->lc;
      const HomographyLevel& Lt = m.levels[lt];
      const Intrinsics& cc = m.levels[lc].camera;
      if (!std::isfinite(cut)) {
        accumulate(Lt, frame_level(lc), frame_clip(lc), cc, c->G, c->ph, false, true, &a);
        cut = robust_cut(m.params, a.median_abs);
      }
      accumulate(Lt, frame_level(lc), frame_clip(lc), cc, c->G, c->ph, false, false, &a, cut);
      double msc = INFINITY;
      if (overlap_of(a, static_cast<long>(Lt.camera.width - 2) * (Lt.camera.height - 2)) < level_min_overlap(m.params, cc) ||
          !c->G.allFinite() || !fit_photometric(m.params, Lt.camera, a, &c->ph, &msc))
        return false;
      c->score = relative_score(a, msc);
      return true;
    };
    const double accept = m.params.accept_residual / 255.0;
    bool best_verified = false;
    // a candidate refined from the pair (lt, lc); kept when better: a verified fit before any
    // unverified one, then the smaller residual. True once a verified fit reaches accept.
    // The taught view's self-match (homography_self_match): a fit is a place elsewhere when its
    // corners are kSelfMatchPixels or more from the identity's and the goal's basin does not reach
    // it: on the way there (G's entries interpolated from the identity's, kSelfMatchPath points)
    // the view fits worse than at either end. A fit on the goal's own basin, a few pixels off along
    // a direction the view barely constrains (the painting seen whole from 1.8 m: a tilt, 1.5 grey
    // levels for a noise of 0.85; rocket's view 25 pixels off), rises from the identity all the
    // way; a period off (up to four: a half period is on the way) crosses places a half period off.
    // Every point, the place itself included, by one unweighted pass in its own fitted light (a
    // judged residual leaves its outliers out).
    auto elsewhere = [&](const Eigen::Matrix3d& Gp) {
      const HomographyLevel& L0 = m.levels[0];
      if (!(corner_distance(L0.camera, Gp) >= kSelfMatchPixels) || !(std::abs(Gp(2, 2)) > 0)) return false;
      const Eigen::Matrix3d Gn = Gp / Gp(2, 2);
      auto residual_at = [&](double t) {
        const Eigen::Matrix3d Gt = (1 - t) * Eigen::Matrix3d::Identity() + t * Gn;
        accumulate(L0, frame_level(0), frame_clip(0), L0.camera, Gt, Photo{}, false, false, &a);
        Photo fit;
        double ms = INFINITY;
        return fit_photometric(m.params, L0.camera, a, &fit, &ms) ? 255.0 * std::sqrt(ms) : INFINITY;
      };
      double worst = 0;
      for (int k = 1; k < kSelfMatchPath; ++k) worst = std::max(worst, residual_at(static_cast<double>(k) / kSelfMatchPath));
      return worst > 2.0 * residual_at(1.0) + m.params.match_residual;
    };
    auto try_candidate = [&](const Candidate& c, int lt, int lc) {
      Eigen::Matrix3d Gc = c.G;
      Photo pc = c.ph;
      const Verdict v = refine(&Gc, &pc, lt, lc);
      if (d.self_match && !elsewhere(Gc)) return false;  // (the goal again is no place elsewhere)
      if ((v.verified && !best_verified) || (v.verified == best_verified && v.ms < best.ms)) {
        best = v;
        best_verified = v.verified;
        G = Gc;
      }
      return best_verified && best.ms <= accept * accept;
    };
    // a shift of a grid (i, j on the frame level of the pair lt, lc; its sums in lane e) as a
    // candidate, kept in *best when enough of the view is in it and its light fits
    ShiftSums sums;
    auto grid_candidate = [&](auto* best, auto* also, int e, int i, int j, int lt, int lc, int si,
                              const Eigen::Matrix3d& S, double th, double sc) {
      const HomographyLevel& Lt = m.levels[lt];
      const Intrinsics& cc = m.levels[lc].camera;
      shift_accum(sums, e, Lt, cc, S.determinant(), &a);
      if (!enough_view(a, Lt, cc, m.params)) return;
      Candidate c;
      c.G = S;
      c.G(0, 2) = i / cc.fx;
      c.G(1, 2) = j / cc.fy;
      c.lt = lt;
      c.lc = lc;
      c.grid = si;
      c.rotation = th;
      c.log_scale = std::log(sc);
      double msc = INFINITY;
      if (fit_photometric(m.params, Lt.camera, a, &c.ph, &msc)) {
        c.score = relative_score(a, msc);
        best->keep_distinct(c, similar);
        if (also) also->keep_distinct(c, similar);
      }
    };
    // every grid of the search: f(si, th, S, lt, lc, sc) for each scale step si (the near stage's
    // level pair of its scale) and rotation th (turn: the rotations halfway between the steps)
    auto each_grid = [&](double turn, auto&& f) {
      for (int si = 0; si <= 2 * grid_scales(m.params); ++si) {
        int lt = 0, lc = 0;
        const double sc = grid_pair(m, si, false, &lt, &lc);
        for (int s = 0; s < m.params.acquisition_starts; ++s) {
          // 0, +-step, +-2 step, ... within the largest rotation allowed
          const int k = (s + 1) / 2 * (s % 2 ? 1 : -1);
          const double th = 2.0 * M_PI * (k + turn) / m.params.acquisition_starts;
          if (std::abs(th) > m.params.acquisition_max_rotation + 1e-12 || (s > 0 && std::abs(th) > M_PI - 1e-12 && k < 0))
            continue;
          f(si, th, grid_similarity(sc * std::cos(th), sc * std::sin(th)), lt, lc, sc);
        }
      }
    };
    // every grid's shifts on the near stage's pairs into *best: those within acquisition_range, or
    // (annulus) those beyond it out to the widened stage's extent
    auto score_grids = [&](bool annulus, double turn, auto* best, auto* also) {
      each_grid(turn, [&](int si, double th, const Eigen::Matrix3d& S, int lt, int lc, double sc) {
        const Intrinsics& cc = m.levels[lc].camera;
        int shu = 0, shv = 0, wu = 0, wv = 0;
        grid_shifts(m.params, cc, annulus, &shu, &shv, &wu, &wv);
        shift_pixels(m.levels[lt], cc, S, 0, 0, wu, wv, d.shift_pixels.data());
        shift_grid(m.levels[lt], frame_level(lc), frame_clip(lc), cc, d.shift_pixels.data(), d.shift_diff.data(), 0, 0,
                   wu, wv, annulus ? shu : -1, shv, &sums,
                   [&](int i, int j, int e) { grid_candidate(best, also, e, i, j, lt, lc, si, S, th, sc); });
      });
    };
    // One stage of the grid search, its best candidates refined in turn; true once one is
    // accepted. Stage near: every shift within acquisition_range, one pixel of the pair's frame
    // level apart, every shift's score summed at once, a row of shifts at a time (shift_row).
    // Stage wide: the shifts beyond acquisition_range only. With half the taught view out of the
    // frame the coarsest level keeps a strip of 4-5 of its 15 rows in view, too few to tell the
    // right place: the right candidate scored below wrong ones and, once aligned, read an overlap
    // under min_overlap (the test's starts 0.5 of 0.8 normalized units off in y and turned 10 deg:
    // 0/2 found there; a level finer with two of its pixels between shifts 1/2, with one 2/2).
    // Scored a level finer at every shift, the stage took 96 ms of the half view's first frame.
    // So it is scored twice: every shift on the near stage's pair, the best kWideCoarse places
    // kept (not the best one: the right place is among them, below wrong ones), then the shifts
    // of the finer pair within kWideWindow of each of them, where the right place scores best.
    // Stage turn 0.5: the near shifts at the rotations halfway between the grid's (on a sparse
    // texture Gauss-Newton from 6 deg off does not reach the right place: rocket's start 17 of
    // 4.5.1, turned 26 deg, was never acquired; found from 30 deg).
    // the shifts within r of place p's (on the pair lt, lc of its scale step), at rotation th, into
    // *best; beyond_near: not those of the near grid (the near stage's)
    auto score_window = [&](const Candidate& p, double th, int lt, int lc, double sc, int r, bool beyond_near,
                            Best<kGrid>* best) {
      const Intrinsics& cc = m.levels[lc].camera;
      int shu = 0, shv = 0, wu = 0, wv = 0;
      grid_shifts(m.params, cc, false, &shu, &shv, &wu, &wv);
      const Eigen::Matrix3d S = grid_similarity(sc * std::cos(th), sc * std::sin(th));
      const int ou = static_cast<int>(std::lround(p.G(0, 2) * cc.fx)), ov = static_cast<int>(std::lround(p.G(1, 2) * cc.fy));
      shift_pixels(m.levels[lt], cc, S, ou, ov, r, r, d.shift_pixels.data());
      shift_grid(m.levels[lt], frame_level(lc), frame_clip(lc), cc, d.shift_pixels.data(), d.shift_diff.data(), ou, ov, r,
                 r, -1, -1, &sums, [&](int i, int j, int e) {
                   if (!beyond_near || std::abs(i) > shu || std::abs(j) > shv)
                     grid_candidate(best, static_cast<Best<kGrid>*>(nullptr), e, i, j, lt, lc, p.grid, S, th, sc);
                 });
    };
    Best<kHalfTurnPlaces> near_places;  // the near stage's places (the half turns start from them)
    auto grid_stage = [&](bool wide, double turn) {
      Best<kGrid> grid;
      if (!wide && turn == 0.0) {
        score_grids(false, 0.0, &grid, &near_places);
      } else if (!wide) {
        for (int k = 0; k < near_places.n; ++k) {
          const Candidate& p = near_places.at[k];
          for (double side : {-1.0, 1.0}) {
            const double th = p.rotation + side * turn * 2.0 * M_PI / m.params.acquisition_starts;
            if (std::abs(th) > m.params.acquisition_max_rotation + 1e-12) continue;
            score_window(p, th, p.lt, p.lc, std::exp(p.log_scale), kHalfTurnWindow, false, &grid);
          }
        }
      } else {
        Best<kWideCoarse> wide_places;
        score_grids(true, turn, &wide_places, static_cast<Best<kWideCoarse>*>(nullptr));
        for (int k = 0; k < wide_places.n; ++k) {
          const Candidate& p = wide_places.at[k];
          int lt = 0, lc = 0;
          const double sc = grid_pair(m, p.grid, true, &lt, &lc);
          if (lt == p.lt && lc == p.lc) {  // no finer pair: the place as scored
            grid.keep_distinct(p, similar);
            continue;
          }
          score_window(p, p.rotation, lt, lc, sc, kWideWindow, true, &grid);
        }
      }
      Best<kCandidates> coarse;
      for (int i = 0; i < grid.n; ++i) {
        Candidate c = grid.at[i];
        if (m.params.robust > 0 && !rescore(&c, INFINITY)) continue;
        coarse.keep(c);
      }
      Best<kCandidates> cands;
      for (int i = 0; i < coarse.n; ++i) {
        Candidate c = coarse.at[i];
        double cut = INFINITY;
        align_pair(c.lt, c.lc, 2 * m.params.iterations, &c.G, &c.ph, &cut);
        if (rescore(&c, cut)) cands.keep(c);
      }
      bool accepted = false;
      for (int i = 0; i < cands.n && !accepted; ++i)
        accepted = try_candidate(cands.at[i], std::max(0, cands.at[i].lt - 1), std::max(0, cands.at[i].lc - 1));
      return accepted;
    };
    // A flat frame (a black one, a lens cap, a plain wall: the finest level's std under
    // kFlatFrame grey levels) is searched no further: no cell of it can agree with a textured
    // taught cell (ZNCC needs the frame to vary), and every stage would score every candidate of
    // its grids to refuse it (a black first frame at 640 x 480: 45 ms).
    const bool flat = frame_spread(d.current[0]) < kFlatFrame / 255.0;
    out->flat = flat;
    bool accepted = !flat && grid_stage(false, 0.0);
    // Candidates from the images' intensity moments: the affine maps x -> A x + c that carry the
    // taught image's centroid and covariance onto the frame's, A = S_f^(1/2) Q S_t^(-1/2) for
    // acquisition_moment_starts rotations Q (the covariances fix A up to a rotation). On a target
    // wholly in view on a plain background one of them is near the answer, whatever the scale and
    // the shift (the thesis's 3.4.1 tasks: the target at 0.4 of its taught size, 0.3 of the view
    // off, turned 55 deg and tilted 25); elsewhere they are wrong places. Their shift and scale are
    // the moments' own, their rotation what is left to tell: they are scored kMomentFiner levels
    // below the pair of their scale, where the target has pixels enough to show it (on the pair
    // itself a 0.6 m target seen at 0.4 of its size is a blob of 9 pixels, every rotation alike),
    // and the best kMomentCandidates distinct rotations are refined after the grid's candidates
    // when none of those fits the finest level to accept_residual.
    Best<kMomentCandidates> moment;
    if (!accepted && !flat && m.params.acquisition_moment_starts > 0 && m.spread.ok) {
      const IntensitySpread f = intensity_spread(d.current[0].data(), m.levels[0].camera, noise);
      if (f.ok) {
        const IntensitySpread& t = m.spread;
        const Eigen::Matrix2d Sf = sqrt_spd(f.sxx, f.sxy, f.syy), St = sqrt_spd(t.sxx, t.sxy, t.syy).inverse();
        const int n = m.params.acquisition_moment_starts;
        const double step = 2.0 * M_PI / n + 1e-9;
        auto alike = [&](const Candidate& x, const Candidate& y) {
          return std::abs(std::remainder(x.rotation - y.rotation, 2.0 * M_PI)) <= step;
        };
        for (int k = 0; k < n; ++k) {
          const double th = 2.0 * M_PI * k / n;
          Eigen::Matrix2d Q;
          Q << std::cos(th), -std::sin(th), std::sin(th), std::cos(th);
          const Eigen::Matrix2d A = Sf * Q * St;
          Candidate c;
          // the rotation of A's polar factor: about the optical axis, within the largest allowed
          c.rotation = std::atan2(A(1, 0) - A(0, 1), A(0, 0) + A(1, 1));
          if (std::abs(c.rotation) > m.params.acquisition_max_rotation + M_PI / n) continue;
          c.G.setIdentity();
          c.G.topLeftCorner<2, 2>() = A;
          c.G(0, 2) = f.xg - A(0, 0) * t.xg - A(0, 1) * t.yg;
          c.G(1, 2) = f.yg - A(1, 0) * t.xg - A(1, 1) * t.yg;
          if (!(A.determinant() > 0) || !c.G.allFinite()) continue;
          int lt = top, lc = top;
          start_pair(level_offset(c.G), &lt, &lc);
          const int down = std::min({kMomentFiner, lt, lc});
          lt -= down;
          lc -= down;
          const HomographyLevel& Lt = m.levels[lt];
          accumulate(Lt, frame_level(lc), frame_clip(lc), m.levels[lc].camera, c.G, unit, false, false, &a);
          double msc = INFINITY;
          if (overlap_of(a, static_cast<long>(Lt.camera.width - 2) * (Lt.camera.height - 2)) <
                  level_min_overlap(m.params, m.levels[lc].camera) ||
              !fit_photometric(m.params, Lt.camera, a, &c.ph, &msc))
            continue;
          c.score = relative_score(a, msc);
          c.lt = lt;
          c.lc = lc;
          moment.keep_distinct(c, alike);
        }
      }
    }
    // the moment candidates, when no grid candidate fitted to accept_residual: from the pair they
    // were scored on
    for (int i = 0; i < moment.n && !accepted; ++i) accepted = try_candidate(moment.at[i], moment.at[i].lt, moment.at[i].lc);
    // the shifts beyond acquisition_range, when nothing nearer fitted (half the taught view out of
    // the frame): a stage of its own, so that what the near search acquires is acquired alike.
    // Not when a nearer fit was verified (above accept_residual: noise, light), nor when one fitted
    // to accept_residual, unverified, seeing more of the taught view than any shift beyond
    // acquisition_range leaves in view (the view is there, part of it hidden or changed: the goal
    // view half covered by a card, held frame after frame and searched each time, 761 -> 150 ms).
    // A fit of a third of the view to accept_residual is no such sign: a half-view start of the
    // astronaut fitted 36 % of it at a wrong place with a residual of 2.56.
    const Intrinsics& c0 = m.levels[0].camera;
    const double wide_overlap = std::max(1.0 - m.params.acquisition_range * c0.fx / c0.width,
                                         1.0 - m.params.acquisition_range * c0.fy / c0.height);
    const bool there = best_verified || (best.ms <= accept * accept && best.overlap > wide_overlap);
    // the rotations halfway between the grid's, when nothing fitted (not even an unverified fit:
    // that one may be the half step's wrong neighbour)
    const bool full = d.failed_searches % kFullSearchEvery == 0;
    if (!accepted && !flat && full && !best_verified && m.params.acquisition_half_turns) accepted = grid_stage(false, 0.5);
    if (!accepted && !flat && full && m.params.acquisition_widen && !there) accepted = grid_stage(true, 0.0);
    // the fit kept, once more at the finest pair (or, for a frame much farther than taught, the
    // pair of its scale): a candidate that ended its levels on the iteration cap is finished here
    // rather than on the next frame (texture5's start 10 of 4.5.1: a residual of 0.29, 5.5 mm
    // off, accepted; 0.035 once finished)
    if (best_verified) {
      Eigen::Matrix3d Gf = G;
      Photo pf = best.ph;
      const Verdict v = refine(&Gf, &pf, std::clamp(-level_offset(G), 0, top), 0);
      if (d.self_match && !elsewhere(Gf)) {
        best = Verdict{};  // (the self-match: a fit that finishes on the goal's basin is no place elsewhere)
        best_verified = false;
      } else if (v.verified && v.ms <= best.ms) {
        best = v;
        G = Gf;
      }
    }
  }
  out->G = G;
  out->overlap = best.overlap;
  out->residual = 255.0 * std::sqrt(best.ms);
  std::copy(best.ph.c, best.ph.c + 4, out->photo);
  out->cells_textured = best.textured;
  out->cells_agreeing = best.agreeing;
  out->cells_occluded = best.occluded;
  out->outliers = best.outliers;
  out->cut = best.cut;
  out->min_zncc = best.min_zncc;
  out->noise = 255.0 * noise;
  {
    // white noise through the separable [1 2 1] / 4 smoothing: its std times 6 / 16; the
    // frame's in the taught image's units (over the gain)
    const double gi = noise / best.ph.c[0], gt = std::isfinite(m.noise) ? m.noise : 0.0;
    out->noise_residual = 255.0 * kSmoothedNoise * std::sqrt(gi * gi + gt * gt);
  }
  out->verified = best.verified;
  out->ok = trusted(m.params, G, best);
  // no estimate of the noise (too few unclipped pixels): the floor alone
  out->matched = out->ok && out->residual <= m.params.match_noise * (std::isfinite(out->noise_residual) ? out->noise_residual : 0.0) +
                                                 m.params.match_residual;
  if (out->acquired) d.failed_searches = out->ok ? 0 : (d.failed_searches + 1) % kFullSearchEvery;
  // the motion prediction needs two tracked frames in a row
  d.tracked = out->ok && d.valid && !out->acquired;
  if (d.tracked) d.G_before = d.G;
  d.valid = out->ok;
  if (out->ok) {
    d.G = G;
    std::copy(best.ph.c, best.ph.c + 4, d.photo);
  }
  return MomentStatus::ok;
}

namespace {
HomographyPassSums pass_sums_of(const Accum& a) {
  HomographyPassSums s;
  s.H = a.H;
  s.b = a.b;
  s.count = a.count;
  s.in_view = a.in_view;
  s.outliers = a.outliers;
  s.beyond = a.beyond;
  s.wsum = a.wsum;
  s.ii = a.ii;
  s.covered = a.covered;
  std::copy(a.P, a.P + 10, s.P);
  std::copy(a.q, a.q + 4, s.q);
  return s;
}

void check_levels(const HomographyModel& m, const HomographyData& d, int lt, int lc, const char* what) {
  const auto n = static_cast<int>(std::min(m.levels.size(), d.current.size()));
  if (lt < 0 || lt >= n || lc < 0 || lc >= n) throw std::invalid_argument(std::string(what) + ": no such level");
}
}  // namespace

const float* homography_pass_level(const HomographyModel& m, const HomographyData& d, int level) {
  const std::size_t l = static_cast<std::size_t>(level);
  return d.current_f[l].data() + pass_pad(m.levels[l].camera.width);
}
const float* homography_pass_clip(const HomographyModel& m, const HomographyData& d, int level) {
  const std::size_t l = static_cast<std::size_t>(level);
  return d.unclipped ? nullptr : d.clipped4_f[l].data() + pass_pad(m.levels[l].camera.width);
}

HomographyPassSums homography_pass(const HomographyModel& m, const HomographyData& d, int level,
                                   const Eigen::Matrix3d& G, const double photo[4], double cut, double probe) {
  return homography_pass(m, d, level, level, G, photo, cut, probe);
}

HomographyPassSums homography_pass(const HomographyModel& m, const HomographyData& d, int lt, int lc,
                                   const Eigen::Matrix3d& G, const double photo[4], double cut, double probe) {
  check_levels(m, d, lt, lc, "homography_pass");
  const std::size_t l = static_cast<std::size_t>(lc);
  const int pad = pass_pad(m.levels[l].camera.width);
  Photo ph;
  std::copy(photo, photo + 4, ph.c);
  Accum a;
  accumulate(m.levels[static_cast<std::size_t>(lt)], d.current_f[l].data() + pad,
             d.unclipped ? nullptr : d.clipped4_f[l].data() + pad, m.levels[l].camera, G, ph, true, false, &a, cut,
             nullptr, 0, probe);
  return pass_sums_of(a);
}

std::vector<HomographyPassSums> homography_shift_sums(const HomographyModel& m, HomographyData& d, int lt, int lc,
                                                      double a, double b, int wu, int wv, int ring_u, int ring_v, int ou,
                                                      int ov) {
  check_levels(m, d, lt, lc, "homography_shift_sums");
  const HomographyLevel& Lt = m.levels[static_cast<std::size_t>(lt)];
  const std::size_t l = static_cast<std::size_t>(lc);
  const Intrinsics& c = m.levels[l].camera;
  if (static_cast<std::size_t>(Lt.camera.width - 2) * (Lt.camera.height - 2) > d.shift_pixels.size() || wu < 0 || wv < 0 ||
      (ring_u >= 0 && (ou != 0 || ov != 0)))
    throw std::invalid_argument("homography_shift_sums: a level or a grid the search does not use");
  const int pad = pass_pad(c.width);
  const Eigen::Matrix3d S = grid_similarity(a, b);
  shift_pixels(Lt, c, S, ou, ov, wu, wv, d.shift_pixels.data());
  std::vector<HomographyPassSums> out(static_cast<std::size_t>(2 * wu + 1) * (2 * wv + 1));
  std::vector<double> diff(shift_diff_size(wu));
  ShiftSums sums;
  Accum acc;
  shift_grid(Lt, d.current_f[l].data() + pad, d.unclipped ? nullptr : d.clipped4_f[l].data() + pad, c,
             d.shift_pixels.data(), diff.data(), ou, ov, wu, wv, ring_u, ring_v, &sums, [&](int i, int j, int e) {
               shift_accum(sums, e, Lt, c, S.determinant(), &acc);
               HomographyPassSums& o = out[static_cast<std::size_t>(j - ov + wv) * (2 * wu + 1) + (i - ou + wu)];
               o = pass_sums_of(acc);
               o.outliers = 1;  // (marks a shift summed)
             });
  return out;
}

HomographyResult homography_self_match(const HomographyModel& model, const ImageView& desired) {
  HomographyData d = make_homography_data(model);
  d.self_match = true;
  HomographyResult r;
  align_homography(model, d, desired, &r);
  return r;
}

bool homography_ambiguous(const HomographyParams& p, const HomographyResult& r) {
  const double nr = std::isfinite(r.noise_residual) ? r.noise_residual : 0.0;
  return r.ok && std::hypot(r.residual, nr) <= p.match_noise * nr + p.match_residual;
}

HomographyResult mark_self_match(HomographyModel& model, const ImageView& desired) {
  const HomographyResult r = homography_self_match(model, desired);
  model.ambiguous = homography_ambiguous(model.params, r);
  return r;
}

SelfMatchPlace self_match_place(const HomographyModel& model, const HomographyResult& r) {
  const Intrinsics& c = model.levels[0].camera;
  const Eigen::Vector3d o = r.G * Eigen::Vector3d(0, 0, 1);
  return SelfMatchPlace{c.fx * o[0] / o[2], c.fy * o[1] / o[2], std::atan2(r.G(1, 0), r.G(0, 0)) * 180.0 / M_PI};
}

Pose decompose_homography(const Eigen::Matrix3d& G, double z_star) {
  // The polar factor of C = [G e1, G e2] in closed form, C (C^T C)^(-1/2): for the 2 x 2
  // SPD M = C^T C, sqrt(M) = (M + sqrt(det M) I) / s with s = sqrt(tr M + 2 sqrt(det M)),
  // and s = sigma1 + sigma2 (so lambda, their mean, is s / 2).
  const Eigen::Matrix<double, 3, 2> C = G.leftCols<2>();
  const Eigen::Matrix2d M = C.transpose() * C;
  const double rd = std::sqrt(std::max(0.0, M.determinant()));
  const double sum = std::sqrt(M.trace() + 2.0 * rd);
  const Eigen::Matrix2d sqrtM = (M + rd * Eigen::Matrix2d::Identity()) / sum;
  Eigen::Matrix<double, 3, 2> R12 = C * sqrtM.inverse();
  double lambda = 0.5 * sum;
  const Eigen::Vector3d r3 = R12.col(0).cross(R12.col(1));
  // the sign: the desired image centre (on the plane at z_star) in front of the camera
  Eigen::Vector3d g3 = G.col(2) / lambda;
  if (z_star * g3.z() < 0) {  // -G: flip R's first two columns (r3 unchanged) and lambda
    lambda = -lambda;
    R12 = -R12;
    g3 = -g3;
  }
  Pose p;
  p.R.col(0) = R12.col(0);
  p.R.col(1) = R12.col(1);
  p.R.col(2) = r3;
  p.t = z_star * (g3 - r3);
  return p;
}

Eigen::Matrix3d homography_of(const Pose& T, double z_star) {
  Eigen::Matrix3d G = T.R;
  G.col(2) += T.t / z_star;
  return G;
}

}  // namespace phomo
