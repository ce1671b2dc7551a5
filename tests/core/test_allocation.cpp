// The per-frame path allocates nothing: moments and interaction matrices for every
// weight over many frames, with the process's malloc counted.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "alloc_counter.hpp"
#include "interaction.hpp"
#include "moments.hpp"
#include "servo.hpp"

using namespace phomo;

TEST(Allocation, CounterSeesAllocations) {
  test::alloc_counting(true);
  const std::size_t before = test::alloc_count();
  std::vector<double>* v = new std::vector<double>(100);
  test::alloc_counting(false);
  EXPECT_GE(test::alloc_count() - before, 2u);  // the vector object and its buffer
  delete v;
}

TEST(Allocation, PerFrameMomentsAndInteractionAllocateNothing) {
  const Intrinsics cam = intrinsics_from_fovy(160, 120, 50.0);
  std::vector<std::uint8_t> img(161 * 120);
  for (std::size_t i = 0; i < img.size(); ++i) img[i] = static_cast<std::uint8_t>(i * 31 % 251);
  const ImageView view{img.data(), 160, 120, 161, PixelType::u8};
  for (WeightKind kind : {WeightKind::none, WeightKind::gauss, WeightKind::quartic}) {
    const Weight w{kind, 1.0, weight_a_for_border(kind, 1.0, 1e-4, cam.r_border())};
    const MomentModel model = make_moment_model(cam, w, 8);
    MomentData data = make_moment_data(model);
    const InteractionModel im = make_interaction_model(w, 8);
    std::vector<double> L(im.l_count() * 6);
    test::alloc_counting(true);
    const std::size_t before = test::alloc_count();
    double sink = 0;
    for (int frame = 0; frame < 200; ++frame) {
      compute_moments(model, data, view);
      compute_moments_roi(model, data, view, Roi{10, 5, 150, 100});
      evaluate_interaction(im, data.m.data(), Plane{0.01 * frame, 0, 1.0}, L.data());
      sink += L[0];
    }
    const std::size_t n = test::alloc_count() - before;
    test::alloc_counting(false);
    EXPECT_EQ(n, 0u) << weight_name(kind);
    EXPECT_NE(sink, 0.0);
  }
}

TEST(Allocation, ServoStepAllocatesNothingForEveryMethod) {
  const Intrinsics cam = intrinsics_from_fovy(160, 120, 50.0);
  std::vector<std::uint8_t> desired(160 * 120), img(160 * 120);
  for (std::size_t i = 0; i < desired.size(); ++i) {
    const int u = i % 160, v = i / 160;
    desired[i] = static_cast<std::uint8_t>(128 + 60 * std::sin(0.11 * u + 0.05 * v) + 40 * std::cos(0.07 * v));
    img[i] = static_cast<std::uint8_t>(128 + 60 * std::sin(0.11 * u + 0.3 + 0.05 * v) + 40 * std::cos(0.07 * v + 0.2));
  }
  const ImageView dv{desired.data(), 160, 120, 160, PixelType::u8}, iv{img.data(), 160, 120, 160, PixelType::u8};
  for (Method method : {Method::moments, Method::luminance, Method::hybrid})
    for (FeatureSet set : {FeatureSet::dof4, FeatureSet::dof6}) {
      ServoConfig cfg;
      cfg.method = method;
      cfg.weight = Weight{WeightKind::quartic, 1.0, weight_a_for_border(WeightKind::quartic, 1.0, 1e-8, cam.r_border())};
      cfg.features.set = set;
      cfg.control.lhat = LhatMode::mean;
      cfg.hybrid.to_luminance = 1e9;  // hybrid: force the luminance branch too
      const ServoModel model = make_servo_model(cam, cfg, dv);
      ServoData data = make_servo_data(model);
      const Plane plane{0.01, 0.0, 1.0};
      test::alloc_counting(true);
      const std::size_t before = test::alloc_count();
      double sink = 0;
      for (int frame = 0; frame < 50; ++frame) {
        const StepResult r = servo_step(model, data, iv, frame % 2 ? &plane : nullptr);
        sink += r.twist[0] + r.condition;
      }
      const std::size_t n = test::alloc_count() - before;
      test::alloc_counting(false);
      EXPECT_EQ(n, 0u) << method_name(method) << " " << static_cast<int>(set);
      EXPECT_TRUE(std::isfinite(sink));
    }
}

// The homography's three paths (and kind patch's, which adds the patch's moments to each):
// acquisition (first frame, and after a frame it could not align), the warm start, and the refusal.
class AllocationAligned : public ::testing::TestWithParam<Method> {};
INSTANTIATE_TEST_SUITE_P(Kinds, AllocationAligned, ::testing::Values(Method::homography, Method::patch),
                         [](const auto& info) { return std::string(method_name(info.param)); });
TEST_P(AllocationAligned, StepAllocatesNothingOnAnyPath) {
  const Intrinsics cam = intrinsics_from_fovy(160, 120, 50.0);
  std::vector<std::uint8_t> desired(160 * 120), img(160 * 120), black(160 * 120, 0);
  for (std::size_t i = 0; i < desired.size(); ++i) {
    const int u = i % 160, v = i / 160;
    desired[i] = static_cast<std::uint8_t>(128 + 60 * std::sin(0.11 * u + 0.05 * v) + 40 * std::cos(0.07 * v));
    img[i] = static_cast<std::uint8_t>(128 + 60 * std::sin(0.11 * u + 0.3 + 0.05 * v) + 40 * std::cos(0.07 * v + 0.2));
  }
  const ImageView dv{desired.data(), 160, 120, 160, PixelType::u8}, iv{img.data(), 160, 120, 160, PixelType::u8},
      bv{black.data(), 160, 120, 160, PixelType::u8};
  ServoConfig cfg;
  cfg.method = GetParam();
  const ServoModel model = make_servo_model(cam, cfg, dv);
  ServoData data = make_servo_data(model);
  int refused = 0, acquired = 0, warm = 0;
  test::alloc_counting(true);
  const std::size_t before = test::alloc_count();
  for (int frame = 0; frame < 30; ++frame) {
    const StepResult r = servo_step(model, data, frame % 7 == 3 ? bv : iv, nullptr);
    refused += r.status == StepStatus::not_aligned;
    acquired += r.status == StepStatus::ok && r.alignment.acquired;
    warm += r.status == StepStatus::ok && !r.alignment.acquired;
  }
  const std::size_t n = test::alloc_count() - before;
  test::alloc_counting(false);
  EXPECT_EQ(n, 0u);
  EXPECT_GT(refused, 0);
  EXPECT_GT(acquired, 1);
  EXPECT_GT(warm, 0);
}
