// The moment half of a controller step: image -> raw moments -> L_m -> features s and L_s.
#pragma once

#include <vector>

#include "features.hpp"
#include "interaction.hpp"
#include "moments.hpp"
#include "plane_estimate.hpp"

namespace phomo {

struct MomentFeatureModel {
  MomentModel moments;        // order 3 + the weight's extra orders
  InteractionModel interaction;
  FeatureParams features;
};

struct MomentFeatureData {
  MomentData moments;
  std::vector<double> Lm;     // 10 x 6: rows of the order <= 3 moments
};

// Throws std::invalid_argument on an invalid camera.
MomentFeatureModel make_moment_feature_model(const Intrinsics& camera, const Weight& weight,
                                             const FeatureParams& features);
MomentFeatureData make_moment_feature_data(const MomentFeatureModel& model);

// s and L_s of the image for the plane; allocation-free.
MomentStatus moment_features(const MomentFeatureModel& model, MomentFeatureData& data,
                             const ImageView& image, const Plane& plane, FeatureVector* s,
                             FeatureMatrix* L);

// s and the plane sensitivities of L_s (L_s = L0 + A LA + B LB + C LC): the moments once,
// L_m and L_s at four planes; allocation-free.
MomentStatus moment_features_basis(const MomentFeatureModel& model, MomentFeatureData& data,
                                   const ImageView& image, FeatureVector* s, PlaneBasis* basis);

// L_s at a plane from the basis.
inline FeatureMatrix interaction_at(const PlaneBasis& b, const Plane& p) {
  return b.L0 + p.A * b.LA + p.B * b.LB + p.C * b.LC;
}

}  // namespace phomo
