#include "moment_features.hpp"

namespace phomo {

MomentFeatureModel make_moment_feature_model(const Intrinsics& camera, const Weight& weight,
                                             const FeatureParams& features) {
  MomentFeatureModel m;
  const int order = 3 + weight.extra_orders();
  m.moments = make_moment_model(camera, weight, order);
  m.interaction = make_interaction_model(weight, order);
  m.features = features;
  return m;
}

MomentFeatureData make_moment_feature_data(const MomentFeatureModel& model) {
  MomentFeatureData d;
  d.moments = make_moment_data(model.moments);
  d.Lm.assign(model.interaction.l_count() * 6, 0.0);
  return d;
}

MomentStatus moment_features(const MomentFeatureModel& model, MomentFeatureData& data,
                             const ImageView& image, const Plane& plane, FeatureVector* s,
                             FeatureMatrix* L) {
  const MomentStatus st = compute_moments(model.moments, data.moments, image);
  if (st != MomentStatus::ok) return st;
  evaluate_interaction(model.interaction, data.moments.m.data(), plane, data.Lm.data());
  compute_features_and_interaction(model.features, data.moments.m.data(), data.Lm.data(), s, L);
  return MomentStatus::ok;
}

MomentStatus moment_features_basis(const MomentFeatureModel& model, MomentFeatureData& data,
                                   const ImageView& image, FeatureVector* s, PlaneBasis* basis) {
  const MomentStatus st = compute_moments(model.moments, data.moments, image);
  if (st != MomentStatus::ok) return st;
  const double* m = data.moments.m.data();
  const Plane planes[4] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  FeatureMatrix* out[4] = {&basis->L0, &basis->LA, &basis->LB, &basis->LC};
  for (int k = 0; k < 4; ++k) {
    evaluate_interaction(model.interaction, m, planes[k], data.Lm.data());
    compute_features_and_interaction(model.features, m, data.Lm.data(), s, out[k]);
  }
  for (int k = 1; k < 4; ++k) *out[k] -= basis->L0;
  return MomentStatus::ok;
}

}  // namespace phomo
