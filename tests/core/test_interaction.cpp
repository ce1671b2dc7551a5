// Interaction matrices of raw moments, checked three independent ways:
//  1. against closed forms typed in by hand from the thesis (plain 2.29/3.33, and the
//     weighted 4.30/4.35 with their printed index typos corrected),
//  2. against central finite differences of the moments of rendered images (the truth
//     the derivation has to predict), for every weight, orders 0-3, all six DOF, at a
//     parallel and at a tilted pose,
//  3. the printed (typo) forms are shown to fail check 2, so the check has the power to
//     catch a wrong index.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <functional>
#include <random>
#include <vector>

#include "interaction.hpp"
#include "moments.hpp"
#include "plane_render.hpp"
#include "pose.hpp"

using namespace phomo;

namespace {

using Row = std::array<double, 6>;
using MFn = std::function<double(int, int)>;

// ---- closed forms, written out independently of the polynomial machinery ----

Row plain_closed(int p, int q, const Plane& P, const MFn& m) {
  const double A = P.A, B = P.B, C = P.C;
  return {-A * (p + 1) * m(p, q) - B * p * m(p - 1, q + 1) - C * p * m(p - 1, q),
          -A * q * m(p + 1, q - 1) - B * (q + 1) * m(p, q) - C * q * m(p, q - 1),
          A * (p + q + 3) * m(p + 1, q) + B * (p + q + 3) * m(p, q + 1) + C * (p + q + 2) * m(p, q),
          q * m(p, q - 1) + (p + q + 3) * m(p, q + 1),
          -p * m(p - 1, q) - (p + q + 3) * m(p + 1, q),
          p * m(p - 1, q + 1) - q * m(p + 1, q - 1)};
}

// (4.30), corrected: the C term of vy is -q m_{p,q-1} and the plain part of wy is
// -(p+q+3) m_{p+1,q} (printed with the wrong sign). `printed` reproduces the print.
Row gauss_closed(int p, int q, double a, const Plane& P, const MFn& m, bool printed = false) {
  const double A = P.A, B = P.B, C = P.C;
  Row L;
  L[0] = A * (-(p + 1) * m(p, q) + 2 * a * m(p + 2, q)) + B * (-p * m(p - 1, q + 1) + 2 * a * m(p + 1, q + 1)) +
         C * (-p * m(p - 1, q) + 2 * a * m(p + 1, q));
  L[1] = A * (-q * m(p + 1, q - 1) + 2 * a * m(p + 1, q + 1)) + B * (-(q + 1) * m(p, q) + 2 * a * m(p, q + 2)) +
         C * (-(printed ? p : q) * m(p, q - 1) + 2 * a * m(p, q + 1));
  L[2] = A * ((p + q + 3) * m(p + 1, q) - 2 * a * (m(p + 1, q + 2) + m(p + 3, q))) +
         B * ((p + q + 3) * m(p, q + 1) - 2 * a * (m(p, q + 3) + m(p + 2, q + 1))) +
         C * ((p + q + 2) * m(p, q) - 2 * a * (m(p + 2, q) + m(p, q + 2)));
  L[3] = q * m(p, q - 1) + (p + q + 3) * m(p, q + 1) - 2 * a * (m(p + 2, q + 1) + m(p, q + 1) + m(p, q + 3));
  L[4] = -p * m(p - 1, q) + (printed ? 1 : -1) * (p + q + 3) * m(p + 1, q) +
         2 * a * (m(p + 1, q) + m(p + 3, q) + m(p + 1, q + 2));
  L[5] = p * m(p - 1, q + 1) - q * m(p + 1, q - 1);
  return L;
}

// (4.35), corrected: the B term of vx reads m_{p+3,q+1} (printed m_{p+3,q}), the A term of
// vz starts (p+q+3) m_{p+1,q} (printed m_{p,1}) and its C term is
// -4a(m_{p+4,q} + 2 m_{p+2,q+2} + m_{p,q+4}) (printed as a copy of the B term).
Row quartic_closed(int p, int q, double a, const Plane& P, const MFn& m, bool printed = false) {
  const double A = P.A, B = P.B, C = P.C;
  Row L;
  L[0] = A * (-(p + 1) * m(p, q) + 4 * a * (m(p + 4, q) + m(p + 2, q + 2))) +
         B * (-p * m(p - 1, q + 1) + 4 * a * ((printed ? m(p + 3, q) : m(p + 3, q + 1)) + m(p + 1, q + 3))) +
         C * (-p * m(p - 1, q) + 4 * a * (m(p + 3, q) + m(p + 1, q + 2)));
  L[1] = A * (-q * m(p + 1, q - 1) + 4 * a * (m(p + 3, q + 1) + m(p + 1, q + 3))) +
         B * (-(q + 1) * m(p, q) + 4 * a * (m(p, q + 4) + m(p + 2, q + 2))) +
         C * (-q * m(p, q - 1) + 4 * a * (m(p, q + 3) + m(p + 2, q + 1)));
  L[2] = A * ((p + q + 3) * m(p + 1, q) - 4 * a * (m(p + 5, q) + 2 * m(p + 3, q + 2) + m(p + 1, q + 4))) +
         B * ((p + q + 3) * m(p, q + 1) - 4 * a * (m(p + 4, q + 1) + 2 * m(p + 2, q + 3) + m(p, q + 5))) +
         C * ((p + q + 2) * m(p, q) -
              4 * a * (printed ? m(p + 4, q + 1) + 2 * m(p + 2, q + 3) + m(p, q + 5)
                               : m(p + 4, q) + 2 * m(p + 2, q + 2) + m(p, q + 4)));
  L[3] = (p + q + 3) * m(p, q + 1) + q * m(p, q - 1) -
         4 * a * (m(p + 4, q + 1) + 2 * m(p + 2, q + 3) + m(p, q + 3) + m(p + 2, q + 1) + m(p, q + 5));
  L[4] = -p * m(p - 1, q) - (p + q + 3) * m(p + 1, q) +
         4 * a * (m(p + 3, q) + m(p + 1, q + 2) + m(p + 5, q) + 2 * m(p + 3, q + 2) + m(p + 1, q + 4));
  L[5] = p * m(p - 1, q + 1) - q * m(p + 1, q - 1);
  return L;
}

Row closed_form(const Weight& w, int p, int q, const Plane& P, const MFn& m, bool printed = false) {
  switch (w.kind) {
    case WeightKind::none: return plain_closed(p, q, P, m);
    case WeightKind::gauss: return gauss_closed(p, q, w.a, P, m, printed);
    case WeightKind::quartic: return quartic_closed(p, q, w.a, P, m, printed);
  }
  return {};
}

MFn moment_fn(const std::vector<double>& m, int order) {
  return [&m, order](int i, int j) {
    if (i < 0 || j < 0) return 0.0;  // only ever multiplied by p = 0 or q = 0
    if (i + j > order) throw std::out_of_range("closed form needs a moment beyond the order");
    return m[moment_index(i, j)];
  };
}

Row mechanical(const std::vector<double>& L, int p, int q) {
  Row r;
  for (int j = 0; j < 6; ++j) r[j] = L[6 * moment_index(p, q) + j];
  return r;
}

}  // namespace

TEST(Interaction, MechanicalEqualsClosedFormsOnRandomMoments) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (WeightKind kind : {WeightKind::none, WeightKind::gauss, WeightKind::quartic}) {
    const Weight w{kind, 1.0, kind == WeightKind::none ? 0.0 : 37.5};
    const int order = 10;
    const InteractionModel im = make_interaction_model(w, order);
    EXPECT_EQ(im.l_order, order - w.extra_orders());
    for (int trial = 0; trial < 20; ++trial) {
      std::vector<double> m(moment_count(order));
      for (double& v : m) v = U(rng);
      const Plane P{0.3 * U(rng), 0.3 * U(rng), 1.0 + U(rng) * 0.5};
      std::vector<double> L(im.l_count() * 6);
      evaluate_interaction(im, m.data(), P, L.data());
      for (int k = 0; k <= im.l_order; ++k)
        for (int q = 0; q <= k; ++q) {
          const int p = k - q;
          const Row ref = closed_form(w, p, q, P, moment_fn(m, order));
          const Row got = mechanical(L, p, q);
          for (int j = 0; j < 6; ++j)
            EXPECT_NEAR(got[j], ref[j], 1e-12 * (1.0 + std::fabs(ref[j])))
                << weight_name(kind) << " m" << p << q << " " << kDofNames[j];
        }
    }
  }
}

TEST(Interaction, UnitWeightReducesExactlyToThePlainForm) {
  // a = 0 with a Gaussian or quartic kind must give the plain closed form bit for bit.
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  std::vector<double> m(moment_count(9));
  for (double& v : m) v = U(rng);
  const Plane P{0.1, -0.2, 0.7};
  for (WeightKind kind : {WeightKind::gauss, WeightKind::quartic}) {
    const InteractionModel im = make_interaction_model(Weight{kind, 1.0, 0.0}, 9);
    std::vector<double> L(im.l_count() * 6);
    evaluate_interaction(im, m.data(), P, L.data());
    for (int idx = 0; idx < im.l_count(); ++idx) {
      int p, q;
      moment_pq(idx, &p, &q);
      const Row ref = plain_closed(p, q, P, moment_fn(m, 9));
      for (int j = 0; j < 6; ++j) EXPECT_NEAR(L[6 * idx + j], ref[j], 1e-15 * (1 + std::fabs(ref[j])));
    }
  }
}

TEST(Interaction, WzColumnGetsNoWeightTerm) {
  // Rotation about the optic axis keeps r: the weight adds nothing to the wz column.
  for (WeightKind kind : {WeightKind::gauss, WeightKind::quartic})
    for (int p = 0; p <= 3; ++p)
      for (int q = 0; p + q <= 3; ++q) {
        const FieldPoly g = interaction_integrand(p, q, kWz, Weight{kind, 1.0, 10.0}, Plane{});
        const FieldPoly h = interaction_integrand(p, q, kWz, Weight{}, Plane{});
        for (int i = 0; i <= kPolyDegree; ++i)
          for (int k = 0; i + k <= kPolyDegree; ++k) EXPECT_EQ(g.get(i, k), h.get(i, k));
      }
}

// ---------------- finite differences on rendered images ----------------

namespace {

struct FdCase {
  const char* name;
  Pose cMo;
};

std::vector<FdCase> fd_poses() {
  Pose parallel;
  parallel.t = Eigen::Vector3d(0.0, 0.0, 1.0);
  parallel.R = rotation_from_theta_u(Eigen::Vector3d(0, 0, 0.3));
  Pose tilted;
  tilted.t = Eigen::Vector3d(0.03, -0.02, 1.1);
  tilted.R = rotation_from_theta_u(Eigen::Vector3d(0.25, -0.18, 0.4));
  return {{"parallel", parallel}, {"tilted", tilted}};
}

std::vector<double> moments_at(const Intrinsics& cam, const Weight& w, int order, const Pose& cMo,
                               const test::Texture& tex) {
  const test::Rendered r = test::render_plane(cam, cMo, tex);
  const MomentModel model = make_moment_model(cam, w, order);
  MomentData d = make_moment_data(model);
  EXPECT_EQ(compute_moments(model, d, r.view()), MomentStatus::ok);
  return d.m;
}

struct FdResult {
  std::vector<double> m;       // moments at the pose
  std::vector<double> fd;      // l_count x 6 central differences
};

FdResult finite_differences(const Intrinsics& cam, const Weight& w, int order, const Pose& cMo,
                            const test::Texture& tex, int l_count) {
  const double h = 1e-4;  // metres / radians
  FdResult out;
  out.m = moments_at(cam, w, order, cMo, tex);
  out.fd.assign(l_count * 6, 0.0);
  for (int j = 0; j < 6; ++j) {
    Vector6d v = Vector6d::Zero();
    v[j] = 1.0;
    const auto mp = moments_at(cam, w, order, move_camera(cMo, v, h), tex);
    const auto mm = moments_at(cam, w, order, move_camera(cMo, v, -h), tex);
    for (int i = 0; i < l_count; ++i) out.fd[6 * i + j] = (mp[i] - mm[i]) / (2 * h);
  }
  return out;
}

// Worst |L - fd| over the row, relative to the row's largest |L| entry.
double row_error(const Row& L, const std::vector<double>& fd, int idx) {
  double scale = 0, err = 0;
  for (int j = 0; j < 6; ++j) scale = std::max(scale, std::fabs(L[j]));
  for (int j = 0; j < 6; ++j) err = std::max(err, std::fabs(L[j] - fd[6 * idx + j]));
  return err / scale;
}

// Tolerance of the finite-difference agreement, relative to each row's largest entry.
// What separates L from the differences of rendered moments: (a) the sum over pixels
// stands for the integral (midpoint rule on a smooth integrand), (b) the boundary term
// the derivation drops, which is zero only if w I vanishes on the border, (c) central
// differences with h = 1e-4, truncation ~h^2 = 1e-8. Measured (printed below): ~1e-6 for
// every weight and pose. (b) dominates unless the border weight is tiny: with w = 1e-6 on
// the border the Gaussian's high-order rows are off by ~1e-3, because x^p y^q w I at the
// border is not small next to moments that concentrate in the centre; hence kBorder.
// 2e-5 leaves a margin of 20 over what is measured while a wrong index gives errors of
// order 1 (the typo test below).
constexpr double kFdTol = 2e-5;
constexpr double kBorder = 1e-10;

struct WeightCase {
  Weight w;
  test::Texture tex;
  const char* scene;
};

std::vector<WeightCase> weight_cases(const Intrinsics& cam) {
  const double r = cam.r_border();
  return {
      {Weight{}, test::target_on_black(0.2), "target on black"},
      {Weight{WeightKind::gauss, 1.0, weight_a_for_border(WeightKind::gauss, 1.0, kBorder, r)},
       test::dense_texture(), "dense texture overflowing the view"},
      {Weight{WeightKind::quartic, 1.0, weight_a_for_border(WeightKind::quartic, 1.0, kBorder, r)},
       test::dense_texture(), "dense texture overflowing the view"},
  };
}

}  // namespace

TEST(Interaction, AgreesWithFiniteDifferencesOfRenderedMoments) {
  const Intrinsics cam = test::fd_camera();
  for (const WeightCase& wc : weight_cases(cam)) {
    const int order = 3 + wc.w.extra_orders();
    const InteractionModel im = make_interaction_model(wc.w, order);
    ASSERT_EQ(im.l_order, 3);
    for (const FdCase& pc : fd_poses()) {
      const FdResult fd = finite_differences(cam, wc.w, order, pc.cMo, wc.tex, im.l_count());
      std::vector<double> L(im.l_count() * 6);
      evaluate_interaction(im, fd.m.data(), plane_from_pose(pc.cMo), L.data());
      double worst = 0;
      for (int idx = 0; idx < im.l_count(); ++idx) {
        int p, q;
        moment_pq(idx, &p, &q);
        const double e = row_error(mechanical(L, p, q), fd.fd, idx);
        worst = std::max(worst, e);
        EXPECT_LT(e, kFdTol) << weight_name(wc.w.kind) << " " << pc.name << " m" << p << q;
      }
      std::printf("[ fd ] %-8s %-9s (%s): worst row error %.2e (tolerance %.0e)\n",
                  weight_name(wc.w.kind), pc.name, wc.scene, worst, kFdTol);
    }
  }
}

// The printed closed forms with their index typos must be rejected by the same check,
// or the check proves nothing.
TEST(Interaction, FiniteDifferencesCatchThePrintedTypos) {
  const Intrinsics cam = test::fd_camera();
  const FdCase tilted = fd_poses()[1];
  for (const WeightCase& wc : weight_cases(cam)) {
    if (wc.w.kind == WeightKind::none) continue;
    const int order = 3 + wc.w.extra_orders();
    const int l_count = moment_count(3);
    const FdResult fd = finite_differences(cam, wc.w, order, tilted.cMo, wc.tex, l_count);
    const Plane P = plane_from_pose(tilted.cMo);
    double worst_printed = 0, worst_correct = 0;
    for (int idx = 0; idx < l_count; ++idx) {
      int p, q;
      moment_pq(idx, &p, &q);
      worst_printed = std::max(
          worst_printed, row_error(closed_form(wc.w, p, q, P, moment_fn(fd.m, order), true), fd.fd, idx));
      worst_correct = std::max(
          worst_correct, row_error(closed_form(wc.w, p, q, P, moment_fn(fd.m, order), false), fd.fd, idx));
    }
    std::printf("[ typo ] %-8s printed form worst row error %.2e, corrected %.2e\n",
                weight_name(wc.w.kind), worst_printed, worst_correct);
    EXPECT_LT(worst_correct, kFdTol) << weight_name(wc.w.kind);
    EXPECT_GT(worst_printed, 100 * kFdTol) << weight_name(wc.w.kind);
  }
}

// The derivation drops the boundary term, which is only zero if w I vanishes on the
// border. How large the weight may stay on the border is a design choice with a measured
// price: the worst row error against finite differences at each border value.
TEST(Interaction, BoundaryTermShrinksWithTheBorderWeight) {
  const Intrinsics cam = test::fd_camera();
  const FdCase parallel = fd_poses()[0];
  for (WeightKind kind : {WeightKind::gauss, WeightKind::quartic}) {
    std::vector<double> errors;
    for (double border : {1e-2, 1e-4, 1e-6, 1e-8, 1e-10}) {
      const Weight w{kind, 1.0, weight_a_for_border(kind, 1.0, border, cam.r_border())};
      const int order = 3 + w.extra_orders();
      const InteractionModel im = make_interaction_model(w, order);
      const FdResult fd = finite_differences(cam, w, order, parallel.cMo, test::dense_texture(), im.l_count());
      std::vector<double> L(im.l_count() * 6);
      evaluate_interaction(im, fd.m.data(), plane_from_pose(parallel.cMo), L.data());
      double worst = 0;
      for (int idx = 0; idx < im.l_count(); ++idx) {
        int p, q;
        moment_pq(idx, &p, &q);
        worst = std::max(worst, row_error(mechanical(L, p, q), fd.fd, idx));
      }
      std::printf("[ border ] %-8s w_border %.0e  a %9.2f  worst row error %.2e\n", weight_name(kind),
                  border, w.a, worst);
      errors.push_back(worst);
    }
    EXPECT_GT(errors.front(), 100 * errors.back()) << weight_name(kind);
    EXPECT_LT(errors.back(), kFdTol);
  }
}
