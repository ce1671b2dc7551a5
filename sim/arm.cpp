#include "arm.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <stdexcept>
#include <string>

namespace phomo::sim {

ArmDriver make_arm_driver(const mjModel* m, const char* site, double damping, double max_speed) {
  ArmDriver a;
  a.m = m;
  a.site = mj_name2id(m, mjOBJ_SITE, site);
  if (a.site < 0) throw std::runtime_error(std::string("arm: no site ") + site);
  for (int i = 0; i < kArmJoints; ++i) {
    const std::string name = "j" + std::to_string(i + 1);
    const int j = mj_name2id(m, mjOBJ_JOINT, name.c_str());
    if (j < 0) throw std::runtime_error("arm: no joint " + name);
    a.qpos[i] = m->jnt_qposadr[j];
    a.dof[i] = m->jnt_dofadr[j];
    a.lo[i] = m->jnt_range[2 * j];
    a.hi[i] = m->jnt_range[2 * j + 1];
  }
  a.damping = damping;
  a.max_speed = max_speed;
  return a;
}

Eigen::Matrix<double, 6, 6> ArmDriver::jacobian(const mjData* d) const {
  static thread_local std::vector<mjtNum> jp, jr;
  jp.assign(3 * m->nv, 0.0);
  jr.assign(3 * m->nv, 0.0);
  mj_jacSite(m, d, jp.data(), jr.data(), site);
  Eigen::Matrix<double, 6, 6> J;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < kArmJoints; ++c) {
      J(r, c) = jp[r * m->nv + dof[c]];
      J(3 + r, c) = jr[r * m->nv + dof[c]];
    }
  return J;
}

Eigen::Matrix<double, 6, 1> ArmDriver::joint_velocities(const mjData* d, const Vector6d& v, const Eigen::Matrix3d& R_wc) {
  Eigen::Matrix<double, 6, 1> tw;
  tw.head<3>() = R_wc * v.head<3>();
  tw.tail<3>() = R_wc * v.tail<3>();
  Eigen::Matrix<double, 6, 6> J = jacobian(d);
  auto solve = [&](const Eigen::Matrix<double, 6, 6>& Jm) {
    const Eigen::Matrix<double, 6, 6> A =
        Jm * Jm.transpose() + damping * damping * Eigen::Matrix<double, 6, 6>::Identity();
    return Eigen::Matrix<double, 6, 1>(Jm.transpose() * A.ldlt().solve(tw));
  };
  Eigen::Matrix<double, 6, 1> qd = solve(J);
  // A joint at a limit and pushing into it is held and the others share the motion;
  // holding one can make another push into its limit, so repeat until none does.
  blocked = 0;
  std::array<bool, kArmJoints> held{};
  for (int pass = 0; pass < kArmJoints; ++pass) {
    bool more = false;
    for (int i = 0; i < kArmJoints; ++i) {
      if (held[i]) continue;
      const double q = d->qpos[qpos[i]];
      if ((q >= hi[i] - margin && qd[i] > 0) || (q <= lo[i] + margin && qd[i] < 0)) {
        held[i] = true;
        J.col(i).setZero();
        ++blocked;
        more = true;
      }
    }
    if (!more) break;
    qd = solve(J);
    for (int i = 0; i < kArmJoints; ++i)
      if (held[i]) qd[i] = 0.0;
  }
  // With joints held the commanded twist may no longer be achievable: rather than move the
  // camera some other way, stop (and say so) when the achievable twist is off by > 5 %.
  stopped_at_limit = false;
  if (blocked && (J * qd - tw).norm() > 0.05 * tw.norm()) {
    qd.setZero();
    stopped_at_limit = true;
  }
  const double peak = qd.cwiseAbs().maxCoeff();
  if (peak > max_speed) qd *= max_speed / peak;
  return qd;
}

}  // namespace phomo::sim
