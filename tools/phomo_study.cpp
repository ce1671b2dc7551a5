// phomo-study: convergence studies (thesis 4.4.5) over a grid of starting poses, every
// method of the spec in one run, in-process (the simulator's renderer and the core, no
// LCM), N worker processes, resumable, deterministic.
#include <fcntl.h>
#include <sys/file.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstring>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <sstream>
#include <thread>

#include "atomic_file.hpp"
#include "camera_file.hpp"
#include "cli.hpp"
#include "config.hpp"
#include "scene.hpp"
#include "servo.hpp"
#include "world.hpp"

using namespace phomo;
namespace fs = std::filesystem;

static const char* kUsage =
    "phomo-study --spec FILE --out DIR [--jobs N] [--limit K] [--methods A,B] [--trace START] [--shard K/N | --merge]";

namespace {

struct MethodSpec {
  std::string name;
  ServoConfig servo;
  // the controller's convergence thresholds (its configuration's, or the defaults): what the
  // study counts as a run the controller would have reported CONVERGED
  ControllerConfig ctl;
  double border = 1e-2;
  bool true_plane = false;  // the current L with the simulator's plane (validation only)
};

struct Spec {
  std::string path;
  sim::Scene scene;             // the servo condition: its faults act on the servoed frames
  sim::FaultSpec teach_faults;  // the taught image's condition (default: none)
  // The servo conditions: every start is run in each (`conditions:` in the spec: a name and
  // the faults of the servoed frames, the scene file's syntax); without the key, one: the
  // scene's own faults.
  struct Condition {
    std::string name;
    sim::FaultSpec faults;
  };
  std::vector<Condition> conditions;
  Vector6d desired;
  std::vector<double> depths{1.8, 1.9, 2.0};
  double half_extent = 0.2;
  int lateral = 9;
  double rot_z = 25.0;                    // degrees, about the optical axis
  // degrees: the start of lateral cell (gx, gy) is also rotated by tilts[gy % n] about x
  // and tilts[gx % n] about y, so every 3 x 3 block of the grid holds all 9 combinations
  // of {-15, 0, 15}; [0] keeps the optical axis vertical (4 DOF)
  std::vector<double> tilts{0.0};
  // Instead of the grid: every sign combination of one displacement of the camera from the
  // desired pose (the thesis's 4.5.1: [5, 12.5, 10] cm and [5, 5, 25] deg), 64 starts
  // shown as an 8 x 8 map (columns: translation signs, rows: rotation signs).
  bool signs = false;
  double disp_t[3] = {0, 0, 0}, disp_r_deg[3] = {0, 0, 0};
  // keep only the sign combinations whose start sees at least this fraction of the target's
  // area (in front of the camera, inside the image): the thesis's 3.4.1 tasks are defined where
  // the target stays in view; 0 keeps all 64
  double in_view = 0;
  // Or explicit starting poses cMo [tx, ty, tz, rx, ry, rz] (a scene's start, a demo's)
  std::vector<Vector6d> explicit_starts;
  int iterations = 300;
  double dt = 0.04;
  // a run stops once it has met every criterion (pose and SSD) with the commanded twist
  // below settle_speed (m/s and rad/s: the camera has all but stopped, so the final pose
  // no longer changes) for `settle` iterations in a row (0: always run every iteration)
  int settle = 20;
  double settle_speed = 1e-4;
  double error = 1e-10, ssd = 1.0, pose_m = 1e-3, pose_deg = 0.1;
  std::vector<MethodSpec> methods;
};

struct Start {
  int index, depth_i, gx, gy;
  double rx_deg, ry_deg;  // tilt about x and y
  Vector6d cMo;
  int condition = 0;      // Spec::conditions
};

volatile std::sig_atomic_t g_stop_requested = 0;
void on_stop_signal(int) { g_stop_requested = 1; }

[[noreturn]] void fail(const Spec& s, const std::string& key, const std::string& what) {
  throw std::runtime_error(s.path + ": " + key + ": " + what);
}

Spec parse_spec(const std::string& path);

// yaml-cpp's conversion errors ("bad conversion") name neither the file nor the place:
// every one is reported with both.
Spec load_spec(const std::string& path) {
  try {
    return parse_spec(path);
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(path + ": line " + std::to_string(e.mark.line + 1) + ", column " +
                             std::to_string(e.mark.column + 1) + ": " + e.msg + " (a value of the wrong type?)");
  }
}

// A `faults:` map in the scene file's syntax (every key checked by the scene parser).
sim::FaultSpec parse_faults(const Spec& s, const YAML::Node& faults, const std::string& where, const std::string& base) {
  YAML::Node wrap;
  wrap["faults"] = faults;
  try {
    return sim::parse_scene(YAML::Dump(wrap), s.path + ": " + where, base).faults;
  } catch (const std::exception& e) {
    fail(s, where, e.what());
  }
}

Spec parse_spec(const std::string& path) {
  Spec s;
  s.path = path;
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
  const std::set<std::string> keys{"scene", "desired", "grid", "displacement", "starts", "control", "criteria", "methods",
                                   "teach", "conditions"};
  for (const auto& kv : root)
    if (!keys.count(kv.first.as<std::string>())) fail(s, kv.first.as<std::string>(), "unknown key");
  const std::string base = fs::path(path).parent_path().string();
  s.scene = root["scene"] ? sim::load_scene((fs::path(base) / root["scene"].as<std::string>()).string()) : sim::default_scene();
  // The taught image comes from the clean scene: the scene's faults (light, noise, occluder)
  // are what changed between teach and servo. `teach: {faults: {...}}` names the taught
  // image's own condition (the scene file's syntax).
  if (const YAML::Node t = root["teach"]) {
    for (const auto& kv : t)
      if (kv.first.as<std::string>() != "faults") fail(s, "teach." + kv.first.as<std::string>(), "unknown key (faults)");
    if (t["faults"]) {
      s.teach_faults = parse_faults(s, t["faults"], "teach", base);
      if (s.teach_faults.occluder_size > 0 && s.teach_faults.occluder_size != s.scene.faults.occluder_size)
        fail(s, "teach.faults.occluder", "the taught condition's occluder must be the scene's (same size)");
    }
  }
  if (const YAML::Node cs = root["conditions"]) {
    if (!cs.IsSequence() || cs.size() == 0) fail(s, "conditions", "a list of {name, faults}");
    std::set<std::string> names;
    for (const auto& c : cs) {
      if (!c.IsMap() || !c["name"]) fail(s, "conditions", "each condition is a map with a name (and faults)");
      Spec::Condition k;
      k.name = c["name"].as<std::string>();
      if (!names.insert(k.name).second) fail(s, "conditions", "two conditions named " + k.name);
      for (const auto& kv : c)
        if (kv.first.as<std::string>() != "name" && kv.first.as<std::string>() != "faults")
          fail(s, "conditions." + k.name + "." + kv.first.as<std::string>(), "unknown key (name, faults)");
      if (c["faults"]) k.faults = parse_faults(s, c["faults"], "conditions." + k.name, base);
      s.conditions.push_back(k);
    }
  } else {
    s.conditions.push_back({"scene", s.scene.faults});
  }
  // one world for every condition: it carries the occluder if any condition has one (all
  // of one size), parked out of view in the others
  for (const auto& k : s.conditions)
    if (k.faults.occluder_size > 0) {
      if (s.scene.faults.occluder_size > 0 && s.scene.faults.occluder_size != k.faults.occluder_size)
        fail(s, "conditions." + k.name + ".faults.occluder.size", "every occluder of a spec has one size");
      s.scene.faults.occluder_size = k.faults.occluder_size;
      s.scene.faults.occluder_gray = k.faults.occluder_gray;
    }
  const auto d = root["desired"] ? root["desired"].as<std::vector<double>>() : std::vector<double>{0, 0, 1.8, 0, 0, 0.1745};
  if (d.size() != 6) fail(s, "desired", "must be [tx, ty, tz, rx, ry, rz]");
  for (int i = 0; i < 6; ++i) s.desired[i] = d[i];
  if (const YAML::Node g = root["grid"]) {
    if (g["depths"]) s.depths = g["depths"].as<std::vector<double>>();
    if (g["half_extent"]) s.half_extent = g["half_extent"].as<double>();
    if (g["lateral"]) s.lateral = g["lateral"].as<int>();
    if (g["rotation_z_deg"]) s.rot_z = g["rotation_z_deg"].as<double>();
    if (g["tilts_deg"]) s.tilts = g["tilts_deg"].as<std::vector<double>>();
    for (const auto& kv : g)
      if (!std::set<std::string>{"depths", "half_extent", "lateral", "rotation_z_deg", "tilts_deg"}.count(kv.first.as<std::string>()))
        fail(s, "grid." + kv.first.as<std::string>(), "unknown key (depths, half_extent, lateral, rotation_z_deg, tilts_deg)");
  }
  if (const YAML::Node g = root["displacement"]) {
    if (root["grid"]) fail(s, "displacement", "a spec has a grid or a displacement, not both");
    for (const auto& kv : g)
      if (!std::set<std::string>{"translation", "rotation_deg", "in_view"}.count(kv.first.as<std::string>()))
        fail(s, "displacement." + kv.first.as<std::string>(), "unknown key (translation, rotation_deg, in_view)");
    if (g["in_view"]) s.in_view = g["in_view"].as<double>();
    if (!(s.in_view >= 0 && s.in_view <= 1)) fail(s, "displacement.in_view", "must be in [0, 1] (a fraction of the target)");
    const auto t = g["translation"] ? g["translation"].as<std::vector<double>>() : std::vector<double>{};
    const auto r = g["rotation_deg"] ? g["rotation_deg"].as<std::vector<double>>() : std::vector<double>{};
    if (t.size() != 3 || r.size() != 3) fail(s, "displacement", "needs translation: [x, y, z] (m) and rotation_deg: [x, y, z]");
    s.signs = true;
    for (int i = 0; i < 3; ++i) {
      s.disp_t[i] = t[i];
      s.disp_r_deg[i] = r[i];
    }
    s.lateral = 8;
    s.depths = {s.desired[2]};
    s.half_extent = 0;
  }
  if (const YAML::Node g = root["starts"]) {
    if (root["grid"] || root["displacement"]) fail(s, "starts", "a spec has one of grid, displacement, starts");
    if (!g.IsSequence() || g.size() == 0) fail(s, "starts", "a list of poses cMo [tx, ty, tz, rx, ry, rz]");
    for (const auto& p : g) {
      const auto v = p.as<std::vector<double>>();
      if (v.size() != 6) fail(s, "starts", "each pose is [tx, ty, tz, rx, ry, rz]");
      Vector6d c;
      for (int i = 0; i < 6; ++i) c[i] = v[i];
      s.explicit_starts.push_back(c);
    }
    s.lateral = static_cast<int>(s.explicit_starts.size());
    s.depths = {s.desired[2]};
    s.half_extent = 0;
  }
  if (const YAML::Node c = root["control"]) {
    if (c["iterations"]) s.iterations = c["iterations"].as<int>();
    if (c["dt"]) s.dt = c["dt"].as<double>();
    if (c["settle"]) s.settle = c["settle"].as<int>();
    if (c["settle_speed"]) s.settle_speed = c["settle_speed"].as<double>();
    for (const auto& kv : c)
      if (!std::set<std::string>{"iterations", "dt", "settle", "settle_speed"}.count(kv.first.as<std::string>()))
        fail(s, "control." + kv.first.as<std::string>(), "unknown key (iterations, dt, settle, settle_speed)");
    if (s.settle < 0) fail(s, "control.settle", "must be >= 0");
  }
  if (const YAML::Node c = root["criteria"]) {
    for (const auto& kv : c)
      if (!std::set<std::string>{"error", "ssd", "pose_m", "pose_deg"}.count(kv.first.as<std::string>()))
        fail(s, "criteria." + kv.first.as<std::string>(), "unknown key (error, ssd, pose_m, pose_deg)");
    if (c["error"]) s.error = c["error"].as<double>();
    if (c["ssd"]) s.ssd = c["ssd"].as<double>();
    if (c["pose_m"]) s.pose_m = c["pose_m"].as<double>();
    if (c["pose_deg"]) s.pose_deg = c["pose_deg"].as<double>();
  }
  if (s.lateral < 1 || s.depths.empty() || s.iterations < 1) fail(s, "grid", "needs depths, lateral >= 1, iterations >= 1");
  auto need = [&](bool ok, const std::string& key, const std::string& what) {
    if (!ok) fail(s, key, what);
  };
  auto finite_pos = [](double v) { return std::isfinite(v) && v > 0; };
  need(s.lateral <= 1000, "grid.lateral", "must be in [1, 1000]");
  need(s.iterations <= 100000, "control.iterations", "must be in [1, 100000]");
  need(std::isfinite(s.dt) && s.dt > 0 && s.dt <= 1, "control.dt", "must be in (0, 1] s");
  need(std::isfinite(s.settle_speed) && s.settle_speed >= 0, "control.settle_speed", "must be >= 0");
  need(std::isfinite(s.half_extent) && s.half_extent >= 0, "grid.half_extent", "must be >= 0 (m)");
  need(std::isfinite(s.rot_z), "grid.rotation_z_deg", "must be finite");
  for (double z : s.depths) need(finite_pos(z), "grid.depths", "must be positive (m)");
  for (double t : s.tilts) need(std::isfinite(t) && std::abs(t) < 90, "grid.tilts_deg", "must be in (-90, 90) deg");
  for (int i = 0; i < 6; ++i) need(std::isfinite(s.desired[i]), "desired", "must be finite");
  need(s.desired[2] > 0, "desired", "tz must be positive (the target in front of the camera)");
  need(finite_pos(s.error) && finite_pos(s.ssd) && finite_pos(s.pose_m) && finite_pos(s.pose_deg), "criteria",
       "error, ssd, pose_m and pose_deg must be positive");
  need(static_cast<double>(s.lateral) * s.lateral * s.depths.size() <= 1e6, "grid",
       "more than 10^6 starts");
  if (s.tilts.empty()) fail(s, "grid.tilts_deg", "needs at least one value ([0] for 4 DOF)");
  if (!root["methods"] || !root["methods"].IsSequence()) fail(s, "methods", "must be a list");
  for (YAML::const_iterator mit = root["methods"].begin(); mit != root["methods"].end(); ++mit) {
    const YAML::Node m = *mit;
    MethodSpec ms;
    if (!m.IsMap() || !m["name"]) fail(s, "methods", "each method is a map with a name");
    ms.name = m["name"].as<std::string>();
    static const std::set<std::string> method_keys{
        "name", "config", "kind", "weight", "border", "features", "lhat", "gain", "luminance_gain", "luminance_L", "law",
        "mu", "max_linear", "max_angular", "dof", "luminance_scale", "to_luminance", "to_moments", "ssd_growth",
        "plane", "luminance_refine", "luminance_level_width", "homography_coarsest_width", "homography_finest_width",
        "homography_range", "homography_starts", "homography_photometric", "homography_verify_cells",
        "homography_max_scale", "homography_moment_starts", "homography_widen", "homography_half_turns", "homography_robust", "homography_robust_floor", "patch_level"};
    std::string known;
    for (const auto& k : method_keys) known += (known.empty() ? "" : ", ") + k;
    for (const auto& kv : m)
      if (!method_keys.count(kv.first.as<std::string>()))
        fail(s, "methods." + ms.name + "." + kv.first.as<std::string>(), "unknown key (" + known + ")");
    ServoConfig& c = ms.servo;
    const std::string key = "methods." + ms.name + ".";
    // The base: a controller configuration (exactly what phomo-ctl runs: `default` is its
    // embedded one) or the study's own defaults; the method's other keys override it.
    if (m["config"]) {
      const std::string cf = m["config"].as<std::string>();
      ControllerConfig cc;
      try {
        cc = load_config(cf == "default" ? "" : (fs::path(cf).is_absolute() ? fs::path(cf) : fs::path(base) / cf).string());
      } catch (const std::exception& e) {
        fail(s, key + "config", e.what());
      }
      if (cc.auto_shift) fail(s, key + "config", "shift: auto is not supported in studies (give the angles)");
      c = cc.servo;
      ms.ctl = cc;
      ms.border = cc.border;
    } else {
      c.weight.kind = WeightKind::none;
      c.features.set = FeatureSet::dof4;
      c.control.gain = 2.0;
      c.luminance_gain = m["gain"] ? m["gain"].as<double>() : 2.0;
      c.control.max_linear = c.control.max_angular = INFINITY;  // kinematic: no speed limit
    }
    if (m["kind"] && !parse_method(m["kind"].as<std::string>(), &c.method))
      fail(s, key + "kind", "moments, luminance, hybrid, homography or patch");
    if (m["weight"] && !parse_weight_kind(m["weight"].as<std::string>(), &c.weight.kind))
      fail(s, key + "weight", "none, gauss or quartic");
    if (m["weight"] || m["border"]) c.weight.a = 0.0;  // picked from the border below
    if (m["border"]) ms.border = m["border"].as<double>();
    if (m["features"]) {
      const std::string feats = m["features"].as<std::string>();
      if (feats != "4dof" && feats != "6dof") fail(s, key + "features", "4dof or 6dof");
      c.features.set = feats == "6dof" ? FeatureSet::dof6 : FeatureSet::dof4;
      if (!m["dof"]) c.dof = 0;
    }
    if (m["lhat"] && !parse_lhat_mode(m["lhat"].as<std::string>(), &c.control.lhat))
      fail(s, key + "lhat", "current, desired or mean");
    if (m["gain"]) c.control.gain = m["gain"].as<double>();
    if (m["luminance_gain"]) c.luminance_gain = m["luminance_gain"].as<double>();
    if (m["law"]) {
      const std::string l = m["law"].as<std::string>();
      if (l != "gauss_newton" && l != "levenberg_marquardt") fail(s, key + "law", "gauss_newton or levenberg_marquardt");
      c.luminance.law = l == "levenberg_marquardt" ? LuminanceLaw::levenberg_marquardt : LuminanceLaw::gauss_newton;
    }
    if (m["mu"]) c.luminance.mu = m["mu"].as<double>();
    // the luminance law's L: the current image's gradients (default) or the desired image's
    if (m["luminance_L"]) {
      const std::string l = m["luminance_L"].as<std::string>();
      if (l != "current" && l != "desired") fail(s, key + "luminance_L", "current or desired");
      c.luminance.desired_L = l == "desired";
    }
    if (m["max_linear"]) c.control.max_linear = m["max_linear"].as<double>();
    if (m["max_angular"]) c.control.max_angular = m["max_angular"].as<double>();
    if (m["to_luminance"]) c.hybrid.to_luminance = m["to_luminance"].as<double>();
    if (m["to_moments"]) c.hybrid.to_moments = m["to_moments"].as<double>();
    if (m["ssd_growth"]) c.hybrid.ssd_growth = m["ssd_growth"].as<double>();
    if (!(c.hybrid.to_moments > c.hybrid.to_luminance)) fail(s, key + "to_moments", "must exceed to_luminance");
    // the current L's plane: zstar (parallel at Z*), estimated (online, the controller's
    // estimator), true (the simulator's, to validate the law and the estimate)
    if (m["plane"]) {
      const std::string pl = m["plane"].as<std::string>();
      if (pl != "zstar" && pl != "estimated" && pl != "true") fail(s, key + "plane", "zstar, estimated or true");
      c.plane_estimator.enabled = pl == "estimated";
      ms.true_plane = pl == "true";
    }
    if (m["luminance_refine"]) c.luminance_refine = m["luminance_refine"].as<double>();
    if (m["luminance_level_width"]) c.luminance_level_width = m["luminance_level_width"].as<int>();
    if (m["luminance_scale"]) {
      c.luminance.scale = m["luminance_scale"].as<int>();
      c.luminance_level_width = 0;  // the scale as given
      if (c.luminance.scale < 1) fail(s, key + "luminance_scale", "must be >= 1");
    }
    if (m["patch_level"]) c.patch_level = m["patch_level"].as<int>();
    if (m["homography_coarsest_width"]) c.homography.coarsest_width = m["homography_coarsest_width"].as<int>();
    if (m["homography_finest_width"]) c.homography.finest_width = m["homography_finest_width"].as<int>();
    if (m["homography_range"]) c.homography.acquisition_range = m["homography_range"].as<double>();
    if (m["homography_widen"]) c.homography.acquisition_widen = m["homography_widen"].as<bool>();
    if (m["homography_half_turns"]) c.homography.acquisition_half_turns = m["homography_half_turns"].as<bool>();
    if (m["homography_starts"]) c.homography.acquisition_starts = m["homography_starts"].as<int>();
    if (m["homography_photometric"]) c.homography.photometric = m["homography_photometric"].as<int>();
    if (m["homography_verify_cells"]) c.homography.verify_cells = m["homography_verify_cells"].as<int>();
    if (m["homography_max_scale"]) c.homography.acquisition_max_scale = m["homography_max_scale"].as<double>();
    if (m["homography_moment_starts"]) c.homography.acquisition_moment_starts = m["homography_moment_starts"].as<int>();
    need(c.homography.acquisition_moment_starts >= 0 && c.homography.acquisition_moment_starts <= 360,
         key + "homography_moment_starts", "must be in [0, 360] (0: no moment candidates)");
    if (m["homography_robust"]) c.homography.robust = m["homography_robust"].as<double>();
    if (m["homography_robust_floor"]) c.homography.robust_floor = m["homography_robust_floor"].as<double>();
    need(std::isfinite(c.homography.robust_floor) && c.homography.robust_floor > 0, key + "homography_robust_floor",
         "must be finite and > 0 (0-255 scale)");
    need(std::isfinite(c.homography.robust) && (c.homography.robust == 0 || c.homography.robust >= 1),
         key + "homography_robust", "must be 0 (no robust weights) or a finite number of sigmas >= 1");
    need(c.homography.acquisition_max_scale >= 1 && c.homography.acquisition_max_scale <= 8, key + "homography_max_scale",
         "must be in [1, 8] (1: no scale search)");
    need(c.homography.photometric >= 0 && c.homography.photometric <= 2, key + "homography_photometric",
         "must be 0, 1 or 2 (none, gain and bias, with a gradient)");
    need(c.homography.verify_cells >= 0 && c.homography.verify_cells <= kMaxVerifyCells, key + "homography_verify_cells",
         "must be in [0, 8] (0: no verification)");
    need(c.homography.coarsest_width >= 8 && c.homography.coarsest_width <= 4096, key + "homography_coarsest_width",
         "must be in [8, 4096] (pixels)");
    need(c.homography.finest_width >= 0 && c.homography.finest_width <= 16384, key + "homography_finest_width",
         "must be in [0, 16384] (0: full resolution)");
    need(c.homography.acquisition_range >= 0 && c.homography.acquisition_range <= 2, key + "homography_range",
         "must be in [0, 2] (normalized units)");
    need(c.homography.acquisition_starts >= 1 && c.homography.acquisition_starts <= 360, key + "homography_starts",
         "must be in [1, 360]");
    if (m["dof"]) {
      c.dof = m["dof"].as<int>();
      if (c.dof != 4 && c.dof != 6) fail(s, key + "dof", "4 or 6");
    }
    if (c.dof == 4 && c.features.set == FeatureSet::dof6) fail(s, key + "dof", "4 with 6dof features");
    need(finite_pos(c.control.gain), key + "gain", "must be positive");
    need(finite_pos(c.luminance_gain), key + "luminance_gain", "must be positive");
    need(c.weight.kind == WeightKind::none || (ms.border > 0 && ms.border < 1), key + "border", "must be in (0, 1)");
    need(c.control.max_linear > 0, key + "max_linear", "must be > 0 (m/s; .inf: none; 0 would hold the camera still)");
    need(c.control.max_angular > 0, key + "max_angular", "must be > 0 (rad/s; .inf: none; 0 would hold the camera still)");
    need(std::isfinite(c.luminance.mu) && c.luminance.mu >= 0, key + "mu", "must be >= 0");
    need(finite_pos(c.hybrid.to_luminance), key + "to_luminance", "must be positive");
    need(std::isfinite(c.hybrid.to_moments), key + "to_moments", "must be finite");
    need(finite_pos(c.hybrid.ssd_growth), key + "ssd_growth", "must be positive");
    need(std::isfinite(c.luminance_refine) && c.luminance_refine >= 0, key + "luminance_refine", "must be >= 0");
    need(c.luminance_level_width >= 0 && c.luminance_level_width <= 4096, key + "luminance_level_width", "must be in [0, 4096]");
    need(c.luminance.scale <= 64, key + "luminance_scale", "must be in [1, 64]");
    c.z_star = s.desired[2];
    s.methods.push_back(ms);
  }
  return s;
}

std::vector<Start> base_starts(const Spec& s);

// Every start in every condition: condition c's copy of start i is start c * n + i (n: one
// past the last base index; a displacement's starts left out of view keep their numbers).
std::vector<Start> starts(const Spec& s) {
  const std::vector<Start> base = base_starts(s);
  const int n = base.empty() ? 0 : base.back().index + 1;
  std::vector<Start> out;
  for (int c = 0; c < static_cast<int>(s.conditions.size()); ++c)
    for (Start st : base) {
      st.index += c * n;
      st.condition = c;
      out.push_back(st);
    }
  return out;
}

// The fraction of the target's area that a camera at cMo sees (in front of it, inside the
// image), from a 41 x 41 grid of points over the target rectangle (z = 0 of the target frame).
double target_in_view(const Spec& s, const Pose& cMo) {
  const Intrinsics cam = intrinsics_from_fovy(s.scene.width, s.scene.height, s.scene.fovy);
  constexpr int n = 41;
  int seen = 0;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d p((i + 0.5) / n - 0.5, (j + 0.5) / n - 0.5, 0);
      const Eigen::Vector3d c = cMo.R * Eigen::Vector3d(p.x() * s.scene.target.width, p.y() * s.scene.target.height, 0) + cMo.t;
      if (c.z() <= 1e-6) continue;
      const double u = cam.u_of_x(c.x() / c.z()), v = cam.v_of_y(c.y() / c.z());
      seen += u >= -0.5 && u <= cam.width - 0.5 && v >= -0.5 && v <= cam.height - 0.5;
    }
  return static_cast<double>(seen) / (n * n);
}

std::vector<Start> base_starts(const Spec& s) {
  std::vector<Start> out;
  const Pose desired = pose_from_vector(s.desired);
  int idx = 0;
  if (!s.explicit_starts.empty()) {
    for (const Vector6d& c : s.explicit_starts) {
      const Pose rel = desired * pose_from_vector(c).inverse();  // the start's offset, for the tilt classes
      const Vector6d d = vector_from_pose(rel);
      out.push_back({idx, 0, idx, 0, d[3] * 180.0 / M_PI, d[4] * 180.0 / M_PI, c});
      ++idx;
    }
    return out;
  }
  if (s.signs) {  // bit i of the translation (rotation) code: the sign of axis i
    for (int rc = 0; rc < 8; ++rc)
      for (int tc = 0; tc < 8; ++tc) {
        Vector6d d;
        for (int i = 0; i < 3; ++i) {
          d[i] = (tc >> i & 1 ? -1.0 : 1.0) * s.disp_t[i];
          d[3 + i] = (rc >> i & 1 ? -1.0 : 1.0) * s.disp_r_deg[i] * M_PI / 180.0;
        }
        const Pose cMo = pose_from_vector(d).inverse() * desired;
        const int index = idx++;  // the sign code: a start left out keeps its place in the map
        if (s.in_view > 0 && target_in_view(s, cMo) < s.in_view) continue;
        out.push_back({index, 0, tc, rc, d[3] * 180.0 / M_PI, d[4] * 180.0 / M_PI, vector_from_pose(cMo)});
      }
    if (out.empty()) fail(s, "displacement.in_view", "no sign combination keeps that much of the target in view");
    return out;
  }
  const int nt = static_cast<int>(s.tilts.size());
  for (int di = 0; di < static_cast<int>(s.depths.size()); ++di)
    for (int gy = 0; gy < s.lateral; ++gy)
      for (int gx = 0; gx < s.lateral; ++gx) {
        const double step = s.lateral > 1 ? 2 * s.half_extent / (s.lateral - 1) : 0.0;
        const double x = -s.half_extent + gx * step, y = -s.half_extent + gy * step;
        const double rx = s.tilts[gy % nt], ry = s.tilts[gx % nt];
        // the desired camera moved laterally, to the depth, rotated about its optical axis
        // and tilted about x and y (theta-u), expressed as cMo
        Vector6d d;
        d << x, y, desired.t.z() - s.depths[di], rx * M_PI / 180.0, ry * M_PI / 180.0, s.rot_z * M_PI / 180.0;
        const Pose cMo = pose_from_vector(d).inverse() * desired;
        out.push_back({idx++, di, gx, gy, rx, ry, vector_from_pose(cMo)});
      }
  return out;
}

struct Result {
  int start;
  std::string method;
  bool converged;
  int iterations;
  double error, ssd, t_err, r_err_deg;
  int stopped = -1;  // the iteration the run stopped at when it settled early, -1: ran them all
  // The controller's verdict: the first iteration it would have reported CONVERGED (-1:
  // never), and the largest true pose error over the frames it would have (nan: none).
  int claimed = -1;
  double claim_t_err = NAN, claim_r_err_deg = NAN;
  // frames the controller would have held as FAULT_GOAL_MISMATCH (the estimate at the goal, the
  // view not the taught one); -1 in rows written before the column
  int mismatched = 0;
};

std::string csv_row(const Result& r) {
  char b[320];
  std::snprintf(b, sizeof b, "%d,%s,%d,%d,%.6e,%.6e,%.6e,%.6e,%d,%d,%.6e,%.6e,%d", r.start, r.method.c_str(),
                r.converged ? 1 : 0, r.iterations, r.error, r.ssd, r.t_err, r.r_err_deg, r.stopped, r.claimed,
                r.claim_t_err, r.claim_r_err_deg, r.mismatched);
  return b;
}

// One starts.csv row (csv_row's format) back into a Result; strtod reads the nan and inf
// that printf writes (operator>> does not). Rows written before the `stopped` column: -1; before the claim columns: no claim.
bool parse_row(const std::string& line, Result* r) {
  std::vector<std::string> f;
  std::stringstream ss(line);
  for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
  if (f.size() != 8 && f.size() != 9 && f.size() != 12 && f.size() != 13) return false;
  char* end = nullptr;
  auto num = [&](const std::string& x, double* v) {
    *v = std::strtod(x.c_str(), &end);
    return !x.empty() && *end == '\0';
  };
  double start, conv, its, stopped = -1, claimed = -1;
  if (!num(f[0], &start) || !num(f[2], &conv) || !num(f[3], &its) || !num(f[4], &r->error) || !num(f[5], &r->ssd) ||
      !num(f[6], &r->t_err) || !num(f[7], &r->r_err_deg) || (f.size() >= 9 && !num(f[8], &stopped)))
    return false;
  if (f.size() >= 12 && (!num(f[9], &claimed) || !num(f[10], &r->claim_t_err) || !num(f[11], &r->claim_r_err_deg)))
    return false;
  double mismatched = -1;
  if (f.size() == 13 && !num(f[12], &mismatched)) return false;
  r->mismatched = static_cast<int>(mismatched);
  r->claimed = static_cast<int>(claimed);
  r->start = static_cast<int>(start);
  r->method = f[1];
  r->converged = conv == 1;
  r->iterations = static_cast<int>(its);
  r->stopped = static_cast<int>(stopped);
  return true;
}

// The complete lines of a file: a line a kill cut short (no newline yet) is not one.
std::vector<std::string> complete_lines(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::vector<std::string> out;
  std::size_t start = 0;
  for (std::size_t nl; (nl = text.find('\n', start)) != std::string::npos; start = nl + 1)
    out.push_back(text.substr(start, nl - start));
  return out;
}

// Worker part files of this directory (".part<w>"), from this run or a killed one.
std::vector<std::string> part_files(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().rfind(".part", 0) == 0 && e.is_regular_file()) out.push_back(e.path().string());
  std::sort(out.begin(), out.end());
  return out;
}

// Pose error of the camera against the desired pose: position (m) and rotation (deg).
std::pair<double, double> pose_error(const Pose& cam, const Pose& desired) {
  return {(cam.inverse().t - desired.inverse().t).norm(),
          theta_u_from_rotation(cam.R * desired.R.transpose()).norm() * 180.0 / M_PI};
}

// The convergence verdict from a row's final values, so that a changed criterion re-judges
// stored rows without running them again.
bool judge(const Spec& s, const Result& r) {
  return r.ssd < s.ssd && r.t_err < s.pose_m && r.r_err_deg < s.pose_deg;
}

// The mean square difference of a frame from the desired pose's view in the same condition
// (the servo's faults, the same instant and noise draw): what the SSD criterion compares,
// so that a changed light or a noise draw is not taken for a pose error.
double ssd_to_reference(sim::World& w, const Pose& desired, const cv::Mat& img, long frame, cv::Mat* ref) {
  const Pose cam = w.camera();
  w.set_camera(desired);
  w.render(*ref, frame);
  w.set_camera(cam);
  cv::Mat diff;
  cv::subtract(img, *ref, diff, cv::noArray(), CV_64F);
  return cv::norm(diff, cv::NORM_L2SQR) / diff.total();
}

// lens: the scene's lens undone with the controller's own maps (what phomo-ctl servoes on);
// inactive for a pinhole scene.
Result run_one(const Spec& s, const MethodSpec& m, const ServoModel& model, sim::World& w, Undistorter& lens,
               const Start& st, std::ostream* trace = nullptr, cv::Mat* final_img = nullptr) {
  w.set_faults(s.conditions[st.condition].faults);
  w.set_time(0.0);
  w.set_camera(pose_from_vector(st.cMo));
  ServoData data = make_servo_data(model);
  cv::Mat g, ref;
  Result r{st.index, m.name, false, s.iterations, NAN, NAN, NAN, NAN};
  double best = INFINITY;
  int settled = 0;  // iterations in a row that met every criterion
  ConvergenceJudge claim;  // the controller's CONVERGED, frame by frame
  const Pose des = pose_from_vector(s.desired);
  if (trace)
    *trace << "iteration,mode,status,error,ssd,condition,translation_error_m,rotation_error_deg,vx,vy,vz,wx,wy,wz,e0,e1,"
              "e2,e3,e4,e5,plane_A,plane_B,plane_C,true_A,true_B,true_C,align_residual,align_overlap,align_gain,align_bias,"
              "cells_agreeing,cells_textured,min_zncc,cells_occluded,outliers,align_noise,align_noise_residual\n";
  for (int k = 0; k < s.iterations; ++k) {
    w.set_time(k * s.dt);  // the faults that move (occluder, target) move as in phomo-sim
    w.render(g, k);
    data.dt = s.dt;
    const Plane truth = plane_from_pose(w.camera());
    const StepResult sr = servo_step(model, data, lens(ImageView{g.data, g.cols, g.rows, g.step[0], PixelType::u8}),
                                     m.true_plane ? &truth : nullptr);
    if (trace) {
      const auto [te, re] = pose_error(w.camera(), des);
      char b[512];
      std::snprintf(b, sizeof b, "%d,%s,%s,%.6e,%.6e,%.6e,%.6e,%.6e", k,
                    sr.mode == ServoMode::moments ? "moments" : sr.level ? "luminance_fine" : "luminance",
                    step_status_name(sr.status), sr.error_norm, sr.ssd, sr.condition, te, re);
      *trace << b;
      for (int i = 0; i < 6; ++i) *trace << "," << sr.twist[i];
      for (int i = 0; i < 6; ++i) *trace << "," << sr.e[i];
      *trace << "," << sr.plane_estimate.A << "," << sr.plane_estimate.B << "," << sr.plane_estimate.C << "," << truth.A
             << "," << truth.B << "," << truth.C << "," << sr.alignment.residual << "," << sr.alignment.overlap << ","
             << sr.alignment.photo[0] << "," << 255.0 * sr.alignment.photo[3] << "," << sr.alignment.cells_agreeing << ","
             << sr.alignment.cells_textured << "," << sr.alignment.min_zncc << "," << sr.alignment.cells_occluded << ","
             << sr.alignment.outliers << "," << sr.alignment.noise << "," << sr.alignment.noise_residual << "\n";
    }
    // the controller's verdict on this frame (a frame that is not a servo step breaks the
    // run), and the truth whenever it would report CONVERGED
    const bool stepped = sr.status == StepStatus::ok || sr.status == StepStatus::fallback_desired ||
                         sr.status == StepStatus::damped;
    if (!stepped) claim.reset();
    if (stepped && claim.update(m.ctl, model, sr)) {
      const auto [te, re] = pose_error(w.camera(), des);
      if (r.claimed < 0) {
        r.claimed = k;
        r.claim_t_err = te;
        r.claim_r_err_deg = re;
      }
      r.claim_t_err = std::max(r.claim_t_err, te);
      r.claim_r_err_deg = std::max(r.claim_r_err_deg, re);
    }
    // as the controller does: a frame in which the taught image is not found holds the
    // camera (zero twist) and the next frame searches afresh
    if (sr.status == StepStatus::not_aligned) {
      w.move_camera(Vector6d::Zero(), s.dt);
      continue;
    }
    // and one at the goal by the estimate whose view does not match the taught one holds it too
    if (stepped && step_goal_mismatch(m.ctl, model, sr)) {
      ++r.mismatched;
      w.move_camera(Vector6d::Zero(), s.dt);
      continue;
    }
    if (!std::isfinite(sr.error_norm) || sr.status == StepStatus::non_finite) break;
    best = std::min(best, sr.error_norm);
    if (sr.error_norm < s.error || (sr.mode == ServoMode::luminance && sr.ssd >= 0 && sr.ssd < 1e-3)) {
      r.iterations = k;
      break;
    }
    if (s.settle > 0) {  // the pose first (free), the SSD of this frame only when it passes
      const auto [te, re] = pose_error(w.camera(), des);
      bool met = te < s.pose_m && re < s.pose_deg && sr.twist.head<3>().norm() < s.settle_speed &&
                 sr.twist.tail<3>().norm() < s.settle_speed;
      if (met) met = ssd_to_reference(w, des, g, k, &ref) < s.ssd;
      settled = met ? settled + 1 : 0;
      if (settled >= s.settle) {
        r.iterations = k + 1 - settled;  // the first iteration of the settled run
        r.stopped = k;
        break;
      }
    }
    w.move_camera(sr.twist, s.dt);
  }
  w.render(g, s.iterations);
  r.ssd = ssd_to_reference(w, des, g, s.iterations, &ref);
  r.error = best;
  std::tie(r.t_err, r.r_err_deg) = pose_error(w.camera(), des);
  r.converged = judge(s, r);
  if (final_img) g.copyTo(*final_img);
  return r;
}

// What every worker holds: the one world, the desired image, a model per method.
struct Bench {
  sim::World world;
  Undistorter lens;  // the scene's lens (camera.distortion) undone, as phomo-ctl does
  cv::Mat desired_img;
  std::vector<ServoModel> models;
  explicit Bench(const Spec& spec)
      : world(spec.scene), lens(Calibration{world.intrinsics(), spec.scene.distortion}) {
    // taught in the teach condition (clean unless the spec says), servoed in the scene's
    world.set_faults(spec.teach_faults);
    world.set_camera(pose_from_vector(spec.desired));
    world.render(desired_img);
    world.set_faults(spec.scene.faults);
    const ImageView view = lens(ImageView{desired_img.data, desired_img.cols, desired_img.rows, desired_img.step[0], PixelType::u8});
    for (const MethodSpec& m : spec.methods) {
      ServoConfig c = m.servo;
      if (c.weight.kind != WeightKind::none && c.weight.a == 0.0)  // a configured a > 0 is kept
        c.weight.a = weight_a_for_border(c.weight.kind, c.weight.K, m.border, world.intrinsics().r_border());
      models.push_back(make_servo_model(world.intrinsics(), c, view));
      // the taught view's self-match: the controller's rule that an ambiguous goal is never claimed
      if (uses_alignment(c.method)) mark_self_match(models.back().homography, view);
    }
  }
};

// The grid position of every start, for the maps `phomo-plot study DIR` draws.
void write_grid(const std::vector<Start>& st, const std::string& dir) {
  std::ostringstream o;
  o << "start,depth_index,gx,gy,rx_deg,ry_deg,condition\n";
  for (const Start& a : st)
    o << a.index << "," << a.depth_i << "," << a.gx << "," << a.gy << "," << a.rx_deg << "," << a.ry_deg << ","
      << a.condition << "\n";
  write_text_atomically(dir + "/grid.csv", o.str());
}

}  // namespace

int main(int argc, char** argv) {
  return cli::run("phomo-study", kUsage, [&]() {
    cli::Parser p("phomo-study", kUsage,
                  "Convergence studies over grids of starting poses (docs/results.md): every method of the spec from\n"
                  "every start, in worker processes; DIR/starts.csv (one row per start and method) and\n"
                  "DIR/summary.json (per method rate, converged, total). Resumable: rows already in DIR are kept.");
    std::string spec_path, out;
    int jobs = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    int limit = -1, trace = -1;
    std::string only;
    p.option("--spec", spec_path, "the study (YAML: scene, starts, methods)")->type_name("FILE")->required();
    p.option("--out", out, "the result directory")->type_name("DIR")->required();
    p.option("--jobs", jobs, "worker processes (default: the number of cores)");
    p.custom("--limit", "K", "the first K starts only, in each condition (default: all)", [&](const std::string& f, const std::string& v) {
      limit = cli::to_int(f, v);
      if (limit < 1) throw cli::UsageError("--limit must be >= 1 (the first K starts)");
    });
    p.option("--methods", only, "run only these methods of the spec (comma-separated names); DIR keeps the others' rows")
        ->type_name("A,B");
    std::string only_conditions;
    p.option("--conditions", only_conditions,
             "run only the starts of these conditions of the spec (comma-separated names); DIR keeps the others' rows")
        ->type_name("A,B");
    p.custom("--trace", "START",
             "run every method from that start only and write DIR/trace_START_<method>.csv (per iteration: mode,\n"
             "status, feature error, SSD, condition, pose error, twist, feature error vector) and the start,\n"
             "desired and final images",
             [&](const std::string& f, const std::string& v) {
               trace = cli::to_int(f, v);
               if (trace < 0) throw cli::UsageError("--trace takes a start index (0, 1, ...)");
             });
    int shard_k = -1, shard_n = 0;
    p.custom("--shard", "K/N",
             "run slice K of N (K from 0) into DIR/shard-K-of-N: the starts at positions K, K + N, ... of the\n"
             "study's list (after --conditions and --limit). Slices run anywhere DIR is shared (phomo-shards runs\n"
             "them on Ray); --merge, or any later run on DIR, takes their rows",
             [&](const std::string& f, const std::string& v) {
               const std::size_t slash = v.find('/');
               if (slash == std::string::npos) throw cli::UsageError(f + " takes K/N (slice K of N, K from 0), not " + v);
               shard_k = cli::to_int(f, v.substr(0, slash));
               shard_n = cli::to_int(f, v.substr(slash + 1));
               if (shard_n < 1 || shard_k < 0 || shard_k >= shard_n)
                 throw cli::UsageError(f + ": K/N needs N >= 1 and 0 <= K < N (got " + v + ")");
             });
    bool merge = false;
    p.flag("--merge", merge,
           "run nothing: take the rows of DIR's finished slices (DIR/shard-K-of-N) into DIR/starts.csv and write\n"
           "the summary; exit 1, no summary, when a run of the study is in no slice (the slices removed once taken)");
    if (!p.parse(argc, argv)) return 0;
    if (spec_path.empty() || out.empty()) throw cli::UsageError("--spec and --out are required");
    if (merge && shard_n > 0) throw cli::UsageError("--merge takes the slices' rows; it runs no slice (--shard)");
    if (merge && trace >= 0) throw cli::UsageError("--merge runs nothing: no --trace");
    Spec spec = load_spec(spec_path);
    const std::vector<MethodSpec> every_method = spec.methods;  // the directory keeps them all
    if (!only.empty()) {
      std::vector<MethodSpec> kept;
      std::stringstream ss(only);
      for (std::string name; std::getline(ss, name, ',');) {
        const auto it = std::find_if(spec.methods.begin(), spec.methods.end(), [&](const MethodSpec& m) { return m.name == name; });
        if (it == spec.methods.end()) throw cli::UsageError("--methods: " + spec_path + " has no method " + name);
        kept.push_back(*it);
      }
      spec.methods = kept;
    }
    std::vector<Start> all = starts(spec);
    if (!only_conditions.empty()) {
      std::set<int> keep;
      std::stringstream ss(only_conditions);
      for (std::string name; std::getline(ss, name, ',');) {
        const auto it = std::find_if(spec.conditions.begin(), spec.conditions.end(),
                                     [&](const Spec::Condition& c) { return c.name == name; });
        if (it == spec.conditions.end()) throw cli::UsageError("--conditions: " + spec_path + " has no condition " + name);
        keep.insert(static_cast<int>(it - spec.conditions.begin()));
      }
      std::vector<Start> kept;
      for (const Start& st : all)
        if (keep.count(st.condition)) kept.push_back(st);
      all = kept;
    }
    if (limit > 0) {  // the first K starts of each condition
      std::map<int, int> taken;  // condition -> starts kept
      std::vector<Start> kept;
      for (const Start& st : all)
        if (taken[st.condition]++ < limit) kept.push_back(st);
      all = kept;
    }
    // a slice: every n-th start of the list, into a study directory of its own inside DIR (rows
    // depend on nothing but the start and the method: a slice's are the whole study's)
    const std::string study_dir = out;
    if (shard_n > 0) {
      std::vector<Start> kept;
      for (std::size_t i = static_cast<std::size_t>(shard_k); i < all.size(); i += static_cast<std::size_t>(shard_n))
        kept.push_back(all[i]);
      all = kept;
      out = study_dir + "/shard-" + std::to_string(shard_k) + "-of-" + std::to_string(shard_n);
      if (all.empty()) std::fprintf(stderr, "phomo-study: slice %d of %d holds no start\n", shard_k, shard_n);
    }
    fs::create_directories(out);
    if (trace >= 0) {
      const auto at = std::find_if(all.begin(), all.end(), [&](const Start& st) { return st.index == trace; });
      if (at == all.end()) throw cli::UsageError("--trace: the spec has starts 0.." + std::to_string(all.back().index));
      trace = static_cast<int>(at - all.begin());
      Bench b(spec);
      const std::string stem = out + "/trace_" + std::to_string(all[trace].index);
      b.world.set_faults(spec.conditions[all[trace].condition].faults);
      cv::Mat img;
      b.world.set_camera(pose_from_vector(all[trace].cMo));
      b.world.render(img);
      cv::imwrite(stem + "_start.png", img);
      cv::imwrite(stem + "_desired.png", b.desired_img);
      for (std::size_t mi = 0; mi < spec.methods.size(); ++mi) {
        const std::string path = stem + "_" + spec.methods[mi].name + ".csv";
        Result r;
        write_atomically(path, [&](const std::string& tmp) {
          std::ofstream t(tmp);
          r = run_one(spec, spec.methods[mi], b.models[mi], b.world, b.lens, all[trace], &t, &img);
          return static_cast<bool>(t.flush());
        });
        cv::imwrite(stem + "_" + spec.methods[mi].name + "_final.png", img);
        std::printf("%s: %s, %d iterations, final SSD %.3g, pose error %.3g m %.3g deg -> %s\n", spec.methods[mi].name.c_str(),
                    r.converged ? "converged" : "not converged", r.iterations, r.ssd, r.t_err, r.r_err_deg, path.c_str());
      }
      return 0;
    }
    // One study at a time in a directory: a second one would interleave its rows.
    const int lock_fd = ::open((out + "/.lock").c_str(), O_CREAT | O_RDWR | O_CLOEXEC, 0644);
    if (lock_fd < 0 || flock(lock_fd, LOCK_EX | LOCK_NB) != 0)
      throw std::runtime_error(out + ": another phomo-study is running on this directory");
    // resumable: rows already in starts.csv, and rows a killed run's workers left in their
    // part files, are not run again (a line cut short by the kill is not a row)
    std::map<std::pair<int, std::string>, Result> done, rerun;
    const std::string csv = out + "/starts.csv";
    auto take = [&](const std::string& line) {
      Result r;
      if (!parse_row(line, &r)) return;
      r.converged = judge(spec, r);
      // a run stopped early under other criteria that fails these would maybe have met
      // them had it gone on: it runs again
      if (r.stopped >= 0 && !r.converged) {
        rerun[{r.start, r.method}] = r;  // kept in the table until a new row replaces it
        return;
      }
      done[{r.start, r.method}] = r;
    };
    {
      const auto lines = complete_lines(csv);
      for (std::size_t i = 1; i < lines.size(); ++i) take(lines[i]);
    }
    std::size_t recovered = 0;
    const std::vector<std::string> old_parts = part_files(out);
    for (const auto& p : old_parts)
      for (const auto& line : complete_lines(p)) {
        const std::size_t before = done.size();
        take(line);
        recovered += done.size() > before;
      }
    // the whole table: every method's rows in start order, written aside and renamed (a
    // kill at any instant leaves the old or the new file), and only then part files go
    auto write_csv = [&](const std::vector<MethodSpec>& methods) {
      const std::string tmp = csv + ".tmp";
      {
        std::ofstream o(tmp);
        o << "start,method,converged,iterations,best_error,final_ssd,final_translation_error_m,final_rotation_error_deg,"
             "stopped,claimed,claim_translation_error_m,claim_rotation_error_deg,goal_mismatch_frames\n";
        std::set<std::pair<int, std::string>> written;
        for (const Start& st : all)
          for (const MethodSpec& m : methods)
            if (const auto it = done.find({st.index, m.name}); it != done.end()) {
              o << csv_row(it->second) << "\n";
              written.insert(it->first);
            }
        for (const auto& [k, r] : done)  // rows of starts or methods this run does not cover: kept
          if (!written.count(k)) o << csv_row(r) << "\n";
        for (const auto& [k, r] : rerun)  // to be run again, not run yet: kept
          if (!done.count(k)) o << csv_row(r) << "\n";
        o.flush();
        if (!o) throw std::runtime_error(tmp + ": write failed");
      }
      fs::rename(tmp, csv);
    };
    // the slices' rows (a study's directory, not a slice's): from their tables and the part files of
    // a killed slice; a slice still running (its lock held) is refused, not read half done
    std::vector<std::string> slices;
    std::vector<int> slice_locks;
    if (shard_n == 0) {
      for (const auto& e : fs::directory_iterator(out))
        if (e.is_directory() && e.path().filename().string().rfind("shard-", 0) == 0) slices.push_back(e.path().string());
      std::sort(slices.begin(), slices.end());
      std::size_t taken = 0;
      for (const std::string& dir : slices) {
        const int fd = ::open((dir + "/.lock").c_str(), O_CREAT | O_RDWR | O_CLOEXEC, 0644);
        if (fd < 0 || flock(fd, LOCK_EX | LOCK_NB) != 0)
          throw std::runtime_error(dir + ": that slice is still running (wait for it, or stop it, then merge)");
        slice_locks.push_back(fd);
        const std::size_t before = done.size();
        const auto lines = complete_lines(dir + "/starts.csv");
        for (std::size_t i = 1; i < lines.size(); ++i) take(lines[i]);
        for (const auto& part : part_files(dir))
          for (const auto& line : complete_lines(part)) take(line);
        taken += done.size() - before;
      }
      if (!slices.empty())
        std::fprintf(stderr, "phomo-study: %zu rows taken from %zu slices\n", taken, slices.size());
    }
    if (!old_parts.empty() || !slices.empty()) {
      if (!old_parts.empty())
        std::fprintf(stderr, "phomo-study: %zu rows recovered from %zu part files of an interrupted run\n", recovered,
                     old_parts.size());
      write_csv(every_method);
      for (const auto& p : old_parts) fs::remove(p);
      // the slices' rows are in the table (written aside and renamed): the slices go
      for (const std::string& dir : slices) fs::remove_all(dir);
      for (int fd : slice_locks) ::close(fd);
    }
    std::vector<std::pair<int, int>> todo;  // (position in `all`, method index)
    for (int si = 0; si < static_cast<int>(all.size()); ++si)
      for (int mi = 0; mi < static_cast<int>(spec.methods.size()); ++mi)
        if (!done.count({all[si].index, spec.methods[mi].name})) todo.push_back({si, mi});
    if (merge) {
      if (!todo.empty()) {
        std::fprintf(stderr,
                     "phomo-study: --merge: %zu of %zu runs (start x method) are in no finished slice of %s: not merged\n"
                     "  (run the missing slices, or the same command without --merge to run them here)\n",
                     todo.size(), all.size() * spec.methods.size(), out.c_str());
        return 1;
      }
      jobs = 0;  // nothing to run: the summary below
    }
    std::fprintf(stderr, "phomo-study: %zu starts x %zu methods, %zu to run (%zu done), %d jobs\n", all.size(),
                 spec.methods.size(), todo.size(), done.size(), jobs);
    // one rasterizer thread per worker (llvmpipe): the workers already fill the cores
    if (jobs > 1) setenv("LP_NUM_THREADS", "1", 0);
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<pid_t> kids;
    const pid_t parent = getpid();
    std::signal(SIGINT, on_stop_signal);
    std::signal(SIGTERM, on_stop_signal);
    for (int w = 0; w < jobs; ++w) {
      const pid_t pid = fork();
      if (pid < 0) throw std::runtime_error(std::string("fork: ") + std::strerror(errno));
      if (pid == 0) {
        // a worker dies with its parent, however the parent dies (SIGKILL included)
        prctl(PR_SET_PDEATHSIG, SIGKILL);
        if (getppid() != parent) _exit(1);
        std::signal(SIGINT, SIG_DFL);
        std::signal(SIGTERM, SIG_DFL);
        Bench b(spec);
        std::ofstream part(out + "/.part" + std::to_string(w), std::ios::app);
        for (std::size_t i = w; i < todo.size(); i += jobs) {
          const auto [si, mi] = todo[i];
          const Result r = run_one(spec, spec.methods[mi], b.models[mi], b.world, b.lens, all[si]);
          part << csv_row(r) << "\n" << std::flush;
        }
        _exit(0);
      }
      kids.push_back(pid);
    }
    // progress: count finished rows in the worker files
    for (;;) {
      int status = 0, running = 0;
      for (pid_t k : kids)
        if (waitpid(k, &status, WNOHANG) == 0) ++running;
      if (g_stop_requested) {  // SIGINT/SIGTERM: workers stop, finished rows are merged below
        for (pid_t k : kids) kill(k, SIGKILL);
        for (pid_t k : kids) waitpid(k, nullptr, 0);
        break;
      }
      std::size_t rows = 0;
      for (int w = 0; w < jobs; ++w) rows += complete_lines(out + "/.part" + std::to_string(w)).size();
      const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (isatty(STDERR_FILENO)) std::fprintf(stderr, "\r  %zu/%zu runs, %.0f s", rows, todo.size(), el);
      if (!running) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
    }
    if (isatty(STDERR_FILENO)) std::fprintf(stderr, "\n");
    for (pid_t k : kids) waitpid(k, nullptr, 0);
    if (!todo.empty() && !g_stop_requested) {  // what the runs cost: the workers' CPU, the wall clock
      rusage ru{};
      getrusage(RUSAGE_CHILDREN, &ru);
      const double cpu = static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
                         1e-6 * static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
      const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::fprintf(stderr, "phomo-study: %zu runs in %.1f s, %.1f CPU-s in the workers (%.2f a run)\n", todo.size(), wall,
                   cpu, cpu / static_cast<double>(todo.size()));
    }
    // merge (deterministic order: start, then method order of the spec)
    const std::vector<std::string> parts = part_files(out);
    for (const auto& p : parts)
      for (const auto& line : complete_lines(p)) {
        Result r;
        if (parse_row(line, &r)) done[{r.start, r.method}] = r;
      }
    // --methods ran a subset: the table, the summary and the maps still cover every method
    // of the spec (the rows of the others are kept, never dropped)
    spec.methods = every_method;
    write_csv(spec.methods);
    for (const auto& p : parts) fs::remove(p);
    if (g_stop_requested) {
      std::fprintf(stderr, "phomo-study: stopped: %zu rows kept in %s; run the same command to go on\n", done.size(),
                   csv.c_str());
      return 130;
    }
    nlohmann::ordered_json sum;
    sum["spec"] = spec_path;
    sum["starts"] = all.size();
    sum["grid"] = {{"lateral", spec.lateral}, {"half_extent_m", spec.half_extent}, {"depths_m", spec.depths},
                   {"signs", spec.signs}, {"tilts_deg", spec.tilts}};
    if (spec.signs)
      sum["displacement"] = {{"translation_m", {spec.disp_t[0], spec.disp_t[1], spec.disp_t[2]}},
                             {"rotation_deg", {spec.disp_r_deg[0], spec.disp_r_deg[1], spec.disp_r_deg[2]}},
                             {"in_view", spec.in_view}};
    auto faults_json = [](const sim::FaultSpec& f) {
      return nlohmann::ordered_json{{"gain", f.gain}, {"bias", f.bias}, {"gradient", f.gradient},
                                    {"noise_sigma", f.noise_sigma}, {"occluder_size_m", f.occluder_size}};
    };
    nlohmann::ordered_json conds = nlohmann::ordered_json::array();  // what changed between teach and servo
    for (const auto& k : spec.conditions) conds.push_back({{"name", k.name}, {"faults", faults_json(k.faults)}});
    sum["conditions"] = conds;
    std::vector<bool> ambiguous;  // per method: its goal is ambiguous (Bench below)
    sum["teach_faults"] = faults_json(spec.teach_faults);
    sum["criteria"] = {{"error", spec.error}, {"ssd", spec.ssd}, {"pose_m", spec.pose_m}, {"pose_deg", spec.pose_deg},
                       {"settle", spec.settle}, {"settle_speed", spec.settle_speed}};
    {  // the SSD of a black view, for telling "the camera lost the target" from other failures
      // (the parent renders only after its workers are gone: no GL state crosses a fork)
      const Bench b(spec);
      sum["desired_mean_square"] = cv::norm(b.desired_img, cv::NORM_L2SQR) / b.desired_img.total();
      for (std::size_t mi = 0; mi < spec.methods.size(); ++mi) {
        ambiguous.push_back(b.models[mi].homography.ambiguous);
        if (ambiguous.back())
          std::fprintf(stderr, "phomo-study: %s: the taught view matches itself elsewhere: CONVERGED is never claimed\n",
                       spec.methods[mi].name.c_str());
      }
    }
    for (const MethodSpec& m : spec.methods) {
      const bool ambiguous_goal = ambiguous[static_cast<std::size_t>(&m - spec.methods.data())];
      int ok = 0, n = 0, literal = 0;  // literal: the thesis's test alone (best ||e|| < error, SSD < ssd)
      // runs the controller would have reported CONVERGED, and those it would have while the
      // camera was farther from the goal than the criteria (a false "converged")
      int claimed = 0, mismatch_runs = 0;
      std::vector<std::array<int, 3>> per_cond(spec.conditions.size(), {0, 0, 0});  // converged, total, false claims
      nlohmann::ordered_json false_claims = nlohmann::ordered_json::array();
      std::vector<double> its, te, re, ct;  // iterations and errors of the converged; te of all
      std::vector<int> depth_ok(spec.depths.size(), 0), depth_n(spec.depths.size(), 0);
      std::map<std::pair<double, double>, std::pair<int, int>> tilt;  // (rx, ry) -> (converged, total)
      for (const Start& st : all)
        if (const auto it = done.find({st.index, m.name}); it != done.end()) {
          ++n;
          ++depth_n[st.depth_i];
          auto& tc = tilt[{st.rx_deg, st.ry_deg}];
          ++tc.second;
          ++per_cond[st.condition][1];
          per_cond[st.condition][0] += it->second.converged;
          if (it->second.converged) {
            ++ok;
            ++depth_ok[st.depth_i];
            ++tc.first;
            its.push_back(it->second.iterations);
            ct.push_back(it->second.t_err);
            re.push_back(it->second.r_err_deg);
          }
          te.push_back(it->second.t_err);
          literal += it->second.error < spec.error && it->second.ssd < spec.ssd;
          mismatch_runs += it->second.mismatched > 0;
          if (it->second.claimed >= 0) {
            ++claimed;
            if (!(it->second.claim_t_err < spec.pose_m && it->second.claim_r_err_deg < spec.pose_deg)) {
              ++per_cond[st.condition][2];
              false_claims.push_back({{"start", st.index}, {"translation_error_m", it->second.claim_t_err},
                                      {"rotation_error_deg", it->second.claim_r_err_deg}});
            }
          }
        }
      if (n == 0) continue;  // a method of the spec not run yet in this directory
      for (auto* v : {&its, &te, &re, &ct}) std::sort(v->begin(), v->end());
      nlohmann::ordered_json per_tilt = nlohmann::ordered_json::array();
      for (const auto& [k, v] : tilt)
        per_tilt.push_back({{"rx_deg", k.first}, {"ry_deg", k.second}, {"converged", v.first}, {"total", v.second}});
      nlohmann::ordered_json per_depth = nlohmann::ordered_json::array();
      for (std::size_t di = 0; di < spec.depths.size(); ++di)
        per_depth.push_back({{"depth_m", spec.depths[di]},
                             {"rate", depth_n[di] ? static_cast<double>(depth_ok[di]) / depth_n[di] : 0.0},
                             {"converged", depth_ok[di]},
                             {"total", depth_n[di]}});
      nlohmann::ordered_json per_condition = nlohmann::ordered_json::array();
      for (std::size_t c = 0; c < spec.conditions.size(); ++c)
        per_condition.push_back({{"condition", spec.conditions[c].name},
                                 {"rate", per_cond[c][1] ? static_cast<double>(per_cond[c][0]) / per_cond[c][1] : 0.0},
                                 {"converged", per_cond[c][0]},
                                 {"total", per_cond[c][1]},
                                 {"false_converged", per_cond[c][2]}});
      std::array<int, 6> task_cols;
      sum["methods"][m.name] = {{"kind", method_name(m.servo.method)},
                                // what the kind uses: the alignment's kinds weigh no moment (patch: its own
                                // six features, homography: the pose), luminance has no L-hat
                                {"weight", m.servo.method == Method::luminance || uses_alignment(m.servo.method)
                                               ? "-"
                                               : weight_name(m.servo.weight.kind)},
                                {"dof", task_columns(m.servo, &task_cols)},
                                // the entries of the law's error (status_t.nfeatures): homography's pose, 6
                                {"features", m.servo.method == Method::homography ? 6
                                             : m.servo.method == Method::patch   ? task_columns(m.servo, &task_cols)
                                                                                 : m.servo.features.size()},
                                {"border", m.servo.weight.kind == WeightKind::none || uses_alignment(m.servo.method) ? 0.0 : m.border},
                                {"lhat", m.servo.method == Method::luminance || m.servo.method == Method::homography
                                             ? "-"
                                             : lhat_mode_name(m.servo.control.lhat)},
                                {"rate", n ? static_cast<double>(ok) / n : 0.0},
                                {"converged", ok},
                                {"total", n},
                                {"median_iterations", its.empty() ? -1.0 : its[its.size() / 2]},
                                {"per_depth", per_depth},
                                {"per_tilt", per_tilt},
                                {"per_condition", per_condition},
                                {"thesis_test_passed", literal},
                                {"claimed_converged", claimed},
                                // the taught view matches itself elsewhere (homography_self_match): none claimed
                                {"ambiguous_goal", ambiguous_goal},
                                {"false_converged", false_claims.size()},
                                {"false_converged_runs", false_claims},
                                {"goal_mismatch_runs", mismatch_runs},
                                {"final_translation_error_m", {{"median", te.empty() ? NAN : te[te.size() / 2]},
                                                               {"max", te.empty() ? NAN : te.back()}}},
                                {"converged_translation_error_m", {{"median", ct.empty() ? NAN : ct[ct.size() / 2]},
                                                                   {"max", ct.empty() ? NAN : ct.back()}}},
                                {"converged_rotation_error_deg", {{"median", re.empty() ? NAN : re[re.size() / 2]},
                                                                  {"max", re.empty() ? NAN : re.back()}}}};
    }
    write_text_atomically(out + "/summary.json", sum.dump(2) + "\n");
    write_grid(all, out);
    std::printf("%s\n", sum.dump(2).c_str());
    return 0;
  });
}
