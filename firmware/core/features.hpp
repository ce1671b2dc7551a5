// Visual features from (weighted) photometric moments (thesis 2.59, 2.114-2.115, 2.102,
// 2.107-2.112, 2.130, 3.36) and their interaction matrix.
//
// Every feature is a smooth function of the raw moments of order <= 3. The same template
// code is evaluated once with doubles (values) and once with forward-mode dual numbers
// whose fixed 6-wide tangent of m_ij is the row L_mij: L_s = (ds/dm) L_m by construction,
// so value and matrix can never disagree, and nothing touches the heap.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cmath>

#include "interaction.hpp"

namespace phomo {

enum class FeatureSet { dof4 = 4, dof6 = 6 };

struct FeatureParams {
  FeatureSet set = FeatureSet::dof6;
  int rs = 3;              // which invariant ratio controls wx, wy: rs1, rs2 or rs3
  double d1 = 0.0;         // shift angles (radians) of P1, P2 from the orientation axis
  double d2 = M_PI / 2;
  double z_star = 1.0;     // desired depth Z*, scales xn, yn, an
  double a_star = 0.0;     // desired m00 (from the desired image)
  // The branch of alpha (period pi): the value nearest alpha_ref, alpha* once taught, so
  // that alpha, the shift points P1, P2 at alpha + d1, alpha + d2 and the shifted-moment
  // features stay continuous while the orientation stays within 90 deg of the taught one.
  // NaN: the principal value in (-pi/2, pi/2], whose cut makes P1 and P2 jump to the
  // opposite side of the centroid.
  double alpha_ref = NAN;
  int size() const { return static_cast<int>(set); }
};

constexpr int kMaxFeatures = 6;
using FeatureVector = Eigen::Matrix<double, kMaxFeatures, 1>;
using FeatureMatrix = Eigen::Matrix<double, kMaxFeatures, 6>;  // rows: features; cols: twist

// Names in feature order ("xn", "yn", "an", "rs3_p1", "rs3_p2", "alpha" / 4 DOF without rs).
const char* feature_name(const FeatureParams& p, int i);
// Index of the orientation feature alpha (its error is wrapped).
inline int alpha_index(const FeatureParams& p) { return p.size() - 1; }
// Twist columns the feature set controls: 6 DOF all, 4 DOF vx vy vz wz.
int feature_columns(const FeatureParams& p, std::array<int, 6>* cols);

// Values only, from the raw moments m (moment_index order, at least order 3).
void compute_features(const FeatureParams& p, const double* m, FeatureVector* s);
// Values and L_s (full 6 columns) from m and L_m (rows of the order <= 3 moments).
void compute_features_and_interaction(const FeatureParams& p, const double* m, const double* Lm,
                                      FeatureVector* s, FeatureMatrix* L);

// e = s - s*, the orientation error wrapped to (-pi/2, pi/2] (alpha has period pi).
void feature_error(const FeatureParams& p, const FeatureVector& s, const FeatureVector& s_star,
                   FeatureVector* e);

// Intermediate quantities, exposed for tests and tools.
struct MomentGeometry {
  double xg, yg, alpha;  // alpha: the principal value (alpha_ref NaN)
  double mu[10];  // centred moments mu_pq, moment_index order, order <= 3
};
MomentGeometry moment_geometry(const double* m);

}  // namespace phomo
