#include "world.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <GL/osmesa.h>

#include <algorithm>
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

namespace {
const Eigen::Matrix3d kFlip = Eigen::Vector3d(1, -1, -1).asDiagonal();  // R_wo and R_mc

std::string quat_of(const Eigen::Matrix3d& R) {
  double mat[9], q[4];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) mat[3 * r + c] = R(r, c);
  mju_mat2Quat(q, mat);
  std::ostringstream o;
  o.precision(17);
  o << q[0] << " " << q[1] << " " << q[2] << " " << q[3];
  return o.str();
}

// A ceiling-mounted six-joint arm (axes z y y y x z: base yaw, shoulder, elbow and wrist
// pitch, wrist tilt, flange roll about the optical axis) hanging above the target,
// the camera on its flange at the hand-eye transform eMc. Shoulder 2.12 m above the
// target and 0.3 m to the side, links 0.6 and 0.55 m: the elbow stays well bent for camera
// heights of about 0.9 to 1.9 m over the middle of the target (no stretched-arm
// singularity in the tasks' workspace). No gravity: the joint-velocity
// actuators stand for a driver that holds the commanded joint speeds.
std::string arm_mjcf(const Scene& s) {
  Vector6d he;
  for (int i = 0; i < 6; ++i) he[i] = s.hand_eye[i];
  const Pose eMc = pose_from_vector(he);
  std::ostringstream x;
  x.precision(17);
  x << "    <body name=\"base\" childclass=\"arm\" pos=\"0.3 0 2.3\" quat=\"0 1 0 0\">\n"
    << "      <geom type=\"cylinder\" size=\"0.07 0.04\"/>\n"
    << "      <body name=\"l1\" pos=\"0 0 0.08\"><joint name=\"j1\" axis=\"0 0 1\" range=\"-3.05 3.05\"/>\n"
    << "        <geom type=\"capsule\" fromto=\"0 0 0 0 0 0.1\" size=\"0.05\"/>\n"
    << "        <body name=\"l2\" pos=\"0 0 0.1\"><joint name=\"j2\" axis=\"0 1 0\" range=\"-2.5 2.5\"/>\n"
    << "          <geom type=\"capsule\" fromto=\"0 0 0 0 0 0.6\" size=\"0.04\"/>\n"
    << "          <body name=\"l3\" pos=\"0 0 0.6\"><joint name=\"j3\" axis=\"0 1 0\" range=\"-2.8 2.8\"/>\n"
    << "            <geom type=\"capsule\" fromto=\"0 0 0 0 0 0.55\" size=\"0.035\"/>\n"
    << "            <body name=\"l4\" pos=\"0 0 0.55\"><joint name=\"j4\" axis=\"0 1 0\" range=\"-3.0 3.0\"/>\n"
    << "              <geom type=\"capsule\" fromto=\"0 0 0 0 0 0.08\" size=\"0.03\"/>\n"
    << "              <body name=\"l5\" pos=\"0 0 0.08\"><joint name=\"j5\" axis=\"1 0 0\" range=\"-2.0 2.0\"/>\n"
    << "                <geom type=\"capsule\" fromto=\"0 0 0 0 0 0.08\" size=\"0.03\"/>\n"
    << "                <body name=\"flange\" pos=\"0 0 0.08\"><joint name=\"j6\" axis=\"0 0 1\" range=\"-3.0 3.0\"/>\n"
    << "                  <geom type=\"cylinder\" size=\"0.03 0.01\"/>\n"
    << "                  <camera name=\"eye\" fovy=\"" << s.fovy << "\" pos=\"" << eMc.t.x() << " " << eMc.t.y() << " "
    << eMc.t.z() << "\" quat=\"" << quat_of(eMc.R * kFlip) << "\"/>\n"
    << "                  <site name=\"eye\" pos=\"" << eMc.t.x() << " " << eMc.t.y() << " " << eMc.t.z() << "\" quat=\""
    << quat_of(eMc.R * kFlip) << "\" size=\"0.005\"/>\n"
    << "                </body>\n              </body>\n            </body>\n          </body>\n        </body>\n"
    << "      </body>\n    </body>\n";
  return x.str();
}
}  // namespace

std::string scene_mjcf(const Scene& s) {
  std::ostringstream x;
  x.precision(17);
  x << "<mujoco model=\"phomo\">\n"
    << "  <compiler angle=\"radian\"/>\n"
    << "  <statistic extent=\"2\" center=\"0 0 0\"/>\n"
    << "  <option timestep=\"" << s.physics_dt << "\" integrator=\"implicit\" gravity=\"0 0 0\"/>\n"
    << "  <default><joint armature=\"0.02\" damping=\"0.1\" limited=\"true\"/><geom contype=\"0\" conaffinity=\"0\"/>\n"
    << "    <default class=\"arm\"><geom group=\"1\" material=\"arm\"/></default></default>\n"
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
    << "    <material name=\"arm\" emission=\"0.4\" specular=\"0\" shininess=\"0\" reflectance=\"0\" rgba=\"0.6 0.6 0.65 1\"/>\n"
    << "    <material name=\"floor\" emission=\"0\" specular=\"0\" shininess=\"0\" reflectance=\"0\" rgba=\"0 0 0 1\"/>\n"
    // a flat texture rather than a material colour: textured emission reproduces the
    // grey exactly, an untextured rgba does not
    << "    <texture name=\"occluder\" type=\"2d\" builtin=\"flat\" width=\"8\" height=\"8\" rgb1=\""
    << s.faults.occluder_gray << " " << s.faults.occluder_gray << " " << s.faults.occluder_gray << "\"/>\n"
    << "    <material name=\"occluder\" texture=\"occluder\" emission=\"1\" specular=\"0\" shininess=\"0\" "
       "reflectance=\"0\" rgba=\"1 1 1 1\"/>\n"
    << "  </asset>\n"
    << "  <worldbody>\n"
    << "    <body name=\"target\" mocap=\"true\">\n"
    // a plane's third size is its rendering grid's spacing: MuJoCo draws one quad per cell.
    // One cell (the spacing is the plane's extent; the floor's below likewise): the texture is
    // mapped in perspective all the same (renders differ by one grey level on 2-5 pixels in
    // 10,000), and a 320 x 240 frame of a 3.5 m target takes 1.1-1.3 ms instead of 5.9-6.2
    // (a grid of 0.01 m: 122,500 quads a frame; docs/sim.md)
    << "      <geom name=\"target\" type=\"plane\" size=\"" << s.target.width / 2 << " " << s.target.height / 2
    << " " << std::max(s.target.width, s.target.height) << "\" material=\"target\" contype=\"0\" conaffinity=\"0\"/>\n"
    << "    </body>\n";
  if (s.faults.occluder_size > 0)
    x << "    <body name=\"occluder\" mocap=\"true\" pos=\"50 0 0\">\n"
      << "      <geom type=\"box\" size=\"" << s.faults.occluder_size / 2 << " " << s.faults.occluder_size / 2
      << " 0.001\" material=\"occluder\" contype=\"0\" conaffinity=\"0\"/>\n"
      << "    </body>\n";
  if (s.target.black_surround)
    x << "    <geom name=\"floor\" type=\"plane\" pos=\"0 0 -0.005\" size=\"50 50 100\" material=\"floor\" contype=\"0\" "
         "conaffinity=\"0\"/>\n";
  if (s.plant == "arm") {
    x << arm_mjcf(s);
  } else {
    x << "    <body name=\"camera\" mocap=\"true\" pos=\"0 0 1\">\n"
      << "      <camera name=\"eye\" fovy=\"" << s.fovy << "\" pos=\"0 0 0\"/>\n"
      << "    </body>\n";
  }
  x << "  </worldbody>\n";
  if (s.plant == "arm") {
    x << "  <actuator>\n";
    for (int i = 1; i <= kArmJoints; ++i) x << "    <velocity name=\"a" << i << "\" joint=\"j" << i << "\" kv=\"" << s.kv << "\"/>\n";
    x << "  </actuator>\n";
  }
  x << "</mujoco>\n";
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

World::World(const Scene& scene) : scene_(scene), gl_(std::make_unique<Gl>()) {
  intrinsics_ = intrinsics_from_fovy(scene.width, scene.height, scene.fovy);
  // Target texture into a VFS so nothing is written to disk.
  const cv::Mat tex = target_texture(scene.target);
  std::vector<unsigned char> png;
  cv::imencode(".png", tex, png);
  const std::string xml = scene_mjcf(scene);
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
  arm_ = scene.plant == "arm";
  if (arm_) {
    driver_ = make_arm_driver(m_, "eye", scene.dls_damping, scene.max_joint_speed);
    const double q0[kArmJoints] = {0.0, 0.4, -0.8, 0.4, 0.0, 0.0};  // elbow bent, flange pointing down
    for (int i = 0; i < kArmJoints; ++i) d_->qpos[driver_.qpos[i]] = q0[i];
    mj_forward(m_, d_);
  } else {
    mocap_ = m_->body_mocapid[mj_name2id(m_, mjOBJ_BODY, "camera")];
  }
  target_mocap_ = m_->body_mocapid[mj_name2id(m_, mjOBJ_BODY, "target")];
  if (scene.faults.occluder_size > 0) occluder_mocap_ = m_->body_mocapid[mj_name2id(m_, mjOBJ_BODY, "occluder")];
  occluder_size_ = scene.faults.occluder_size;  // the geometry's, whatever faults are set later

  Gl& g = *gl_;
  g.ctx = OSMesaCreateContextExt(OSMESA_RGBA, 24, 8, 8, nullptr);
  if (!g.ctx) throw std::runtime_error("OSMesa: cannot create a context");
  g.buffer.resize(static_cast<std::size_t>(scene.width) * scene.height * 4);
  if (!OSMesaMakeCurrent(g.ctx, g.buffer.data(), GL_UNSIGNED_BYTE, scene.width, scene.height))
    throw std::runtime_error("OSMesa: cannot make the context current");
  mjv_defaultScene(&g.scn);
  mjv_defaultCamera(&g.cam);
  mjv_defaultOption(&g.opt);
  for (int i = 0; i < mjNGROUP; ++i) g.opt.sitegroup[i] = 0;  // sites are markers, not scenery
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
  // A lens: each pixel of the sensor sees the pinhole image at its undistorted position
  // (cv::undistortPoints, OpenCV's model inverted iteratively; the controller undistorts
  // with the forward model). Where that falls outside the pinhole render the sensor is
  // black: a barrel lens sees wider than the pinhole frame, whose corners it keeps.
  bool lens = false;
  for (double k : scene.distortion) lens = lens || k != 0.0;
  if (lens) {
    const Intrinsics& k = intrinsics_;
    const cv::Mat K = (cv::Mat_<double>(3, 3) << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
    std::vector<cv::Point2f> px, und;
    px.reserve(static_cast<std::size_t>(scene.width) * scene.height);
    for (int v = 0; v < scene.height; ++v)
      for (int u = 0; u < scene.width; ++u) px.emplace_back(static_cast<float>(u), static_cast<float>(v));
    cv::undistortPoints(px, und, K, scene.distortion, cv::noArray(), K,
                        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 40, 1e-10));
    lens_x_.create(scene.height, scene.width, CV_32F);
    lens_y_.create(scene.height, scene.width, CV_32F);
    for (std::size_t i = 0; i < und.size(); ++i) {
      lens_x_.at<float>(static_cast<int>(i) / scene.width, static_cast<int>(i) % scene.width) = und[i].x;
      lens_y_.at<float>(static_cast<int>(i) / scene.width, static_cast<int>(i) % scene.width) = und[i].y;
    }
  }
  Vector6d p;
  for (int i = 0; i < 6; ++i) p[i] = scene.start[i];
  set_time(0.0);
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

namespace {
void set_mocap(mjData* d, int id, const Pose& wMb) {
  double mat[9], quat[4];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) mat[3 * r + c] = wMb.R(r, c);
  mju_mat2Quat(quat, mat);
  for (int i = 0; i < 3; ++i) d->mocap_pos[3 * id + i] = wMb.t[i];
  for (int i = 0; i < 4; ++i) d->mocap_quat[4 * id + i] = quat[i];
}
}  // namespace

void World::set_camera(const Pose& cMo) {
  wMc_ = wMo_ * cMo.inverse();
  if (arm_) {
    solve_arm_ik(wMc_);
  } else {
    update_camera();
  }
}

Pose World::camera() const {
  if (!arm_) return wMc_.inverse() * wMo_;
  const int c = cam_id_;
  Eigen::Matrix3d Rwm;
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) Rwm(r, k) = d_->cam_xmat[9 * c + 3 * r + k];
  const Pose wMc{Rwm * kFlip, Eigen::Vector3d(d_->cam_xpos[3 * c], d_->cam_xpos[3 * c + 1], d_->cam_xpos[3 * c + 2])};
  return wMc.inverse() * wMo_;
}

Vector6d World::move_camera(const Vector6d& twist_in, double dt) {
  Vector6d twist = twist_in;
  if (!twist.allFinite()) {
    ++refused_;
    return Vector6d::Zero();
  }
  auto norm = [](const Eigen::Vector3d& v) {  // scaled first: no overflow at 1e308
    const double m = v.cwiseAbs().maxCoeff();
    return m > 0 ? m * (v / m).norm() : 0.0;
  };
  const double lin = norm(twist.head<3>()), ang = norm(twist.tail<3>());
  const double scale = std::min({1.0, scene_.max_linear_speed / std::max(lin, 1e-300),
                                 scene_.max_angular_speed / std::max(ang, 1e-300)});
  if (scale < 1.0) {
    twist *= scale;
    ++limited_;
  }
  if (!arm_) {
    const Pose next = wMc_ * se3_exp(twist, dt);
    if (!next.R.allFinite() || !next.t.allFinite()) {
      ++refused_;
      return Vector6d::Zero();
    }
    wMc_ = next;
    update_camera();
    return twist;
  }
  const int steps = std::max(1, static_cast<int>(std::lround(dt / m_->opt.timestep)));
  for (int s = 0; s < steps; ++s) {
    const Pose wMc = wMo_ * camera().inverse();
    const auto qd = driver_.joint_velocities(d_, twist, wMc.R);
    for (int i = 0; i < kArmJoints; ++i) d_->ctrl[i] = qd[i];
    mj_step(m_, d_);
  }
  mj_forward(m_, d_);
  return twist;
}

void World::solve_arm_ik(const Pose& wMc_goal) {
  // Kinematic iterations of the same driver (limits respected) towards the goal pose.
  double residual = 0;
  for (int it = 0; it < 5000; ++it) {
    mj_kinematics(m_, d_);
    mj_comPos(m_, d_);
    mj_camlight(m_, d_);
    const Pose wMc = wMo_ * camera().inverse();
    const Pose delta = wMc.inverse() * wMc_goal;  // goal in the current camera frame
    Vector6d err;
    err.head<3>() = delta.t;
    err.tail<3>() = theta_u_from_rotation(delta.R);
    residual = err.norm();
    if (residual < 1e-11) {
      mj_forward(m_, d_);
      return;
    }
    auto qd = driver_.joint_velocities(d_, err * 0.3, wMc.R);
    if (driver_.stopped_at_limit) break;
    const double peak = qd.cwiseAbs().maxCoeff();
    if (peak > 0.05) qd *= 0.05 / peak;  // small steps: stay in the linear regime
    for (int i = 0; i < kArmJoints; ++i) {
      double& q = d_->qpos[driver_.qpos[i]];
      q = std::min(driver_.hi[i], std::max(driver_.lo[i], q + qd[i]));
    }
  }
  mj_forward(m_, d_);
  throw std::runtime_error(scene_.source + ": the arm cannot reach the requested camera pose (residual " +
                           std::to_string(residual) + ", joint limits: " + std::to_string(driver_.blocked) + " held)");
}

void World::update_camera() {
  set_mocap(d_, mocap_, Pose{wMc_.R * kFlip, wMc_.t});  // vision -> MuJoCo camera axes
  mj_kinematics(m_, d_);
  mj_camlight(m_, d_);
}

void World::set_faults(const FaultSpec& f) {
  if (f.occluder_size > 0 && f.occluder_size != occluder_size_ && occluder_mocap_ >= 0)
    throw std::invalid_argument("faults.occluder.size: the scene's occluder has another size");
  if (f.occluder_size > 0 && occluder_mocap_ < 0)
    throw std::invalid_argument("faults.occluder: the scene has no occluder to place");
  scene_.faults = f;
  set_time(time_);
}

void World::set_time(double t) {
  time_ = t;
  const FaultSpec& f = scene_.faults;
  // the target: the z = 0 plane of the world, flipped (R_wo), moving in its own plane
  const double tm = std::max(0.0, t - f.motion_start);
  const Eigen::Vector3d v(f.target_velocity[0], f.target_velocity[1], 0);
  const Pose oMo_t{rotation_from_theta_u(Eigen::Vector3d(0, 0, f.target_velocity[2] * tm)), v * tm};
  wMo_ = Pose{kFlip, Eigen::Vector3d::Zero()} * oMo_t;
  // the geom is drawn in world axes (z up): the body carries the motion, not the flip
  set_mocap(d_, target_mocap_, Pose{wMo_.R * kFlip, wMo_.t});
  if (occluder_mocap_ >= 0) {
    // parked 50 m away when the faults in force have none
    const double x = f.occluder_size > 0 ? f.occluder_x0 - f.occluder_speed * std::max(0.0, t - f.occluder_start) : 50.0;
    // 2 mm above the target, on the camera's side (target z_o < 0 is world z > 0)
    set_mocap(d_, occluder_mocap_, Pose{Eigen::Matrix3d::Identity(), wMo_ * Eigen::Vector3d(x, 0, -0.002)});
  }
  mj_kinematics(m_, d_);
}

void World::render(cv::Mat& gray, long frame) {
  Gl& g = *gl_;
  OSMesaMakeCurrent(g.ctx, g.buffer.data(), GL_UNSIGNED_BYTE, scene_.width, scene_.height);
  mjv_updateScene(m_, d_, &g.opt, nullptr, &g.cam, mjCAT_ALL, &g.scn);
  const mjrRect vp{0, 0, scene_.width, scene_.height};
  mjr_render(vp, &g.scn, &g.con);
  mjr_readPixels(rgb_.data, nullptr, vp, &g.con);
  cv::Mat& pin = lens_x_.empty() ? gray : pinhole_;
  pin.create(scene_.height, scene_.width, CV_8U);
  // glReadPixels rows are bottom-up: flip while converting (R = G = B for a gray target).
  for (int v = 0; v < scene_.height; ++v) {
    const unsigned char* src = rgb_.ptr<unsigned char>(scene_.height - 1 - v);
    unsigned char* dst = pin.ptr<unsigned char>(v);
    for (int u = 0; u < scene_.width; ++u)
      dst[u] = static_cast<unsigned char>((299 * src[3 * u] + 587 * src[3 * u + 1] + 114 * src[3 * u + 2] + 500) / 1000);
  }
  if (!lens_x_.empty()) cv::remap(pinhole_, gray, lens_x_, lens_y_, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
  const FaultSpec& f = scene_.faults;
  if (f.gain != 1.0 || f.bias != 0.0 || f.gradient != 0.0 || f.noise_sigma > 0.0) {
    std::mt19937 rng(f.seed * 1000003u + static_cast<unsigned>(frame));
    std::normal_distribution<double> n(0.0, f.noise_sigma > 0 ? f.noise_sigma : 1.0);
    const double du = gray.cols > 1 ? 2.0 / (gray.cols - 1) : 0.0;
    for (int v = 0; v < gray.rows; ++v) {
      unsigned char* p = gray.ptr<unsigned char>(v);
      for (int u = 0; u < gray.cols; ++u) {
        const double g = f.gain * (1.0 + f.gradient * (u * du - 1.0));
        double val = g * p[u] + f.bias + (f.noise_sigma > 0 ? n(rng) : 0.0);
        p[u] = static_cast<unsigned char>(std::lround(std::fmin(255.0, std::fmax(0.0, val))));
      }
    }
  }
}

}  // namespace phomo::sim
