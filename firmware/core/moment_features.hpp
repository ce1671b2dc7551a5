// The moment half of a controller step: image -> raw moments -> L_m -> features s and L_s.
#pragma once

#include <vector>

#include "features.hpp"
#include "interaction.hpp"
#include "moments.hpp"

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

}  // namespace phomo
