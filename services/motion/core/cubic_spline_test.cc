// The clamped cubic spline against ground truth: it reproduces a cubic polynomial exactly (with
// the true end slopes), passes through its knots, and its second derivative is continuous where
// a C¹ Hermite interpolation's jumps.
#include "services/motion/core/cubic_spline.h"

#include <cmath>
#include <vector>

#include "gtest/gtest.h"

namespace inkcell::motion {
namespace {

double Cubic(double x) { return 0.3 - 0.2 * x + 0.05 * x * x + 0.01 * x * x * x; }
double CubicSlope(double x) { return -0.2 + 0.1 * x + 0.03 * x * x; }

TEST(CubicSpline, ReproducesACubicOnUnevenKnots) {
  std::vector<double> x = {-1.0, -0.4, 0.1, 0.15, 0.9, 2.0, 2.2, 3.5};
  std::vector<double> y;
  for (double v : x) y.push_back(Cubic(v));
  const CubicSpline sp(x, y, CubicSlope(-1.0), CubicSlope(3.5));
  std::size_t hint = 0;
  for (double v = -1.0; v <= 3.5; v += 0.01) {
    EXPECT_NEAR(sp.At(v, &hint), Cubic(v), 1e-12) << v;
    EXPECT_NEAR(sp.At(v), Cubic(v), 1e-12) << v;  // no hint: the same
  }
  for (std::size_t i = 0; i < x.size(); ++i) {
    EXPECT_NEAR(sp.SecondDerivativeAtKnot(i), 0.1 + 0.06 * x[i], 1e-10) << i;
  }
  EXPECT_NEAR(sp.At(-5.0), Cubic(-1.0), 1e-12);  // clamped to the knots
  EXPECT_NEAR(sp.At(9.0), Cubic(3.5), 1e-12);
}

TEST(CubicSpline, SecondDerivativeIsContinuousAtTheKnots) {
  // Knots of a sine every 0.5: the one-sided second differences meet at every knot.
  std::vector<double> x, y;
  for (int i = 0; i <= 20; ++i) {
    x.push_back(0.5 * i);
    y.push_back(std::sin(0.3 * x.back()));
  }
  const CubicSpline sp(x, y, 0.3, 0.3 * std::cos(3.0));
  const double h = 1e-4;
  for (int i = 1; i < 20; ++i) {
    const double k = x[i];
    const double left = (sp.At(k) - 2 * sp.At(k - h) + sp.At(k - 2 * h)) / (h * h);
    const double right = (sp.At(k + 2 * h) - 2 * sp.At(k + h) + sp.At(k)) / (h * h);
    EXPECT_NEAR(left, right, 2e-3) << "knot " << i;
    EXPECT_NEAR(sp.At(k), y[i], 1e-15);
  }
}

TEST(CubicSpline, TwoKnotsAreTheHermiteCubic) {
  const CubicSpline sp({0.0, 2.0}, {1.0, 3.0}, 0.0, 0.0);
  EXPECT_NEAR(sp.At(1.0), 2.0, 1e-12);
  EXPECT_NEAR(sp.At(0.5), 1.0 + 2.0 * (3 * 0.0625 - 2 * 0.015625), 1e-12);
}

}  // namespace
}  // namespace inkcell::motion
