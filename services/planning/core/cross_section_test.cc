// CrossSection's window sums against sums over the samples themselves, and FitEvenProfile against
// a direct least-squares fit, on a seeded cross-section of a groove (random order, noise).
#include "services/planning/core/cross_section.h"

#include <cmath>
#include <random>

#include "Eigen/Dense"
#include "gtest/gtest.h"

namespace inkcell::planning {
namespace {

std::vector<std::pair<double, double>> Groove(std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-4.2, 4.2);
  std::normal_distribution<double> noise(0, 0.03);
  std::vector<std::pair<double, double>> s;
  for (int i = 0; i < 150; ++i) {
    const double d = u(rng), a = std::abs(d - 0.3);  // a U groove 6 mm wide, centred at 0.3 mm
    s.emplace_back(d, (a < 3 ? -1.2 + 0.13 * a * a : 0.0) + noise(rng));
  }
  return s;
}

TEST(CrossSection, WindowSumsAreThoseOfTheSamples) {
  const auto samples = Groove(1);
  const CrossSection section(samples);
  EXPECT_EQ(section.size(), samples.size());
  for (double c : {-1.5, -0.37, 0.0, 0.3, 1.12, 4.0}) {
    for (double h : {0.5, 2.7, 1e9}) {
      CrossSection::Sums want;
      for (const auto& [d, r] : samples) {
        if (d < c - h || d > c + h) continue;
        const double a = std::abs(d - c);
        ++want.m;
        want.left += d < c - 0.4 * h;
        want.right += d > c + 0.4 * h;
        for (int k = 0; k <= 6; ++k) want.a[k] += std::pow(a, k);
        for (int k = 0; k <= 3; ++k) want.ar[k] += std::pow(a, k) * r;
        want.rr += r * r;
      }
      const CrossSection::Sums got = section.About(c, h);
      // The sums are differences of prefix sums over every sample, expanded about c: exact to
      // a rounding error of the whole cross-section's Σ(|d| + |c|)^k, not of the window's.
      double scale[7] = {};
      for (const auto& [d, r] : samples) {
        for (int k = 0; k <= 6; ++k)
          scale[k] += std::pow(std::abs(d) + std::abs(c), k) * (1 + r * r);
      }
      EXPECT_EQ(got.m, want.m) << c << " " << h;
      EXPECT_EQ(got.left, want.left) << c << " " << h;
      EXPECT_EQ(got.right, want.right) << c << " " << h;
      for (int k = 0; k <= 6; ++k) {
        EXPECT_NEAR(got.a[k], want.a[k], 1e-13 * scale[k]) << k;
      }
      for (int k = 0; k <= 3; ++k) {
        EXPECT_NEAR(got.ar[k], want.ar[k], 1e-13 * scale[k]) << k;
      }
      EXPECT_NEAR(got.rr, want.rr, 1e-13 * scale[0]);
    }
  }
  EXPECT_EQ(CrossSection({}).About(0.0, 1.0).m, 0u);
  // Windows whose ends fall exactly on samples, with repeated offsets: both ends count.
  std::vector<std::pair<double, double>> ties;
  for (int i = 0; i < 40; ++i) ties.emplace_back(0.25 * (i / 3), 0.0);  // offsets 0..3.25, thrice
  const CrossSection tied(ties);
  for (int a = 0; a < 14; ++a) {
    for (int b = a; b < 14; ++b) {
      const double c = 0.125 * (a + b), h = 0.125 * (b - a);  // [0.25 a, 0.25 b]
      std::size_t want = 0;
      for (const auto& [d, r] : ties) want += d >= c - h && d <= c + h;
      EXPECT_EQ(tied.About(c, h).m, want) << a << " " << b;
    }
  }
}

TEST(CrossSection, EvenFitIsTheLeastSquaresFit) {
  const auto samples = Groove(2);
  const CrossSection section(samples);
  const double c = 0.25, h = 2.7;
  Eigen::MatrixXd X(0, 4);
  Eigen::VectorXd y(0);
  for (const auto& [d, r] : samples) {
    const double a = std::abs(d - c);
    if (a > h) continue;
    X.conservativeResize(X.rows() + 1, 4);
    y.conservativeResize(y.size() + 1);
    X.row(X.rows() - 1) << 1, a, a * a, a * a * a;
    y[y.size() - 1] = r;
  }
  const Eigen::Vector4d k = X.colPivHouseholderQr().solve(y);
  const EvenProfileFit fit = FitEvenProfile(section.About(c, h));
  EXPECT_NEAR(fit.k0, k[0], 1e-9);
  EXPECT_NEAR(fit.residual, (X * k - y).squaredNorm(), 1e-9);
  EXPECT_NEAR(fit.k0, -1.2, 0.05);  // the groove's floor, through the noise
  EXPECT_FALSE(std::isfinite(FitEvenProfile(CrossSection::Sums{}).residual));
}

}  // namespace
}  // namespace inkcell::planning
