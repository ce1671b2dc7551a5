#include "pose.hpp"

#include <cmath>

namespace phomo {

namespace {
Eigen::Matrix3d skew(const Eigen::Vector3d& a) {
  Eigen::Matrix3d S;
  S << 0, -a.z(), a.y(), a.z(), 0, -a.x(), -a.y(), a.x(), 0;
  return S;
}
}  // namespace

Eigen::Matrix3d rotation_from_theta_u(const Eigen::Vector3d& tu) {
  // Rodrigues: R = I + sin(th) [u]x + (1 - cos th) [u]x^2
  const double th = std::sqrt(tu.dot(tu));
  if (th < 1e-300) return Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d K = skew(tu / th);
  return Eigen::Matrix3d::Identity() + std::sin(th) * K + (1.0 - std::cos(th)) * K * K;
}

Eigen::Vector3d theta_u_from_rotation(const Eigen::Matrix3d& R) {
  // 2 sin(th) u = vee(R - R^T), cos(th) = (tr R - 1)/2; near th = pi the axis comes from
  // the symmetric part R + R^T = 2 (cos th I + (1 - cos th) u u^T).
  const Eigen::Vector3d w(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
  const double s = 0.5 * w.norm(), c = 0.5 * (R.trace() - 1.0);
  const double th = std::atan2(s, c);
  if (s > 1e-6) return w * (th / (2.0 * s));
  if (c > 0) return 0.5 * w;  // th ~ 0: first order, th/sin(th) = 1
  Eigen::Matrix3d uu = 0.5 * (R + R.transpose()) - c * Eigen::Matrix3d::Identity();
  uu /= (1.0 - c);
  int k = 0;
  for (int i = 1; i < 3; ++i)
    if (uu(i, i) > uu(k, k)) k = i;
  Eigen::Vector3d u = uu.col(k) / std::sqrt(uu(k, k));
  if (u.dot(w) < 0) u = -u;  // keep the sign that the small antisymmetric part gives
  return u * th;
}

Pose pose_from_vector(const Vector6d& p) {
  return Pose{rotation_from_theta_u(p.tail<3>()), p.head<3>()};
}

Vector6d vector_from_pose(const Pose& T) {
  Vector6d p;
  p.head<3>() = T.t;
  p.tail<3>() = theta_u_from_rotation(T.R);
  return p;
}

Pose se3_exp(const Vector6d& twist, double dt) {
  const Eigen::Vector3d v = twist.head<3>() * dt, w = twist.tail<3>() * dt;
  const double th = w.norm();
  const Eigen::Matrix3d W = skew(w);
  Eigen::Matrix3d V = Eigen::Matrix3d::Identity();
  if (th > 1e-12) {
    // V = I + (1 - cos th)/th^2 W + (th - sin th)/th^3 W^2 (left Jacobian of SO(3))
    V += (1 - std::cos(th)) / (th * th) * W + (th - std::sin(th)) / (th * th * th) * W * W;
  } else {
    V += 0.5 * W + W * W / 6.0;
  }
  return Pose{rotation_from_theta_u(w), V * v};
}

Pose move_camera(const Pose& cMo, const Vector6d& twist, double dt) {
  return (cMo.inverse() * se3_exp(twist, dt)).inverse();
}

Plane plane_from_pose(const Pose& cMo) {
  const Eigen::Vector3d n = cMo.R.col(2);  // target normal in the camera frame
  const double d = n.dot(cMo.t);           // n . X = d for points X of the plane
  return Plane{n.x() / d, n.y() / d, n.z() / d};
}

Vector6d twist_in_frame(const Pose& aMb, const Vector6d& twist_b) {
  Vector6d out;
  const Eigen::Vector3d w = aMb.R * twist_b.tail<3>();
  out.head<3>() = aMb.R * twist_b.head<3>() + aMb.t.cross(w);
  out.tail<3>() = w;
  return out;
}

}  // namespace phomo
