// The fast separable kernel against the definition (a plain double loop), and the
// coordinate/normalization convention against numbers worked out by hand.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "moments.hpp"
#include "plane_render.hpp"

using namespace phomo;

namespace {

// |fast - reference| <= 1e-12 * sum |x^p y^q| w I D: relative to the absolute moment, so
// moments that nearly cancel (odd orders of a symmetric scene) are judged fairly.
void expect_matches_reference(const Intrinsics& cam, const Weight& w, int order,
                              const ImageView& img, const Roi& roi, const char* what) {
  const MomentModel model = make_moment_model(cam, w, order);
  MomentData data = make_moment_data(model);
  ASSERT_EQ(compute_moments_roi(model, data, img, roi), MomentStatus::ok);
  std::vector<double> ref(moment_count(order)), absref(moment_count(order));
  reference_moments(cam, w, order, img, roi, ref.data());
  reference_abs_moments(cam, w, order, img, roi, absref.data());
  for (int i = 0; i < moment_count(order); ++i) {
    int p, q;
    moment_pq(i, &p, &q);
    ASSERT_GT(absref[i], 0.0);
    EXPECT_LE(std::fabs(data.m[i] - ref[i]), 1e-12 * absref[i])
        << what << " weight " << weight_name(w.kind) << " order " << order << " m" << p << q
        << " fast " << data.m[i] << " ref " << ref[i];
  }
}

Intrinsics odd_camera(int w, int h) {
  Intrinsics k;
  k.width = w;
  k.height = h;
  k.fx = 0.9 * w;
  k.fy = 0.85 * w;
  k.cx = 0.43 * (w - 1);  // off-centre principal point: no accidental symmetry
  k.cy = 0.56 * (h - 1);
  return k;
}

}  // namespace

TEST(Moments, IndexRoundTrip) {
  int idx = 0;
  for (int k = 0; k <= kMaxOrder; ++k)
    for (int q = 0; q <= k; ++q, ++idx) {
      const int p = k - q;
      EXPECT_EQ(moment_index(p, q), idx);
      int pp, qq;
      moment_pq(idx, &pp, &qq);
      EXPECT_EQ(pp, p);
      EXPECT_EQ(qq, q);
    }
  EXPECT_EQ(moment_count(8), 45);
}

// A 2x2 image worked out by hand: pixel centres at integer (u, v), x = (u - cx)/fx,
// I = value/255, D = 1/(fx fy). With fx = fy = 2, cx = cy = 0.5: x, y in {-0.25, +0.25}.
TEST(Moments, HandComputedConvention) {
  Intrinsics k;
  k.width = 2;
  k.height = 2;
  k.fx = k.fy = 2.0;
  k.cx = k.cy = 0.5;
  const std::uint8_t pix[4] = {255, 0, 0, 51};  // (0,0) = 1, (1,1) = 0.2
  const ImageView img{pix, 2, 2, 2, PixelType::u8};
  const MomentModel model = make_moment_model(k, Weight{}, 2);
  MomentData d = make_moment_data(model);
  ASSERT_EQ(compute_moments(model, d, img), MomentStatus::ok);
  const double D = 0.25;
  EXPECT_DOUBLE_EQ(d.m[moment_index(0, 0)], 1.2 * D);
  EXPECT_DOUBLE_EQ(d.m[moment_index(1, 0)], (-0.25 * 1.0 + 0.25 * 0.2) * D);
  EXPECT_DOUBLE_EQ(d.m[moment_index(0, 1)], (-0.25 * 1.0 + 0.25 * 0.2) * D);
  EXPECT_DOUBLE_EQ(d.m[moment_index(1, 1)], (0.0625 * 1.0 + 0.0625 * 0.2) * D);
  EXPECT_DOUBLE_EQ(d.m[moment_index(2, 0)], (0.0625 * 1.2) * D);
}

TEST(Moments, FastEqualsReferenceAllWeightsOrdersTypesStrides) {
  const test::Texture tex = test::dense_texture();
  for (auto [w, h] : {std::pair{37, 23}, std::pair{101, 77}, std::pair{64, 48}}) {
    const Intrinsics cam = odd_camera(w, h);
    Pose cMo;
    cMo.t = Eigen::Vector3d(0.01, -0.02, 0.8);
    cMo.R = rotation_from_theta_u(Eigen::Vector3d(0.1, -0.2, 0.3));
    const test::Rendered r = test::render_plane(cam, cMo, tex);
    for (WeightKind kind : {WeightKind::none, WeightKind::gauss, WeightKind::quartic}) {
      const Weight wt{kind, 1.7, weight_a_for_border(kind, 1.7, 1e-3, cam.r_border())};
      for (int order : {0, 1, 3, 8, 10, kMaxOrder}) {
        expect_matches_reference(cam, wt, order, r.view(), Roi{0, 0, w, h}, "f64");
        for (PixelType t : {PixelType::u8, PixelType::u16}) {
          const std::size_t stride = w * pixel_bytes(t) + 13 * pixel_bytes(t);  // an odd number of padding pixels
          const auto buf = test::quantize(r, t, stride);
          const ImageView v{buf.data(), w, h, stride, t};
          expect_matches_reference(cam, wt, order, v, Roi{0, 0, w, h},
                                   t == PixelType::u8 ? "u8" : "u16");
        }
        std::vector<float> f(r.pixels.begin(), r.pixels.end());
        const ImageView fv{reinterpret_cast<const std::uint8_t*>(f.data()), w, h,
                           w * sizeof(float), PixelType::f32};
        expect_matches_reference(cam, wt, order, fv, Roi{0, 0, w, h}, "f32");
      }
    }
  }
}

TEST(Moments, RegionOfInterestEqualsReference) {
  const Intrinsics cam = odd_camera(101, 77);
  Pose cMo;
  cMo.t = Eigen::Vector3d(0, 0, 1.0);
  const test::Rendered r = test::render_plane(cam, cMo, test::dense_texture());
  const auto buf = test::quantize(r, PixelType::u8, 101 + 3);
  const ImageView v{buf.data(), 101, 77, 104, PixelType::u8};
  for (Roi roi : {Roi{0, 0, 101, 77}, Roi{3, 5, 50, 60}, Roi{17, 0, 18, 77}, Roi{90, 70, 101, 77},
                  Roi{1, 1, 100, 76}})
    for (WeightKind kind : {WeightKind::none, WeightKind::quartic}) {
      const Weight wt{kind, 1.0, weight_a_for_border(kind, 1.0, 1e-3, cam.r_border())};
      expect_matches_reference(cam, wt, 8, v, roi, "roi");
    }
  // An empty window is valid and gives zeros.
  const MomentModel model = make_moment_model(cam, Weight{}, 3);
  MomentData d = make_moment_data(model);
  ASSERT_EQ(compute_moments_roi(model, d, v, Roi{10, 10, 10, 20}), MomentStatus::ok);
  for (double m : d.m) EXPECT_EQ(m, 0.0);
}

TEST(Moments, RowPrefixIntegralGivesAnyWindow) {
  const Intrinsics cam = odd_camera(101, 77);
  Pose cMo;
  cMo.t = Eigen::Vector3d(0.02, 0, 0.9);
  const test::Rendered r = test::render_plane(cam, cMo, test::dense_texture());
  const auto buf = test::quantize(r, PixelType::u8, 101);
  const ImageView v{buf.data(), 101, 77, 101, PixelType::u8};
  for (WeightKind kind : {WeightKind::none, WeightKind::gauss}) {
    const Weight wt{kind, 1.0, weight_a_for_border(kind, 1.0, 1e-3, cam.r_border())};
    const MomentModel model = make_moment_model(cam, wt, 6);
    MomentIntegral integral = make_moment_integral(model);
    ASSERT_EQ(build_moment_integral(model, integral, v), MomentStatus::ok);
    for (Roi roi : {Roi{0, 0, 101, 77}, Roi{3, 5, 50, 60}, Roi{60, 10, 64, 70}, Roi{90, 70, 101, 77}}) {
      std::vector<double> m(moment_count(6)), ref(m.size()), absref(m.size());
      ASSERT_EQ(integral_moments(model, integral, roi, m.data()), MomentStatus::ok);
      reference_moments(cam, wt, 6, v, roi, ref.data());
      // A difference of prefix sums carries the rounding of the whole rows it spans, so
      // the error is judged against the absolute moments of those full rows.
      reference_abs_moments(cam, wt, 6, v, Roi{0, roi.v0, 101, roi.v1}, absref.data());
      for (std::size_t i = 0; i < m.size(); ++i) EXPECT_LE(std::fabs(m[i] - ref[i]), 1e-12 * absref[i]);
    }
    double m[64];
    EXPECT_EQ(integral_moments(model, integral, Roi{0, 0, 102, 77}, m), MomentStatus::bad_roi);
  }
}

TEST(Moments, RejectsWrongSizeBadImageAndBadRoi) {
  const Intrinsics cam = odd_camera(40, 30);
  const MomentModel model = make_moment_model(cam, Weight{}, 3);
  MomentData d = make_moment_data(model);
  std::vector<std::uint8_t> buf(41 * 31, 7);
  EXPECT_EQ(compute_moments(model, d, ImageView{buf.data(), 41, 30, 41, PixelType::u8}),
            MomentStatus::size_mismatch);
  EXPECT_EQ(compute_moments(model, d, ImageView{nullptr, 40, 30, 40, PixelType::u8}),
            MomentStatus::bad_image);
  EXPECT_EQ(compute_moments(model, d, ImageView{buf.data(), 40, 30, 39, PixelType::u8}),
            MomentStatus::bad_image);
  const ImageView ok{buf.data(), 40, 30, 40, PixelType::u8};
  EXPECT_EQ(compute_moments_roi(model, d, ok, Roi{0, 0, 41, 30}), MomentStatus::bad_roi);
  EXPECT_EQ(compute_moments_roi(model, d, ok, Roi{5, 0, 4, 30}), MomentStatus::bad_roi);
  EXPECT_EQ(compute_moments_roi(model, d, ok, Roi{-1, 0, 4, 30}), MomentStatus::bad_roi);
  EXPECT_THROW(make_moment_model(cam, Weight{}, kMaxOrder + 1), std::invalid_argument);
  EXPECT_THROW(make_moment_model(Intrinsics{}, Weight{}, 3), std::invalid_argument);
}

TEST(Weights, BorderHelperHitsTheWantedValue) {
  const Intrinsics cam = intrinsics_from_fovy(640, 480, 45.0);
  const double r = cam.r_border();
  EXPECT_NEAR(r, 239.5 / cam.fy, 1e-15);
  for (WeightKind kind : {WeightKind::gauss, WeightKind::quartic})
    for (double border : {1e-2, 1e-6}) {
      const Weight w{kind, 2.0, weight_a_for_border(kind, 2.0, border, r)};
      EXPECT_NEAR(w.eval(0.0, r), border, 1e-12 * border);
      EXPECT_NEAR(w.eval(r * std::cos(0.3), r * std::sin(0.3)), border, 1e-12 * border);
      EXPECT_DOUBLE_EQ(w.eval(0, 0), 2.0);
    }
  EXPECT_EQ(Weight{}.eval(0.3, 0.2), 1.0);
}

TEST(Camera, FovyIntrinsicsUsePixelCentres) {
  const Intrinsics k = intrinsics_from_fovy(640, 480, 45.0);
  EXPECT_DOUBLE_EQ(k.cx, 319.5);
  EXPECT_DOUBLE_EQ(k.cy, 239.5);
  EXPECT_NEAR(k.fy, 240.0 / std::tan(22.5 * M_PI / 180.0), 1e-12);
  EXPECT_DOUBLE_EQ(k.fx, k.fy);
  EXPECT_DOUBLE_EQ(k.x_of_u(k.u_of_x(0.123)), 0.123);
}

// Rows are read as arrays of the pixel type: a view whose data or stride is not aligned to
// it is refused (UndefinedBehaviorSanitizer found the misaligned 16-bit loads).
TEST(Moments, MisalignedSixteenBitViewsAreRefused) {
  std::vector<std::uint8_t> buf(2 * 16 * 8 + 64);
  EXPECT_TRUE((ImageView{buf.data(), 16, 8, 32, PixelType::u16}.consistent()));
  EXPECT_FALSE((ImageView{buf.data(), 16, 8, 33, PixelType::u16}.consistent()));
  EXPECT_FALSE((ImageView{buf.data() + 1, 16, 8, 32, PixelType::u16}.consistent()));
}
