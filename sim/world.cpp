#include "world.hpp"

#include <GL/osmesa.h>

#include <cmath>
#include <cstring>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "textures.hpp"

namespace phomo::sim {

std::string scene_mjcf(const Scene& s, int tw, int th) {
  (void)tw;
  (void)th;
  std::ostringstream x;
  x.precision(17);
  x << "<mujoco model=\"phomo\">\n"
    << "  <statistic extent=\"2\" center=\"0 0 0\"/>\n"
    << "  <visual>\n"
    << "    <headlight active=\"0\" ambient=\"0 0 0\" diffuse=\"0 0 0\" specular=\"0 0 0\"/>\n"
    << "    <quality offsamples=\"" << s.multisamples << "\" shadowsize=\"" << (s.shadows ? 4096 : 0) << "\"/>\n"
    << "    <global offwidth=\"" << s.width << "\" offheight=\"" << s.height << "\" fovy=\"" << s.fovy << "\"/>\n"
    << "    <map znear=\"0.005\" zfar=\"50\"/>\n"
    << "  </visual>\n"
    << "  <asset>\n"
    << "    <texture name=\"target\" type=\"2d\" file=\"target.png\"/>\n"
    << "    <material name=\"target\" texture=\"target\" emission=\"1\" specular=\"0\" shininess=\"0\" reflectance=\""
    << (s.reflections ? 0.2 : 0.0) << "\" rgba=\"1 1 1 1\"/>\n"
    << "    <material name=\"floor\" emission=\"0\" specular=\"0\" shininess=\"0\" reflectance=\"0\" rgba=\"0 0 0 1\"/>\n"
    << "  </asset>\n"
    << "  <worldbody>\n"
    << "    <geom name=\"target\" type=\"plane\" size=\"" << s.target.width / 2 << " " << s.target.height / 2
    << " 0.01\" material=\"target\" contype=\"0\" conaffinity=\"0\"/>\n";
  if (s.target.black_surround)
    x << "    <geom name=\"floor\" type=\"plane\" pos=\"0 0 -0.005\" size=\"50 50 0.1\" material=\"floor\" contype=\"0\" "
         "conaffinity=\"0\"/>\n";
  x << "    <body name=\"camera\" mocap=\"true\" pos=\"0 0 1\">\n"
    << "      <camera name=\"eye\" fovy=\"" << s.fovy << "\" pos=\"0 0 0\"/>\n"
    << "    </body>\n"
    << "  </worldbody>\n"
    << "</mujoco>\n";
  return x.str();
}

struct World::Gl {
  OSMesaContext ctx = nullptr;
  std::vector<unsigned char> buffer;
  mjvScene scn;
  mjvCamera cam;
  mjvOption opt;
  mjrContext con;
  bool scene_made = false, context_made = false;
};

namespace {
const Eigen::Matrix3d kFlip = Eigen::Vector3d(1, -1, -1).asDiagonal();  // R_wo and R_mc
}

World::World(const Scene& scene) : scene_(scene), gl_(std::make_unique<Gl>()) {
  intrinsics_ = intrinsics_from_fovy(scene.width, scene.height, scene.fovy);
  // Target texture into a VFS so nothing is written to disk.
  const cv::Mat tex = target_texture(scene.target);
  std::vector<unsigned char> png;
  cv::imencode(".png", tex, png);
  const std::string xml = scene_mjcf(scene, tex.cols, tex.rows);
  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
  auto add = [&](const char* name, const void* data, std::size_t size) {
    if (mj_makeEmptyFileVFS(vfs.get(), name, static_cast<int>(size)) != 0)
      throw std::runtime_error("MuJoCo VFS: cannot add " + std::string(name));
    const int i = mj_findFileVFS(vfs.get(), name);
    std::memcpy(vfs->filedata[i], data, size);
  };
  add("scene.xml", xml.data(), xml.size());
  add("target.png", png.data(), png.size());
  char err[1024] = "";
  m_ = mj_loadXML("scene.xml", vfs.get(), err, sizeof err);
  mj_deleteVFS(vfs.get());
  if (!m_) throw std::runtime_error(scene.source + ": MuJoCo could not load the scene: " + err);
  d_ = mj_makeData(m_);
  cam_id_ = mj_name2id(m_, mjOBJ_CAMERA, "eye");
  mocap_ = m_->body_mocapid[mj_name2id(m_, mjOBJ_BODY, "camera")];

  Gl& g = *gl_;
  g.ctx = OSMesaCreateContextExt(OSMESA_RGBA, 24, 8, 8, nullptr);
  if (!g.ctx) throw std::runtime_error("OSMesa: cannot create a context");
  g.buffer.resize(static_cast<std::size_t>(scene.width) * scene.height * 4);
  if (!OSMesaMakeCurrent(g.ctx, g.buffer.data(), GL_UNSIGNED_BYTE, scene.width, scene.height))
    throw std::runtime_error("OSMesa: cannot make the context current");
  mjv_defaultScene(&g.scn);
  mjv_defaultCamera(&g.cam);
  mjv_defaultOption(&g.opt);
  mjr_defaultContext(&g.con);
  mjv_makeScene(m_, &g.scn, 100);
  g.scene_made = true;
  mjr_makeContext(m_, &g.con, mjFONTSCALE_100);
  g.context_made = true;
  mjr_setBuffer(mjFB_OFFSCREEN, &g.con);
  if (g.con.currentBuffer != mjFB_OFFSCREEN) throw std::runtime_error("MuJoCo: offscreen buffer unavailable");
  g.cam.type = mjCAMERA_FIXED;
  g.cam.fixedcamid = cam_id_;
  g.scn.flags[mjRND_SHADOW] = scene.shadows;
  g.scn.flags[mjRND_REFLECTION] = scene.reflections;
  g.scn.flags[mjRND_SKYBOX] = 0;
  rgb_.create(scene.height, scene.width, CV_8UC3);
  Vector6d p;
  for (int i = 0; i < 6; ++i) p[i] = scene.start[i];
  set_camera(pose_from_vector(p));
}

World::~World() {
  if (gl_) {
    if (gl_->context_made) mjr_freeContext(&gl_->con);
    if (gl_->scene_made) mjv_freeScene(&gl_->scn);
    if (gl_->ctx) OSMesaDestroyContext(gl_->ctx);
  }
  if (d_) mj_deleteData(d_);
  if (m_) mj_deleteModel(m_);
}

void World::set_camera(const Pose& cMo) {
  cMo_ = cMo;
  const Pose wMo{kFlip, Eigen::Vector3d::Zero()};
  const Pose wMc = wMo * cMo.inverse();
  const Eigen::Matrix3d Rwm = wMc.R * kFlip;  // vision -> MuJoCo camera axes
  double mat[9], quat[4];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) mat[3 * r + c] = Rwm(r, c);
  mju_mat2Quat(quat, mat);
  for (int i = 0; i < 3; ++i) d_->mocap_pos[3 * mocap_ + i] = wMc.t[i];
  for (int i = 0; i < 4; ++i) d_->mocap_quat[4 * mocap_ + i] = quat[i];
  mj_kinematics(m_, d_);
  mj_camlight(m_, d_);
}

void World::render(cv::Mat& gray, long frame) {
  Gl& g = *gl_;
  OSMesaMakeCurrent(g.ctx, g.buffer.data(), GL_UNSIGNED_BYTE, scene_.width, scene_.height);
  mjv_updateScene(m_, d_, &g.opt, nullptr, &g.cam, mjCAT_ALL, &g.scn);
  const mjrRect vp{0, 0, scene_.width, scene_.height};
  mjr_render(vp, &g.scn, &g.con);
  mjr_readPixels(rgb_.data, nullptr, vp, &g.con);
  gray.create(scene_.height, scene_.width, CV_8U);
  // glReadPixels rows are bottom-up: flip while converting (R = G = B for a gray target).
  for (int v = 0; v < scene_.height; ++v) {
    const unsigned char* src = rgb_.ptr<unsigned char>(scene_.height - 1 - v);
    unsigned char* dst = gray.ptr<unsigned char>(v);
    for (int u = 0; u < scene_.width; ++u)
      dst[u] = static_cast<unsigned char>((299 * src[3 * u] + 587 * src[3 * u + 1] + 114 * src[3 * u + 2] + 500) / 1000);
  }
  const FaultSpec& f = scene_.faults;
  if (f.gain != 1.0 || f.bias != 0.0 || f.noise_sigma > 0.0) {
    std::mt19937 rng(f.seed * 1000003u + static_cast<unsigned>(frame));
    std::normal_distribution<double> n(0.0, f.noise_sigma > 0 ? f.noise_sigma : 1.0);
    for (int v = 0; v < gray.rows; ++v) {
      unsigned char* p = gray.ptr<unsigned char>(v);
      for (int u = 0; u < gray.cols; ++u) {
        double val = f.gain * p[u] + f.bias + (f.noise_sigma > 0 ? n(rng) : 0.0);
        p[u] = static_cast<unsigned char>(std::lround(std::fmin(255.0, std::fmax(0.0, val))));
      }
    }
  }
}

}  // namespace phomo::sim
