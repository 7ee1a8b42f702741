#include "services/scan/core/sphere_fit.h"

#include <cmath>

#include "common/random.h"
#include "gtest/gtest.h"

namespace inkcell::scan {
namespace {

std::vector<Eigen::Vector3f> NoisySphere(const Eigen::Vector3d& c, double r, std::size_t n,
                                         double noise, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<Eigen::Vector3f> pts;
  for (std::size_t i = 0; i < n; ++i) {
    Eigen::Vector3d u(rng.Gaussian(), rng.Gaussian(), rng.Gaussian());
    u.normalize();
    const Eigen::Vector3d e(rng.Gaussian(), rng.Gaussian(), rng.Gaussian());
    pts.push_back((c + r * u + noise * e).cast<float>());
  }
  return pts;
}

TEST(SphereFit, RecoversCentreAndRadiusWithOutliers) {
  const Eigen::Vector3d c(145.15, -11.8859, -326.682);
  auto pts = NoisySphere(c, 110.0, 20000, 0.05, 3);
  Rng rng(9);
  for (int i = 0; i < 4000; ++i) {  // 17 % uniform outliers in the bounding box
    pts.push_back((c + Eigen::Vector3d(rng.Uniform(-140, 140), rng.Uniform(-140, 140),
                                       rng.Uniform(-140, 140)))
                      .cast<float>());
  }
  SphereFitOptions o;
  auto fit = FitSphere(pts, o);
  ASSERT_TRUE(fit.ok()) << fit.status();
  EXPECT_LT((fit->center - c).norm(), 0.01);
  EXPECT_NEAR(fit->radius_mm, 110.0, 0.01);
  EXPECT_GT(fit->inlier_ratio, 0.8);
  EXPECT_LT(fit->rms_residual_mm, 0.08);
}

TEST(SphereFit, SameSeedSameResult) {
  auto pts = NoisySphere({1, 2, 3}, 110.0, 5000, 0.1, 4);
  SphereFitOptions o;
  auto a = FitSphere(pts, o);
  auto b = FitSphere(pts, o);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->center, b->center);
  EXPECT_EQ(a->ransac_iterations, b->ransac_iterations);
}

TEST(SphereFit, RadiusOutsideRangeIsRefusedWithTheRadiusSeen) {
  auto pts = NoisySphere({0, 0, 0}, 0.110, 5000, 0.0, 5);  // metres given to a mm recipe
  auto fit = FitSphere(pts, SphereFitOptions{});
  ASSERT_FALSE(fit.ok());
  EXPECT_EQ(fit.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(fit.status().message().find("closest candidate radius 0.11"), absl::string_view::npos)
      << fit.status();
}

TEST(SphereFit, TooFewPoints) {
  std::vector<Eigen::Vector3f> pts(3, Eigen::Vector3f::Zero());
  EXPECT_EQ(FitSphere(pts, {}).status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST(SphereFit, InvalidOptions) {
  SphereFitOptions o;
  o.radius_max_mm = o.radius_min_mm - 1;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  o = {};
  o.confidence = 1.0;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
}

TEST(SphereFit, AlgebraicFitExactOnCleanData) {
  auto pts = NoisySphere({500, -200, 40}, 0.11, 1000, 0.0, 6);
  auto fit = FitSphereAlgebraic(pts);
  ASSERT_TRUE(fit.ok());
  EXPECT_NEAR(fit->radius_mm, 0.11, 1e-4);
}

}  // namespace
}  // namespace inkcell::scan
