#include "config.hpp"

#include "atomic_file.hpp"
#include "source_id.hpp"

#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <stdexcept>
#include <yaml-cpp/yaml.h>

namespace phomo {

namespace {

// The bounds of the settings that move the robot: a value outside is refused at start with its
// key named (a typo of a factor of 1000 is the likeliest mistake; none of them can be switched
// off).
constexpr double kMaxLinear = 2.0, kMaxAngular = 6.3;              // m/s, rad/s
constexpr double kMaxLinearAccel = 20.0, kMaxAngularAccel = 50.0;  // m/s^2, rad/s^2
constexpr double kMaxGain = 50.0;                                  // 1/s
constexpr double kMaxDepth = 100.0;                                // m
constexpr double kMinWatchdogMs = 10.0, kMaxWatchdogMs = 2000.0;

std::string fmt(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

// An LCM channel as phomo-ctl uses it: a literal name (a subscription is a regular expression:
// ".*" would feed the controller its own output).
bool literal_channel(const std::string& c) {
  if (c.empty() || c.size() > 63) return false;
  for (char ch : c)
    if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '-' || ch == '/' || ch == ':')) return false;
  return true;
}

const char* kDefault = R"(# phomo-ctl default configuration: matches phomo-sim's default scene (640x480, 45 deg).
# The default is the best single configuration over every shipped study (docs/results.md):
# the taught image aligned to each frame by the target plane's homography, coarse to fine,
# and the position-based law on the displacement it gives (kind homography). The other
# sections configure the other kinds (weighted moments, luminance, their hybrid).
camera: ""            # OpenCV calibration file; "" takes the taught directory's camera.yml
desired: ""           # the taught directory (phomo-ctl --teach DIR, or phomo-sim --snapshot)
method:
  kind: "homography"    # homography | patch (moments of the taught patch, docs/method.md) | moments | luminance | hybrid
  weight: "quartic"     # none | gauss | quartic
  K: 1.0
  border: 0.01        # the weight on the image border; it picks a
  a: 0.0              # > 0: use this a instead
  features: "4dof"    # 4dof | 6dof
  dof: 6              # DOF driven: 6, 4 (vx vy vz wz), 0: the features'; 6 with 4dof features:
                      # the moments drive vx vy vz wz, the hybrid's luminance phase all six
                      # (kind moments: always the features' DOF)
  rs: 3               # rs1 | rs2 | rs3 for wx, wy (6dof features)
  shift: [0.0, 90.0]  # shift angles D1, D2 (degrees), or "auto" (6dof features)
control:
  gain: 2.0           # lambda of the moments and homography laws
  lhat: "mean"          # current | desired | mean ((L + L*) / 2, L at the plane below)
  zstar: 1.2          # desired depth, m
  max_linear: 0.2     # m/s, in (0, 2]: always applied (no value means unlimited)
  max_angular: 0.5    # rad/s, in (0, 6.3]
  max_condition: 1.0e6
  max_damped_frames: 50 # damped steps in a row (no conditioned matrix) before the final hold
  max_linear_accel: 2.0   # m/s^2 on the published twist, the change scaled whole; in (0, 20]
  max_angular_accel: 5.0  # rad/s^2, in (0, 50]
  plane: "zstar"        # the current L's plane: zstar (parallel at zstar) | estimated (online,
                        # from the features' motion under the published twist)
  plane_forgetting: 0.98
luminance:
  law: "gauss_newton"   # gauss_newton | levenberg_marquardt
  gain: 1.0
  mu: 0.01
  step: 1             # every step-th pixel
  level_width: 40     # coarse level: images averaged down to about this width (pixels);
                      # 0: use scale
  scale: 1            # with level_width 0: images averaged over scale x scale blocks
  refine: 2.0e-3      # a coarse level hands over to full resolution once its step |v| / gain
                      # (m and rad) is below this; 0: stay coarse
  desired_L: 0        # 1: L from the desired image (constant H)
hybrid:
  to_luminance: 1.0e-3  # moments error below which the luminance takes over
  to_moments: 0.2       # moments error above which the moments take back (hysteresis)
  ssd_growth: 4.0       # or when the luminance SSD grows this much over its value at the switch
homography:             # kinds homography and patch: the taught image aligned by the plane's homography
  patch_level: 0        # kind patch: the level the patch's moments are summed on (0: the finest used;
                        # 1: the level above, a quarter of the samples, less accurate in a changed light)
  coarsest_width: 24    # pixels: the coarsest pyramid level is the first at most this wide
  finest_width: 320     # pixels: the finest level used (0: full resolution); 320 at 640 x 480:
                        # 2 x 2 blocks, 3-5 ms a frame; 160: 1-1.5 ms, coarser on hard edges
  iterations: 15        # Gauss-Newton iterations per level, at most
  tolerance: 0.01       # a level stops once an update moves no image corner more than this (level pixels)
  acquisition_starts: 18  # first frame: rotations about the optical axis tried (360 / n apart)
  acquisition_range: 0.4  # with shifts in x and y up to this (normalized: 0.4 is 22 deg of view)
  acquisition_widen: true  # then, when nothing nearer fits, the shifts beyond it while min_overlap
                           # of the taught view can stay in view (half the view out of the frame)
  acquisition_half_turns: true  # and before those, the rotations halfway between the starts'
  acquisition_max_scale: 2.0  # and scales (nearer or farther than taught) up to this factor either way
  acquisition_scale_steps: 2  # per factor of 2 (2: 0.5, 0.71, 1, 1.41, 2); max_scale 1: none
  acquisition_moment_starts: 36  # and the affine maps matching the two images' intensity centroid and
                                 # covariance, at this many rotations (a target wholly in view on a
                                 # plain floor, at any scale and shift); 0: none
  acquisition_max_rotation: 90.0  # degrees about the optical axis from the taught view, at most
                                  # (a texture symmetric under a half turn aligns both ways)
  min_overlap: 0.3      # fraction of the taught pixels in view below which the frame is not aligned
  max_residual: 40.0    # RMS intensity error (0-255) above which the frame is not aligned
  accept_residual: 3.0  # acquisition: a candidate fitting the finest level this well is kept
  photometric: 2        # the light of the frame against the taught one: 0 none, 1 gain and bias,
                        # 2 gain, bias and a gain gradient across the view
  max_gain: 4.0         # a fitted gain outside [1/max_gain, max_gain] is not a change of light
  max_gradient: 0.5     # nor a gradient changing the gain by more than this at the corners
  verify_cells: 6       # verification: ZNCC in verify_cells x verify_cells cells of the finest
                        # level (0: none; at most 8)
  verify_texture: 2.0   # a cell counts when the std of the taught image in it is at least this
                        # (0-255) and twice the compensated residual
  verify_zncc: 0.6      # a cell agrees at this ZNCC of the taught and the aligned image
  verify_fraction: 0.9  # the fit is trusted when this fraction of the counted cells agree
  verify_occluded: 0.334  # ... not counting occluded cells (disagreeing, more than a quarter of their
                          # pixels left out by the robust weights) up to this fraction of them
  robust: 4.685         # robust weights: pixels beyond this many sigmas (1.4826 x the median absolute
                        # error) are left out of the pose and the light (0: every pixel weighs 1)
  robust_floor: 1.0     # sigma at least this (0-255)
  match_noise: 1.5      # CONVERGED needs the views to match: the residual at most match_noise x what
  match_residual: 1.0   # the two images' noise leaves, plus match_residual (0-255); a fit a period
                        # off on a periodic target verifies cell by cell but does not match
converged:
  error: 1.0e-6       # moments: ||s - s*||
  ssd: 0.05           # luminance: mean squared intensity error (0-255)
  pose_m: 2.0e-5      # homography: the estimated distance of the camera centre from the goal, m
  pose_deg: 0.002     # ... and the estimated rotation angle, degrees (both well below the
                      # accuracy sought: a lateral shift and the tilt that hides it are seen
                      # late, docs/method.md); for homography the mean estimate over the last
                      # `frames` frames, each within 5x these, on views that match
  frames: 10          # 1-100
timing:
  deadline_ms: 25.0
  watchdog_ms: 200.0
  max_misses: 3
  max_age_ms: 100.0     # a frame arriving this much later than the stream's frames do is refused

lcm:
  url: "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
  image: "PHOMO_IMAGE"
  twist: "PHOMO_TWIST"
  status: "PHOMO_STATUS"
  image_source: ""      # the camera served: its id (hex, as phomo-camera prints it); "": the first heard
  flange_twist: ""      # with robot.hand_eye: the flange twist too, on this channel ("": not published)
# robot:
#   hand_eye: [0.0, 0.03, 0.05, 0.0, 0.0, 0.0]  # eMc: the camera in the flange frame (m, theta-u rad)
realtime:
  mlockall: 1
  priority: 0         # SCHED_FIFO priority (needs CAP_SYS_NICE); 0: normal scheduling
  cpu: -1             # pin to this CPU; -1: any
teach:
  frames: 10
)";

// The configuration is YAML read with yaml-cpp (the dialect of the scenes and specs: 6dof
// needs no quotes); a file written for OpenCV's reader ("%YAML:1.0" first) reads the same.
// A missing key keeps the default; every problem names the key.
using Node = YAML::Node;

bool absent(const Node& n) { return !n.IsDefined() || n.IsNull(); }

struct Reader {
  std::string source;
  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw std::runtime_error(source + ": " + key + ": " + what);
  }
  void only(const Node& n, const std::string& where, const std::set<std::string>& keys) const {
    if (absent(n)) return;
    if (!n.IsMap()) fail(where.empty() ? "configuration" : where, "must be a mapping");
    std::set<std::string> seen;
    for (auto it = n.begin(); it != n.end(); ++it) {
      const std::string k = it->first.Scalar();
      if (!seen.insert(k).second)
        fail(where.empty() ? k : where + "." + k, "given twice (a duplicate key: which one was meant?)");
      if (!keys.count(k)) {
        std::string list;
        for (const auto& s : keys) list += (list.empty() ? "" : ", ") + s;
        fail(where.empty() ? k : where + "." + k, "unknown key (expected one of: " + list + ")");
      }
    }
  }
  void num(const Node& n, const std::string& key, double* out) const {
    if (absent(n)) return;
    double v = 0;
    if (!n.IsScalar() || n.Tag() == "!" || !YAML::convert<double>::decode(n, v)) fail(key, "must be a number");
    if (!std::isfinite(v)) fail(key, "must be a finite number (no setting of phomo-ctl is infinite or NaN)");
    *out = v;
  }
  void integer(const Node& n, const std::string& key, int* out) const {
    if (absent(n)) return;
    int v = 0;
    if (!n.IsScalar() || n.Tag() == "!" || !YAML::convert<int>::decode(n, v)) fail(key, "must be an integer");
    *out = v;
  }
  void boolean(const Node& n, const std::string& key, bool* out) const {
    if (absent(n)) return;
    bool v = false;
    if (!n.IsScalar() || n.Tag() == "!" || !YAML::convert<bool>::decode(n, v)) fail(key, "must be true or false");
    *out = v;
  }
  void str(const Node& n, const std::string& key, std::string* out) const {
    if (absent(n)) return;
    if (!n.IsScalar()) fail(key, "must be a string");
    *out = n.Scalar();
  }
  template <typename T>
  void choice(const Node& n, const std::string& key, const std::map<std::string, T>& options, T* out) const {
    if (absent(n)) return;
    std::string s;
    str(n, key, &s);
    const auto it = options.find(s);
    if (it == options.end()) {
      std::string list;
      for (const auto& [k, v] : options) list += (list.empty() ? "" : ", ") + k;
      fail(key, "'" + s + "' is not one of: " + list);
    }
    *out = it->second;
  }
  void check(bool ok, const std::string& key, const std::string& what) const {
    if (!ok) fail(key, what);
  }
};

void apply(const Node& root, const Reader& r, ControllerConfig& c) {
  r.only(root, "", {"camera", "desired", "method", "control", "luminance", "hybrid", "homography", "converged", "timing",
                    "lcm", "robot", "realtime", "teach"});
  r.str(root["camera"], "camera", &c.camera_file);
  r.str(root["desired"], "desired", &c.desired_dir);
  ServoConfig& s = c.servo;
  if (const Node m = root["method"]; !absent(m)) {
    r.only(m, "method", {"kind", "weight", "K", "border", "a", "features", "rs", "shift", "dof"});
    r.integer(m["dof"], "method.dof", &s.dof);
    r.choice<Method>(m["kind"], "method.kind", {{"moments", Method::moments}, {"luminance", Method::luminance}, {"hybrid", Method::hybrid},
                      {"homography", Method::homography}, {"patch", Method::patch}},
                     &s.method);
    r.choice<WeightKind>(m["weight"], "method.weight",
                         {{"none", WeightKind::none}, {"gauss", WeightKind::gauss}, {"quartic", WeightKind::quartic}},
                         &s.weight.kind);
    r.num(m["K"], "method.K", &s.weight.K);
    r.num(m["border"], "method.border", &c.border);
    r.num(m["a"], "method.a", &s.weight.a);
    r.choice<FeatureSet>(m["features"], "method.features", {{"4dof", FeatureSet::dof4}, {"6dof", FeatureSet::dof6}},
                         &s.features.set);
    r.integer(m["rs"], "method.rs", &s.features.rs);
    const Node sh = m["shift"];
    if (absent(sh)) {
    } else if (sh.IsScalar()) {
      if (sh.Scalar() != "auto") r.fail("method.shift", "must be [D1, D2] (degrees) or \"auto\"");
      c.auto_shift = true;
    } else {
      if (!sh.IsSequence() || sh.size() != 2) r.fail("method.shift", "must be [D1, D2] (degrees) or \"auto\"");
      double d1 = 0, d2 = 0;
      r.num(sh[0], "method.shift", &d1);
      r.num(sh[1], "method.shift", &d2);
      r.check(d1 != d2, "method.shift", "D1 = D2 makes the interaction matrix singular");
      s.features.d1 = d1 * M_PI / 180.0;
      s.features.d2 = d2 * M_PI / 180.0;
      c.auto_shift = false;
    }
    r.check(s.weight.K > 0, "method.K", "must be positive");
    r.check(c.border > 0 && c.border < s.weight.K, "method.border", "must be in (0, K)");
    r.check(s.weight.a >= 0, "method.a", "must be >= 0");
    r.check(s.features.rs >= 1 && s.features.rs <= 3, "method.rs", "must be 1, 2 or 3");
    r.check(s.dof == 0 || s.dof == 4 || s.dof == 6, "method.dof", "must be 0, 4 or 6");
    r.check(!(s.dof == 4 && s.features.set == FeatureSet::dof6), "method.dof", "4 needs features \"4dof\"");
  }
  if (const Node n = root["control"]; !absent(n)) {
    r.only(n, "control", {"gain", "lhat", "zstar", "max_linear", "max_angular", "max_condition",
                         "max_damped_frames", "plane", "plane_forgetting", "max_linear_accel", "max_angular_accel"});
    r.num(n["max_linear_accel"], "control.max_linear_accel", &c.max_linear_accel);
    r.num(n["max_angular_accel"], "control.max_angular_accel", &c.max_angular_accel);
    r.check(c.max_linear_accel > 0 && c.max_linear_accel <= kMaxLinearAccel, "control.max_linear_accel",
            "must be in (0, " + fmt(kMaxLinearAccel) + "] m/s^2 (there is no unlimited)");
    r.check(c.max_angular_accel > 0 && c.max_angular_accel <= kMaxAngularAccel, "control.max_angular_accel",
            "must be in (0, " + fmt(kMaxAngularAccel) + "] rad/s^2 (there is no unlimited)");
    bool estimated = s.plane_estimator.enabled;
    r.choice<bool>(n["plane"], "control.plane", {{"zstar", false}, {"estimated", true}}, &estimated);
    s.plane_estimator.enabled = estimated;
    r.num(n["plane_forgetting"], "control.plane_forgetting", &s.plane_estimator.forgetting);
    r.check(s.plane_estimator.forgetting > 0 && s.plane_estimator.forgetting <= 1, "control.plane_forgetting",
            "must be in (0, 1]");
    r.num(n["gain"], "control.gain", &s.control.gain);
    r.choice<LhatMode>(n["lhat"], "control.lhat",
                       {{"current", LhatMode::current}, {"desired", LhatMode::desired}, {"mean", LhatMode::mean}}, &s.control.lhat);
    r.num(n["zstar"], "control.zstar", &s.z_star);
    if (!absent(n["zstar"])) c.zstar_given = true;
    r.num(n["max_linear"], "control.max_linear", &s.control.max_linear);
    r.num(n["max_angular"], "control.max_angular", &s.control.max_angular);
    r.num(n["max_condition"], "control.max_condition", &s.control.max_condition);
    r.integer(n["max_damped_frames"], "control.max_damped_frames", &s.control.max_damped_frames);
    r.check(s.control.max_damped_frames >= 0, "control.max_damped_frames", "must be >= 0");
    r.check(s.control.gain > 0 && s.control.gain <= kMaxGain, "control.gain", "must be in (0, " + fmt(kMaxGain) + "] (1/s)");
    r.check(s.z_star > 0 && s.z_star <= kMaxDepth, "control.zstar", "must be in (0, " + fmt(kMaxDepth) + "] m");
    r.check(s.control.max_linear > 0 && s.control.max_linear <= kMaxLinear, "control.max_linear",
            "must be in (0, " + fmt(kMaxLinear) + "] m/s (there is no unlimited; 0 would never move)");
    r.check(s.control.max_angular > 0 && s.control.max_angular <= kMaxAngular, "control.max_angular",
            "must be in (0, " + fmt(kMaxAngular) + "] rad/s (there is no unlimited; 0 would never move)");
    r.check(s.control.max_condition > 1, "control.max_condition", "must be > 1");
  }
  if (const Node n = root["luminance"]; !absent(n)) {
    r.only(n, "luminance", {"law", "gain", "mu", "step", "desired_L", "scale", "refine", "level_width"});
    r.integer(n["level_width"], "luminance.level_width", &s.luminance_level_width);
    r.check(s.luminance_level_width >= 0, "luminance.level_width", "must be >= 0 (0: use scale)");
    r.integer(n["scale"], "luminance.scale", &s.luminance.scale);
    r.num(n["refine"], "luminance.refine", &s.luminance_refine);
    r.check(s.luminance.scale >= 1 && s.luminance.scale <= 32, "luminance.scale", "must be in [1, 32]");
    r.check(s.luminance_refine >= 0, "luminance.refine", "must be >= 0");
    r.choice<LuminanceLaw>(n["law"], "luminance.law",
                           {{"gauss_newton", LuminanceLaw::gauss_newton}, {"levenberg_marquardt", LuminanceLaw::levenberg_marquardt}},
                           &s.luminance.law);
    r.num(n["gain"], "luminance.gain", &s.luminance_gain);
    r.num(n["mu"], "luminance.mu", &s.luminance.mu);
    r.integer(n["step"], "luminance.step", &s.luminance.step);
    int dl = s.luminance.desired_L;
    r.integer(n["desired_L"], "luminance.desired_L", &dl);
    s.luminance.desired_L = dl != 0;
    r.check(s.luminance_gain > 0, "luminance.gain", "must be positive");
    r.check(s.luminance.mu >= 0, "luminance.mu", "must be >= 0");
    r.check(s.luminance.step >= 1, "luminance.step", "must be >= 1");
  }
  if (const Node n = root["hybrid"]; !absent(n)) {
    r.only(n, "hybrid", {"to_luminance", "to_moments", "ssd_growth"});
    r.num(n["to_luminance"], "hybrid.to_luminance", &s.hybrid.to_luminance);
    r.num(n["to_moments"], "hybrid.to_moments", &s.hybrid.to_moments);
    r.num(n["ssd_growth"], "hybrid.ssd_growth", &s.hybrid.ssd_growth);
    r.check(s.hybrid.to_moments > s.hybrid.to_luminance, "hybrid.to_moments", "must exceed hybrid.to_luminance (hysteresis)");
    r.check(s.hybrid.ssd_growth > 1, "hybrid.ssd_growth", "must be > 1");
  }
  if (const Node n = root["homography"]; !absent(n)) {
    HomographyParams& h = s.homography;
    r.only(n, "homography", {"patch_level", "coarsest_width", "finest_width", "iterations", "tolerance", "acquisition_starts",
                             "acquisition_range", "acquisition_widen", "acquisition_half_turns", "acquisition_max_rotation", "min_overlap", "max_residual", "accept_residual",
                             "acquisition_max_scale", "acquisition_scale_steps", "acquisition_moment_starts", "photometric", "max_gain", "max_gradient", "verify_cells", "verify_texture", "verify_zncc",
                             "verify_fraction", "verify_occluded", "robust", "robust_floor", "match_noise", "match_residual"});
    r.integer(n["coarsest_width"], "homography.coarsest_width", &h.coarsest_width);
    r.integer(n["patch_level"], "homography.patch_level", &s.patch_level);
    r.check(s.patch_level >= 0 && s.patch_level <= 8, "homography.patch_level", "must be in [0, 8] (0: the finest level)");
    r.integer(n["finest_width"], "homography.finest_width", &h.finest_width);
    r.integer(n["iterations"], "homography.iterations", &h.iterations);
    r.num(n["tolerance"], "homography.tolerance", &h.tolerance);
    r.integer(n["acquisition_starts"], "homography.acquisition_starts", &h.acquisition_starts);
    r.num(n["acquisition_range"], "homography.acquisition_range", &h.acquisition_range);
    r.boolean(n["acquisition_widen"], "homography.acquisition_widen", &h.acquisition_widen);
    r.boolean(n["acquisition_half_turns"], "homography.acquisition_half_turns", &h.acquisition_half_turns);
    double max_rot_deg = h.acquisition_max_rotation * 180.0 / M_PI;
    r.num(n["acquisition_max_rotation"], "homography.acquisition_max_rotation", &max_rot_deg);
    r.check(max_rot_deg >= 0 && max_rot_deg <= 180, "homography.acquisition_max_rotation", "must be in [0, 180] (degrees)");
    h.acquisition_max_rotation = max_rot_deg * M_PI / 180.0;
    r.num(n["min_overlap"], "homography.min_overlap", &h.min_overlap);
    r.num(n["max_residual"], "homography.max_residual", &h.max_residual);
    r.num(n["accept_residual"], "homography.accept_residual", &h.accept_residual);
    r.check(h.coarsest_width >= 8 && h.coarsest_width <= 4096, "homography.coarsest_width", "must be in [8, 4096] (pixels)");
    r.check(h.finest_width >= 0 && h.finest_width <= 16384, "homography.finest_width", "must be in [0, 16384] (0: full resolution)");
    r.check(h.iterations >= 1 && h.iterations <= 1000, "homography.iterations", "must be in [1, 1000]");
    r.check(h.tolerance > 0 && h.tolerance <= 10, "homography.tolerance", "must be in (0, 10] (level pixels)");
    r.check(h.acquisition_starts >= 1 && h.acquisition_starts <= 360, "homography.acquisition_starts", "must be in [1, 360]");
    r.check(h.acquisition_range >= 0 && h.acquisition_range <= 2, "homography.acquisition_range",
            "must be in [0, 2] (normalized units)");
    r.check(h.min_overlap > 0 && h.min_overlap <= 1, "homography.min_overlap", "must be in (0, 1]");
    r.check(h.max_residual > 0 && h.max_residual <= 255, "homography.max_residual", "must be in (0, 255]");
    r.check(h.accept_residual > 0 && h.accept_residual <= 255, "homography.accept_residual", "must be in (0, 255]");
    r.num(n["acquisition_max_scale"], "homography.acquisition_max_scale", &h.acquisition_max_scale);
    r.check(h.acquisition_max_scale >= 1 && h.acquisition_max_scale <= 8, "homography.acquisition_max_scale",
            "must be in [1, 8] (1: no scale search)");
    r.integer(n["acquisition_scale_steps"], "homography.acquisition_scale_steps", &h.acquisition_scale_steps);
    r.check(h.acquisition_scale_steps >= 1 && h.acquisition_scale_steps <= 8, "homography.acquisition_scale_steps",
            "must be in [1, 8] (scales per factor of 2)");
    r.integer(n["acquisition_moment_starts"], "homography.acquisition_moment_starts", &h.acquisition_moment_starts);
    r.check(h.acquisition_moment_starts >= 0 && h.acquisition_moment_starts <= 360, "homography.acquisition_moment_starts",
            "must be in [0, 360] (0: no moment candidates)");
    r.integer(n["photometric"], "homography.photometric", &h.photometric);
    r.check(h.photometric >= 0 && h.photometric <= 2, "homography.photometric", "must be 0, 1 or 2 (none, gain and bias, with a gradient)");
    r.num(n["max_gain"], "homography.max_gain", &h.max_gain);
    r.check(std::isfinite(h.max_gain) && h.max_gain >= 1, "homography.max_gain", "must be finite and >= 1");
    r.num(n["max_gradient"], "homography.max_gradient", &h.max_gradient);
    r.check(std::isfinite(h.max_gradient) && h.max_gradient >= 0 && h.max_gradient < 1, "homography.max_gradient", "must be in [0, 1)");
    r.integer(n["verify_cells"], "homography.verify_cells", &h.verify_cells);
    r.check(h.verify_cells >= 0 && h.verify_cells <= kMaxVerifyCells, "homography.verify_cells", "must be in [0, 8] (0: no verification)");
    r.num(n["verify_texture"], "homography.verify_texture", &h.verify_texture);
    r.check(std::isfinite(h.verify_texture) && h.verify_texture >= 0, "homography.verify_texture", "must be >= 0 (0-255 scale)");
    r.num(n["verify_zncc"], "homography.verify_zncc", &h.verify_zncc);
    r.check(h.verify_zncc > 0 && h.verify_zncc <= 1, "homography.verify_zncc", "must be in (0, 1]");
    r.num(n["verify_fraction"], "homography.verify_fraction", &h.verify_fraction);
    r.check(h.verify_fraction > 0 && h.verify_fraction <= 1, "homography.verify_fraction", "must be in (0, 1]");
    r.num(n["verify_occluded"], "homography.verify_occluded", &h.verify_occluded);
    r.check(h.verify_occluded >= 0 && h.verify_occluded < 1, "homography.verify_occluded", "must be in [0, 1)");
    r.num(n["robust"], "homography.robust", &h.robust);
    r.check(std::isfinite(h.robust) && (h.robust == 0 || h.robust >= 1), "homography.robust",
            "must be 0 (no robust weights) or a finite number of sigmas >= 1");
    r.num(n["robust_floor"], "homography.robust_floor", &h.robust_floor);
    r.check(std::isfinite(h.robust_floor) && h.robust_floor > 0, "homography.robust_floor", "must be finite and > 0 (0-255 scale)");
    r.num(n["match_noise"], "homography.match_noise", &h.match_noise);
    r.check(h.match_noise >= 1 && h.match_noise <= 10, "homography.match_noise",
            "must be in [1, 10] (times the residual the images' noise leaves)");
    r.num(n["match_residual"], "homography.match_residual", &h.match_residual);
    r.check(h.match_residual >= 0 && h.match_residual <= 20, "homography.match_residual", "must be in [0, 20] (0-255 scale)");
  }
  if (const Node n = root["converged"]; !absent(n)) {
    r.only(n, "converged", {"error", "ssd", "pose_m", "pose_deg", "frames"});
    r.num(n["error"], "converged.error", &c.converged_error);
    r.check(c.converged_error > 0, "converged.error", "must be positive");
    r.num(n["pose_m"], "converged.pose_m", &c.converged_pose_m);
    r.num(n["pose_deg"], "converged.pose_deg", &c.converged_pose_deg);
    r.check(c.converged_pose_m > 0 && c.converged_pose_m <= 0.01, "converged.pose_m", "must be in (0, 0.01] m");
    r.check(c.converged_pose_deg > 0 && c.converged_pose_deg <= 1, "converged.pose_deg", "must be in (0, 1] degrees");
    r.num(n["ssd"], "converged.ssd", &c.converged_ssd);
    r.check(c.converged_ssd > 0, "converged.ssd", "must be positive");
    r.integer(n["frames"], "converged.frames", &c.converged_frames);
    r.check(c.converged_frames >= 1 && c.converged_frames <= kMaxConvergedFrames, "converged.frames",
            "must be in [1, 100]");
  }
  if (const Node n = root["timing"]; !absent(n)) {
    r.only(n, "timing", {"deadline_ms", "watchdog_ms", "max_misses", "max_age_ms"});
    r.num(n["max_age_ms"], "timing.max_age_ms", &c.max_age_ms);
    r.check(c.max_age_ms >= 5 && c.max_age_ms <= 1000, "timing.max_age_ms", "must be in [5, 1000] ms");
    r.num(n["deadline_ms"], "timing.deadline_ms", &c.deadline_ms);
    r.num(n["watchdog_ms"], "timing.watchdog_ms", &c.watchdog_ms);
    r.integer(n["max_misses"], "timing.max_misses", &c.max_misses);
    r.check(c.deadline_ms > 0 && c.deadline_ms <= 1000, "timing.deadline_ms", "must be in (0, 1000] ms");
    r.check(c.watchdog_ms >= kMinWatchdogMs && c.watchdog_ms <= kMaxWatchdogMs, "timing.watchdog_ms",
            "must be in [" + fmt(kMinWatchdogMs) + ", " + fmt(kMaxWatchdogMs) +
                "] ms (the robot must be told to stop soon after the images stop, and not between two frames)");
    r.check(c.max_misses >= 1, "timing.max_misses", "must be >= 1");
  }
  if (const Node n = root["lcm"]; !absent(n)) {
    r.only(n, "lcm", {"url", "image", "twist", "status", "flange_twist", "image_source"});
    std::string src;
    r.str(n["image_source"], "lcm.image_source", &src);
    if (!src.empty())
      r.check(parse_source_id(src, &c.image_source), "lcm.image_source",
              "'" + src + "' is not a source id (1-16 hex digits, not 0, as phomo-camera prints it; \"\": the first heard)");
    r.str(n["flange_twist"], "lcm.flange_twist", &c.flange_twist_channel);
    r.str(n["url"], "lcm.url", &c.lcm_url);
    r.str(n["image"], "lcm.image", &c.image_channel);
    r.str(n["twist"], "lcm.twist", &c.twist_channel);
    r.str(n["status"], "lcm.status", &c.status_channel);
  }
  {
    const std::pair<const char*, const std::string*> ch[] = {{"lcm.image", &c.image_channel},
                                                             {"lcm.twist", &c.twist_channel},
                                                             {"lcm.status", &c.status_channel},
                                                             {"lcm.flange_twist", &c.flange_twist_channel}};
    for (int i = 0; i < 4; ++i) {
      if (i == 3 && ch[i].second->empty()) continue;  // not published
      r.check(literal_channel(*ch[i].second), ch[i].first,
              "'" + *ch[i].second + "' is not a channel name (1-63 of A-Z a-z 0-9 _ - / :; no pattern)");
      for (int j = 0; j < i; ++j)
        r.check(*ch[i].second != *ch[j].second, ch[i].first,
                "'" + *ch[i].second + "' is also " + ch[j].first + ": inputs and outputs may not share a channel");
    }
  }
  if (const Node n = root["realtime"]; !absent(n)) {
    r.only(n, "realtime", {"mlockall", "priority", "cpu"});
    int ml = c.mlockall;
    r.integer(n["mlockall"], "realtime.mlockall", &ml);
    c.mlockall = ml != 0;
    r.integer(n["priority"], "realtime.priority", &c.rt_priority);
    r.integer(n["cpu"], "realtime.cpu", &c.cpu);
    r.check(c.rt_priority >= 0 && c.rt_priority <= 99, "realtime.priority", "must be in [0, 99]");
  }
  if (const Node n = root["robot"]; !absent(n)) {
    r.only(n, "robot", {"hand_eye"});
    const Node he = n["hand_eye"];
    if (!absent(he)) {
      if (!he.IsSequence() || he.size() != 6) r.fail("robot.hand_eye", "must be [tx, ty, tz, rx, ry, rz] (m, theta-u rad): eMc");
      for (int i = 0; i < 6; ++i) {
        r.num(he[i], "robot.hand_eye", &c.hand_eye[i]);
        r.check(std::isfinite(c.hand_eye[i]), "robot.hand_eye", "must be finite");
      }
      c.has_hand_eye = true;
    }
  }
  if (const Node n = root["teach"]; !absent(n)) {
    r.only(n, "teach", {"frames"});
    r.integer(n["frames"], "teach.frames", &c.teach_frames);
    r.check(c.teach_frames >= 1, "teach.frames", "must be >= 1");
  }
}

void parse_into(const std::string& text, const std::string& source, ControllerConfig& c) {
  // OpenCV's "%YAML:1.0" directive is not YAML 1.2's: a file that starts with it (as files
  // written for the earlier reader do) is read without that line
  std::string yaml = text;
  if (yaml.rfind("%YAML:", 0) == 0) {
    const std::size_t nl = yaml.find('\n');
    yaml = nl == std::string::npos ? std::string() : "\n" + yaml.substr(nl + 1);  // keep line numbers
  }
  Node root;
  try {
    root = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(source + ": not valid YAML (" + e.what() + ")");
  }
  try {
    apply(root, Reader{source}, c);
  } catch (const YAML::Exception& e) {  // a shape the reader did not expect, named by yaml-cpp
    throw std::runtime_error(source + ": " + e.what());
  }
}

}  // namespace

const char* default_config_yaml() { return kDefault; }

ControllerConfig load_config(const std::string& path) {
  ControllerConfig c;
  c.servo.weight.kind = WeightKind::quartic;
  parse_into(kDefault, "<default>", c);
  c.zstar_given = false;  // the default's depth is nobody's measurement
  if (path.empty()) return c;
  c.source = path;
  c.text = read_bounded(path, kMaxSettingsFile, "config file");
  parse_into(c.text, path, c);
  return c;
}

std::string goal_file_text(double z_star) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", z_star);
  return std::string("# phomo-ctl --teach: the camera's distance to the target plane at the taught pose (m)\nzstar: ") +
         buf + "\n";
}

void apply_goal_depth(ControllerConfig& c) {
  const std::string path = c.desired_dir + "/" + kGoalFile;
  const std::string how =
      "the goal depth is the camera's distance to the target plane at the taught pose, in m (a tape, the robot's "
      "kinematics, or the calibration target's pose at the goal); a wrong one scales the approach (twice the depth, "
      "twice the speed)";
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    if (!c.zstar_given)
      throw std::runtime_error(c.desired_dir + ": no " + kGoalFile + " (taught before the goal depth was recorded, or by "
                               "hand) and the configuration sets no control.zstar: " + how +
                               "; set control.zstar, or teach again with it set");
    return;
  }
  const std::string text = read_bounded(path, 4096, "goal file");
  double z = 0;
  try {
    const Node n = YAML::Load(text);
    if (!n.IsMap() || n.size() != 1 || !n["zstar"]) throw std::runtime_error("");
    z = n["zstar"].as<double>();
  } catch (const std::exception&) {
    throw std::runtime_error(path + ": not a goal file (one key, zstar: the goal depth in m)");
  }
  if (!(z > 0 && z <= kMaxDepth)) throw std::runtime_error(path + ": zstar must be in (0, " + fmt(kMaxDepth) + "] m");
  if (c.zstar_given && std::abs(c.servo.z_star - z) > 1e-9 * z)
    throw std::runtime_error(path + ": the goal depth taught is " + fmt(z) + " m, the configuration's control.zstar " +
                             fmt(c.servo.z_star) + " m: remove one (" + how + ")");
  c.servo.z_star = z;
  c.zstar_given = true;
}

std::string settings_json(const ControllerConfig& c) {
  const ServoConfig& s = c.servo;
  std::array<int, 6> cols{};
  nlohmann::ordered_json j;
  j["method"] = method_name(s.method);
  j["features"] = s.features.set == FeatureSet::dof6 ? "6dof" : "4dof";
  j["dof"] = task_columns(s, &cols);
  j["weight"] = weight_name(s.weight.kind);
  j["border"] = c.border;
  j["lhat"] = lhat_mode_name(s.control.lhat);
  j["gain"] = s.control.gain;
  j["max_linear_m_s"] = s.control.max_linear;
  j["max_angular_rad_s"] = s.control.max_angular;
  j["max_condition"] = s.control.max_condition;
  j["plane"] = s.plane_estimator.enabled ? "estimated" : "zstar";
  j["zstar_m"] = s.z_star;
  j["shift_deg"] = {s.features.d1 * 180 / M_PI, s.features.d2 * 180 / M_PI};
  j["luminance_gain"] = s.luminance_gain;
  j["luminance_level_width"] = s.luminance_level_width;
  j["luminance_refine"] = s.luminance_refine;
  j["hybrid"] = {{"to_luminance", s.hybrid.to_luminance}, {"to_moments", s.hybrid.to_moments},
                 {"ssd_growth", s.hybrid.ssd_growth}};
  if (uses_alignment(s.method))
    j["homography"] = {{"patch_level", s.patch_level}, {"coarsest_width", s.homography.coarsest_width}, {"finest_width", s.homography.finest_width},
                       {"iterations", s.homography.iterations}, {"acquisition_starts", s.homography.acquisition_starts},
                       {"acquisition_range", s.homography.acquisition_range},
                       {"acquisition_widen", s.homography.acquisition_widen},
                       {"acquisition_half_turns", s.homography.acquisition_half_turns},
                       {"acquisition_max_rotation_deg", s.homography.acquisition_max_rotation * 180.0 / M_PI}, {"min_overlap", s.homography.min_overlap},
                       {"max_residual", s.homography.max_residual}, {"accept_residual", s.homography.accept_residual},
                       {"acquisition_max_scale", s.homography.acquisition_max_scale},
                       {"acquisition_scale_steps", s.homography.acquisition_scale_steps},
                       {"acquisition_moment_starts", s.homography.acquisition_moment_starts},
                       {"photometric", s.homography.photometric}, {"max_gain", s.homography.max_gain},
                       {"max_gradient", s.homography.max_gradient}, {"verify_cells", s.homography.verify_cells},
                       {"verify_texture", s.homography.verify_texture}, {"verify_zncc", s.homography.verify_zncc},
                       {"verify_fraction", s.homography.verify_fraction},
                       {"verify_occluded", s.homography.verify_occluded}, {"robust", s.homography.robust},
                       {"robust_floor", s.homography.robust_floor}, {"match_noise", s.homography.match_noise},
                       {"match_residual", s.homography.match_residual}};
  j["converged"] = {{"error", c.converged_error}, {"ssd", c.converged_ssd}, {"pose_m", c.converged_pose_m},
                    {"pose_deg", c.converged_pose_deg}, {"frames", c.converged_frames}};
  j["max_linear_accel"] = c.max_linear_accel;
  j["max_angular_accel"] = c.max_angular_accel;
  if (c.has_hand_eye) j["hand_eye"] = c.hand_eye;
  j["flange_twist"] = c.flange_twist_channel;
  j["deadline_ms"] = c.deadline_ms;
  j["watchdog_ms"] = c.watchdog_ms;
  j["max_misses"] = c.max_misses;
  j["channels"] = {{"image", c.image_channel}, {"twist", c.twist_channel}, {"status", c.status_channel}};
  return j.dump();
}

namespace {
// homography: the estimated displacement within zone x the convergence thresholds
bool estimate_within(const ControllerConfig& c, const ServoModel& model, const StepResult& r, double zone) {
  return r.estimate.head<3>().norm() * model.config.z_star < zone * c.converged_pose_m &&
         r.estimate.segment<3>(3).norm() * 180.0 / M_PI < zone * c.converged_pose_deg;
}
}  // namespace

bool step_goal_mismatch(const ControllerConfig& c, const ServoModel& model, const StepResult& r) {
  return uses_alignment(model.config.method) && r.alignment.ok && r.alignment.verified && !r.alignment.matched &&
         estimate_within(c, model, r, kMismatchZone);
}

bool ConvergenceJudge::update(const ControllerConfig& c, const ServoModel& model, const StepResult& r) {
  const int need = std::clamp(c.converged_frames, 1, kMaxConvergedFrames);
  // the methods that align: the alignment's own estimate of the pose, verified and matched (for
  // patch, not the moment error the law drives to zero)
  const bool homography = uses_alignment(model.config.method);
  const bool qualifies = homography ? r.alignment.ok && r.alignment.verified && r.alignment.matched &&
                                          estimate_within(c, model, r, kConvergedZone)
                                    : step_within_convergence(c, model, r);
  ambiguous_rest_ = false;
  if (!qualifies) {
    reset();
    return false;
  }
  s_[head_] = homography ? r.estimate : Vector6d(r.s.head<6>());
  head_ = (head_ + 1) % need;
  n_ = std::min(n_ + 1, need);
  if (n_ < need) return false;
  if (!homography) return true;
  Vector6d mean = Vector6d::Zero();
  for (int i = 0; i < need; ++i) mean += s_[i];
  mean /= need;
  const bool at_goal = mean.head<3>().norm() * model.config.z_star < c.converged_pose_m &&
                       mean.segment<3>(3).norm() * 180.0 / M_PI < c.converged_pose_deg;
  // a taught view that matches itself elsewhere: a rest here may be that place, never claimed
  ambiguous_rest_ = at_goal && model.homography.ambiguous;
  return at_goal && !model.homography.ambiguous;
}

bool step_within_convergence(const ControllerConfig& c, const ServoModel& model, const StepResult& r) {
  if (uses_alignment(model.config.method))
    return r.alignment.ok && r.alignment.verified && r.alignment.matched && estimate_within(c, model, r, 1.0);
  // (a coarse luminance level's SSD is of blurred images: only full resolution converges)
  const bool full = r.level == 1 || !model.has_fine_level();
  return r.mode == ServoMode::luminance ? (full && r.ssd >= 0 && r.ssd < c.converged_ssd) : r.error_norm < c.converged_error;
}

}  // namespace phomo
