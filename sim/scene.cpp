#include "scene.hpp"
#include "textures.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

namespace phomo::sim {

namespace {

const char* kDefault = R"(# phomo default scene: a free-flying camera above a dense texture that overflows the
# view; a six-DOF task in which parts of the scene enter and leave the view.
camera:
  width: 640
  height: 480
  fovy: 45
target:
  generator: texture
  seed: 1
  width: 3.0
  height: 2.25
  pixels: 2048
  black_surround: true
plant:
  type: free
  dt: 0.04
  max_linear_speed: 1.0
  max_angular_speed: 2.0
poses:
  desired: [0.0, 0.0, 1.2, 0.0, 0.0, 0.1745]
  start: [0.05, -0.12, 1.3, 0.0873, -0.0873, 0.5236]
render:
  shadows: false
  reflections: false
  multisamples: 0
faults:
  noise_sigma: 0
  gain: 1
  bias: 0
  gradient: 0
  seed: 7
  drop_every: 0
  latency_ms: 0
)";

struct Ctx {
  std::string source;
  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw std::runtime_error(source + ": " + key + ": " + what);
  }
  void only(const YAML::Node& n, const std::string& where, const std::set<std::string>& keys) const {
    if (!n.IsMap()) fail(where, "must be a mapping");
    for (const auto& kv : n) {
      const std::string k = kv.first.as<std::string>();
      if (!keys.count(k)) {
        std::string list;
        for (const auto& s : keys) list += (list.empty() ? "" : ", ") + s;
        fail(where.empty() ? k : where + "." + k, "unknown key (expected one of: " + list + ")");
      }
    }
  }
  template <typename T>
  void get(const YAML::Node& n, const std::string& where, const char* key, T* out) const {
    const YAML::Node v = n[key];
    if (!v) return;
    try {
      *out = v.as<T>();
    } catch (const YAML::Exception&) {
      fail(where + "." + key, "wrong type");
    }
  }
  void pose(const YAML::Node& n, const std::string& where, const char* key, std::array<double, 6>* out) const {
    const YAML::Node v = n[key];
    if (!v) return;
    if (!v.IsSequence() || v.size() != 6) fail(where + "." + key, "must be [tx, ty, tz, rx, ry, rz] (m, rad)");
    for (int i = 0; i < 6; ++i) {
      try {
        (*out)[i] = v[i].as<double>();
      } catch (const YAML::Exception&) {
        fail(where + "." + key, "must hold numbers");
      }
    }
  }
  void range(bool ok, const std::string& key, const std::string& what) const {
    if (!ok) fail(key, what);
  }
};

}  // namespace

const char* default_scene_yaml() { return kDefault; }

Scene parse_scene(const std::string& text, const std::string& source, const std::string& base_dir) {
  const Ctx c{source};
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(source + ": not valid YAML: " + e.what());
  }
  // Every key a file leaves out keeps the embedded default scene's value.
  Scene s = source == "<default>" ? Scene{} : parse_scene(kDefault, "<default>", "");
  s.source = source;
  if (root.IsNull()) return s;
  c.only(root, "", {"camera", "target", "plant", "poses", "render", "faults"});
  if (const YAML::Node n = root["camera"]) {
    c.only(n, "camera", {"width", "height", "fovy", "distortion"});
    c.get(n, "camera", "width", &s.width);
    c.get(n, "camera", "height", &s.height);
    c.get(n, "camera", "fovy", &s.fovy);
    if (const YAML::Node d = n["distortion"]) {
      c.get(n, "camera", "distortion", &s.distortion);
      const std::size_t k = s.distortion.size();
      c.range(k == 0 || k == 4 || k == 5 || k == 8, "camera.distortion",
              "must be [k1, k2, p1, p2] with k3 (5) or k3..k6 (8) optional: OpenCV's coefficients");
      for (double x : s.distortion) c.range(std::isfinite(x) && std::fabs(x) < 10, "camera.distortion", "must be finite, |k| < 10");
    }
    c.range(s.width >= 16 && s.width <= 4096, "camera.width", "must be in [16, 4096]");
    c.range(s.height >= 16 && s.height <= 4096, "camera.height", "must be in [16, 4096]");
    c.range(s.fovy > 1 && s.fovy < 170, "camera.fovy", "must be in (1, 170) degrees");
  }
  if (const YAML::Node n = root["target"]) {
    c.only(n, "target", {"image", "generator", "seed", "width", "height", "pixels", "black_surround"});
    c.get(n, "target", "image", &s.target.image);
    c.get(n, "target", "generator", &s.target.generator);
    c.get(n, "target", "seed", &s.target.seed);
    c.get(n, "target", "width", &s.target.width);
    c.get(n, "target", "height", &s.target.height);
    c.get(n, "target", "pixels", &s.target.pixels);
    c.get(n, "target", "black_surround", &s.target.black_surround);
    if (!s.target.image.empty() && std::filesystem::path(s.target.image).is_relative() && !base_dir.empty())
      s.target.image = (std::filesystem::path(base_dir) / s.target.image).string();
    if (!s.target.image.empty() && !std::ifstream(s.target.image).good())
      c.fail("target.image", "cannot read " + s.target.image);
    const std::set<std::string> generators{"texture", "blocks", "marks"};
    c.range(generators.count(s.target.generator) > 0 || is_natural_texture(s.target.generator), "target.generator",
            "must be texture, blocks, marks (generated) or gravel, grass, brick, astronaut, coffee, rocket (natural "
            "photographs)");
    c.range(s.target.width > 0 && s.target.height > 0, "target.width/height", "must be positive (metres)");
    c.range(s.target.pixels >= 64 && s.target.pixels <= 8192, "target.pixels", "must be in [64, 8192]");
  }
  if (const YAML::Node n = root["plant"]) {
    c.only(n, "plant", {"type", "dt", "hand_eye", "physics_dt", "kv", "dls_damping", "max_joint_speed",
                        "max_linear_speed", "max_angular_speed", "command"});
    c.get(n, "plant", "command", &s.command);
    c.range(s.command == "camera" || s.command == "flange", "plant.command", "must be camera or flange");
    c.get(n, "plant", "type", &s.plant);
    c.get(n, "plant", "dt", &s.dt);
    c.pose(n, "plant", "hand_eye", &s.hand_eye);
    c.get(n, "plant", "physics_dt", &s.physics_dt);
    c.get(n, "plant", "kv", &s.kv);
    c.get(n, "plant", "dls_damping", &s.dls_damping);
    c.get(n, "plant", "max_joint_speed", &s.max_joint_speed);
    c.get(n, "plant", "max_linear_speed", &s.max_linear_speed);
    c.get(n, "plant", "max_angular_speed", &s.max_angular_speed);
    c.range(s.plant == "free" || s.plant == "arm", "plant.type", "must be free or arm");
    c.range(s.dt > 0 && s.dt <= 1, "plant.dt", "must be in (0, 1] s");
    c.range(s.physics_dt > 0 && s.physics_dt <= s.dt, "plant.physics_dt", "must be in (0, dt]");
    c.range(s.kv > 0, "plant.kv", "must be positive");
    c.range(s.dls_damping >= 0, "plant.dls_damping", "must be >= 0");
    c.range(s.max_joint_speed > 0 && std::isfinite(s.max_joint_speed), "plant.max_joint_speed", "must be positive (rad/s)");
    c.range(s.max_linear_speed > 0 && s.max_linear_speed <= 10, "plant.max_linear_speed", "must be in (0, 10] m/s");
    c.range(s.max_angular_speed > 0 && s.max_angular_speed <= 10, "plant.max_angular_speed", "must be in (0, 10] rad/s");
  }
  if (const YAML::Node n = root["poses"]) {
    c.only(n, "poses", {"start", "desired"});
    c.pose(n, "poses", "start", &s.start);
    c.pose(n, "poses", "desired", &s.desired);
  }
  if (const YAML::Node n = root["render"]) {
    c.only(n, "render", {"shadows", "reflections", "multisamples"});
    c.get(n, "render", "shadows", &s.shadows);
    c.get(n, "render", "reflections", &s.reflections);
    c.get(n, "render", "multisamples", &s.multisamples);
    c.range(s.multisamples >= 0 && s.multisamples <= 16, "render.multisamples", "must be in [0, 16]");
  }
  if (const YAML::Node n = root["faults"]) {
    c.only(n, "faults", {"noise_sigma", "gain", "bias", "gradient", "seed", "drop_every", "latency_ms", "occluder", "moving_target"});
    if (const YAML::Node o = n["occluder"]) {
      c.only(o, "faults.occluder", {"size", "speed", "start", "gray", "x0"});
      c.get(o, "faults.occluder", "size", &s.faults.occluder_size);
      c.get(o, "faults.occluder", "speed", &s.faults.occluder_speed);
      c.get(o, "faults.occluder", "start", &s.faults.occluder_start);
      c.get(o, "faults.occluder", "gray", &s.faults.occluder_gray);
      c.get(o, "faults.occluder", "x0", &s.faults.occluder_x0);
      c.range(s.faults.occluder_size >= 0, "faults.occluder.size", "must be >= 0 (m)");
      c.range(s.faults.occluder_gray >= 0 && s.faults.occluder_gray <= 1, "faults.occluder.gray", "must be in [0, 1]");
    }
    if (const YAML::Node mt = n["moving_target"]) {
      c.only(mt, "faults.moving_target", {"velocity", "start"});
      if (const YAML::Node v = mt["velocity"]) {
        if (!v.IsSequence() || v.size() != 3) c.fail("faults.moving_target.velocity", "must be [vx, vy, wz] (m/s, rad/s)");
        for (int i = 0; i < 3; ++i) s.faults.target_velocity[i] = v[i].as<double>();
      }
      c.get(mt, "faults.moving_target", "start", &s.faults.motion_start);
    }
    c.get(n, "faults", "noise_sigma", &s.faults.noise_sigma);
    c.get(n, "faults", "gain", &s.faults.gain);
    c.get(n, "faults", "bias", &s.faults.bias);
    c.get(n, "faults", "gradient", &s.faults.gradient);
    c.range(s.faults.gradient >= -1 && s.faults.gradient <= 1, "faults.gradient", "must be in [-1, 1] (relative gain change at the edges)");
    c.get(n, "faults", "seed", &s.faults.seed);
    c.get(n, "faults", "drop_every", &s.faults.drop_every);
    c.get(n, "faults", "latency_ms", &s.faults.latency_ms);
    c.range(s.faults.noise_sigma >= 0, "faults.noise_sigma", "must be >= 0");
    c.range(s.faults.gain >= 0, "faults.gain", "must be >= 0");
    c.range(s.faults.drop_every >= 0, "faults.drop_every", "must be >= 0");
    c.range(s.faults.latency_ms >= 0 && s.faults.latency_ms <= 1000, "faults.latency_ms", "must be in [0, 1000] ms");
  }
  for (const auto* p : {&s.start, &s.desired})
    for (double v : *p)
      if (!std::isfinite(v)) c.fail("poses", "non-finite value");
  return s;
}

Scene load_scene(const std::string& path) {
  std::ifstream f(path);
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw std::runtime_error(path + ": not a scene file (no such file, or a directory)");
  if (!f.good()) throw std::runtime_error(path + ": cannot read scene file");
  std::stringstream ss;
  ss << f.rdbuf();
  return parse_scene(ss.str(), path, std::filesystem::path(path).parent_path().string());
}

Scene default_scene() { return parse_scene(kDefault, "<default>", ""); }

}  // namespace phomo::sim
