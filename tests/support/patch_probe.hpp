// The taught patch's features probed at the true homography of a pose (no alignment: what is
// probed is the moments, their L and the features' zeros), on a plane rendered by the exact
// renderer, and the search for wrong zeros that tests (test_patch, analytic textures) and the
// study of every shipped texture (phomo-zeros) share.
#pragma once

#include <vector>

#include "features.hpp"
#include "homography.hpp"
#include "patch.hpp"
#include "plane_render.hpp"
#include "pose.hpp"

namespace phomo::test {

struct PatchScene {
  Intrinsics cam = fd_camera();
  double z = 1.2;
  Pose desired = pose_from_vector((Vector6d() << 0, 0, 1.2, 0, 0, 0).finished());
  Texture tex = dense_texture();
  int samples = 1;  // the renderer's samples per pixel and axis (more for textures finer than a pixel)
};

// The image of the scene's texture at cMo.
Rendered render_scene(const PatchScene& sc, const Pose& cMo);

// The alignment's model taught at the desired pose, its finest level the camera's full resolution.
HomographyModel patch_scene_model(const PatchScene& sc, const Rendered& desired);

// The patch sums at the true G of cMo, the frame's intensities mapped by gain and bias (clamped
// to [0, 1] when asked). Throws std::runtime_error when the frame cannot be prepared.
PatchSums patch_sums_at(const PatchScene& sc, const HomographyModel& m, const Pose& cMo, const double photo[4],
                        double gain = 1.0, double bias = 0.0, bool clamp = false);

// The thesis's six-DOF feature set (xn, yn, an, rs3 at two shift points, alpha) computed from
// the taught patch's moments (order <= 4 by a plain loop, L exact for the patch): which of the
// whole image's failures are its border's and which are its features'.
void thesis_features_on_patch(const PatchScene& sc, const HomographyModel& m, const Pose& cMo, const FeatureParams& fp,
                              FeatureVector* s, FeatureMatrix* L);

// A search for wrong zeros: from poses drawn uniformly in the thesis's 4.5.1 displacement (up to
// 5, 12.5, 10 cm and 5, 5, 25 deg), `steps` damped Newton steps (40 unless asked) v = -0.5 L^-1 (s - s*) on the patch's
// features at the true G and plane. A run that settles (|e| < 1e-6) away from the goal (1e-4 m,
// 0.01 deg) found a wrong zero; one that does not settle, a minimum or a stall. The whole image's
// 6-DOF moments (quartic weight, current L at the true plane; wrong: |e| < 1e-4 away from the
// goal) and the thesis's features on the patch are searched from the same starts.
struct ZeroRun {
  Vector6d start;          // the displacement c*Mc of the start (m, rad)
  double end_m = 0, end_deg = 0, e_norm = 0;  // the patch's run: where it ended, its |s - s*|
  bool home = false;
};
struct ZeroSearch {
  int runs = 0;
  int goal = 0, wrong = 0, stalled = 0;  // the patch's features
  double max_cond = 0;                   // cond(L) of the patch over every pose visited
  int whole_goal = 0, whole_wrong = 0;   // the whole image's 6-DOF quartic moments
  int thesis_goal = 0, thesis_wrong = 0;  // the thesis's features on the patch
  std::vector<ZeroRun> patch_runs;
};
ZeroSearch search_wrong_zeros(const PatchScene& sc, int runs, unsigned seed, int steps = 40);

}  // namespace phomo::test
