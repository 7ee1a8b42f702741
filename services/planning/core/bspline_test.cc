#include "services/planning/core/bspline.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include "Eigen/Geometry"
#include "absl/strings/string_view.h"
#include "common/random.h"
#include "common/test_util.h"
#include "gtest/gtest.h"

namespace inkcell::planning {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kRadius = 108.5;  // groove ring on a size-5 ball, mm

using test::Contains;

// A circle of radius `radius` (mm) around `centre` in the plane spanned by unit vectors e1, e2.
struct Circle {
  Eigen::Vector3d centre{12.0, -30.0, 5.0};
  Eigen::Vector3d e1 = Eigen::Vector3d(1, 1, 0).normalized();
  Eigen::Vector3d e2 = Eigen::Vector3d(-1, 1, 1).normalized();
  double radius = kRadius;

  Eigen::Vector3d At(double angle) const {
    return centre + radius * (std::cos(angle) * e1 + std::sin(angle) * e2);
  }
  // Distance from p to the circle, mm.
  double Distance(const Eigen::Vector3d& p) const {
    const Eigen::Vector3d d = p - centre;
    const Eigen::Vector3d normal = e1.cross(e2);
    const double h = d.dot(normal);
    const double rho = (d - h * normal).norm();
    return std::hypot(rho - radius, h);
  }
};

// Isotropic Gaussian noise whose RMS displacement is `rms_mm` (σ = rms/√3 per axis).
Eigen::Vector3d Noise(Rng& rng, double rms_mm) {
  const double sigma = rms_mm / std::sqrt(3.0);
  return sigma * Eigen::Vector3d(rng.Gaussian(), rng.Gaussian(), rng.Gaussian());
}

// `count` samples of the circle over [a0, a1] (closed: a1 excluded), with noise.
std::vector<Eigen::Vector3d> Sample(const Circle& c, double a0, double a1, int count, bool closed,
                                    double noise_rms, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < count; ++i) {
    const double t = closed ? static_cast<double>(i) / count : static_cast<double>(i) / (count - 1);
    pts.push_back(c.At(a0 + (a1 - a0) * t) + Noise(rng, noise_rms));
  }
  return pts;
}

struct CurveError {
  double rms = 0;
  double max = 0;
};

// Deviation of the fitted curve from the true circle, over dense samples of the curve.
CurveError ErrorToCircle(const CubicBSpline& curve, const Circle& c) {
  CurveError e;
  constexpr int kSamples = 5000;
  double sum = 0;
  for (int j = 0; j <= kSamples; ++j) {
    const double d = c.Distance(curve.Evaluate(curve.domain_length() * j / kSamples));
    sum += d * d;
    e.max = std::max(e.max, d);
  }
  e.rms = std::sqrt(sum / (kSamples + 1));
  return e;
}

double RmsToCircle(const std::vector<Eigen::Vector3d>& pts, const Circle& c) {
  double sum = 0;
  for (const Eigen::Vector3d& p : pts) sum += c.Distance(p) * c.Distance(p);
  return std::sqrt(sum / pts.size());
}

TEST(BSplineOptionsTest, DefaultsAreValid) { EXPECT_TRUE(BSplineOptions().Validate().ok()); }

TEST(BSplineOptionsTest, RejectsBadFieldsNamingThem) {
  struct Case {
    BSplineOptions options;
    const char* field;
  };
  std::vector<Case> cases;
  BSplineOptions o;
  o.knot_spacing_mm = 0;
  cases.push_back({o, "knot_spacing_mm"});
  o = {};
  o.knot_spacing_mm = std::numeric_limits<double>::infinity();
  cases.push_back({o, "knot_spacing_mm"});
  o = {};
  o.smoothing = -1e-3;
  cases.push_back({o, "smoothing"});
  o = {};
  o.smoothing = std::nan("");
  cases.push_back({o, "smoothing"});
  o = {};
  o.penalty_order = 1;
  cases.push_back({o, "penalty_order"});
  o = {};
  o.min_segments = 0;
  cases.push_back({o, "min_segments"});
  for (const Case& c : cases) {
    const absl::Status s = c.options.Validate();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << c.field;
    EXPECT_TRUE(Contains(s.message(), c.field)) << s;
    // Fit reports the same error.
    const Circle circle;
    EXPECT_EQ(
        CubicBSpline::Fit(Sample(circle, 0, 1, 20, false, 0, 1), false, c.options).status().code(),
        absl::StatusCode::kInvalidArgument);
  }
}

TEST(BSplineTest, NoisyRingStaysCloseToTrueCircle) {
  // A groove ring: 200 points with 0.05 mm RMS noise.
  const Circle circle;
  const std::vector<Eigen::Vector3d> pts = Sample(circle, 0, 2 * kPi, 200, true, 0.05, 7);
  absl::StatusOr<CubicBSpline> curve = CubicBSpline::Fit(pts, true, BSplineOptions());
  ASSERT_TRUE(curve.ok()) << curve.status();
  EXPECT_TRUE(curve->closed());
  EXPECT_EQ(curve->segments(), 68);  // round(2π·108.5 / 10)
  EXPECT_EQ(curve->control_points().size(), 68u);
  EXPECT_NEAR(curve->domain_length(), 2 * kPi * kRadius, 0.5);

  const double data_rms = RmsToCircle(pts, circle);  // ≈ 0.041 (normal components only)
  const CurveError e = ErrorToCircle(*curve, circle);
  EXPECT_LT(e.rms, 0.02);
  EXPECT_LT(e.max, 0.05);            // less than the noise
  EXPECT_LT(e.rms, 0.4 * data_rms);  // smoothing removes most of the noise
  // The data scatter about the fitted curve like about the true one.
  EXPECT_NEAR(curve->RmsDeviation(pts), data_rms, 0.3 * data_rms);
  EXPECT_NEAR(curve->ArcLength(), 2 * kPi * kRadius, 0.05);
}

TEST(BSplineTest, NoiseFreeRingIsReproduced) {
  const Circle circle;
  const std::vector<Eigen::Vector3d> pts = Sample(circle, 0, 2 * kPi, 100, true, 0, 1);
  absl::StatusOr<CubicBSpline> curve = CubicBSpline::Fit(pts, true, BSplineOptions());
  ASSERT_TRUE(curve.ok()) << curve.status();
  EXPECT_LT(ErrorToCircle(*curve, circle).max, 1e-3);
  EXPECT_LT(curve->MaxDeviation(pts), 1e-3);
}

TEST(BSplineTest, BendingPenaltyShrinksTightCircles) {
  // Documented behaviour of penalty_order 2: a 50 mm circle shrinks by ≈ (ℓ/R)⁴·R = 0.08 mm;
  // the default order 4 keeps it.
  Circle circle;
  circle.radius = 50;
  const std::vector<Eigen::Vector3d> pts = Sample(circle, 0, 2 * kPi, 100, true, 0, 1);
  BSplineOptions bending;
  bending.penalty_order = 2;
  absl::StatusOr<CubicBSpline> shrunk = CubicBSpline::Fit(pts, true, bending);
  absl::StatusOr<CubicBSpline> kept = CubicBSpline::Fit(pts, true, BSplineOptions());
  ASSERT_TRUE(shrunk.ok() && kept.ok());
  EXPECT_GT(ErrorToCircle(*shrunk, circle).rms, 0.04);
  EXPECT_LT(ErrorToCircle(*shrunk, circle).rms, 0.2);
  EXPECT_LT(ErrorToCircle(*kept, circle).max, 1e-3);
}

TEST(BSplineTest, ClosedCurveIsC2AcrossTheSeam) {
  const Circle circle;
  const std::vector<Eigen::Vector3d> pts = Sample(circle, 0.3, 0.3 + 2 * kPi, 150, true, 0.05, 3);
  absl::StatusOr<CubicBSpline> curve = CubicBSpline::Fit(pts, true, BSplineOptions());
  ASSERT_TRUE(curve.ok()) << curve.status();
  const double length = curve->domain_length();
  constexpr double kEps = 1e-7;
  for (int order = 0; order <= 2; ++order) {
    const Eigen::Vector3d at_start = curve->Derivative(0.0, order);
    const Eigen::Vector3d before_end = curve->Derivative(length - kEps, order);
    const Eigen::Vector3d at_end = curve->Derivative(length, order);
    const double scale = std::max(1.0, at_start.norm());
    EXPECT_LT((at_start - before_end).norm(), 1e-6 * scale) << "order " << order;
    EXPECT_LT((at_start - at_end).norm(), 1e-12 * scale) << "order " << order;
  }
  // Unit-speed parameter and curvature 1/R at the seam.
  EXPECT_NEAR(curve->Derivative(0.0, 1).norm(), 1.0, 1e-3);
  EXPECT_NEAR(curve->Derivative(0.0, 2).norm(), 1.0 / kRadius, 1e-4);
}

TEST(BSplineTest, ClosedCurveWrapsAndOpenCurveClamps) {
  const Circle circle;
  absl::StatusOr<CubicBSpline> closed =
      CubicBSpline::Fit(Sample(circle, 0, 2 * kPi, 60, true, 0, 1), true, BSplineOptions());
  absl::StatusOr<CubicBSpline> open =
      CubicBSpline::Fit(Sample(circle, 0, 1.0, 60, false, 0, 1), false, BSplineOptions());
  ASSERT_TRUE(closed.ok() && open.ok());
  const double lc = closed->domain_length(), lo = open->domain_length();
  EXPECT_LT((closed->Evaluate(lc + 5.0) - closed->Evaluate(5.0)).norm(), 1e-9);
  EXPECT_LT((closed->Evaluate(-3.0) - closed->Evaluate(lc - 3.0)).norm(), 1e-9);
  EXPECT_LT((closed->Evaluate(3 * lc + 1.0) - closed->Evaluate(1.0)).norm(), 1e-9);
  EXPECT_EQ(open->Evaluate(-10.0), open->Evaluate(0.0));
  EXPECT_EQ(open->Evaluate(lo + 10.0), open->Evaluate(lo));
  EXPECT_TRUE(open->Evaluate(std::nan("")).allFinite());
  EXPECT_EQ(open->Derivative(1.0, 4), Eigen::Vector3d::Zero());
}

TEST(BSplineTest, NoiseFreeOpenArcEndsAtTheTrueEndPoints) {
  const Circle circle;
  const std::vector<Eigen::Vector3d> pts = Sample(circle, 0, kPi / 2, 200, false, 0, 1);
  absl::StatusOr<CubicBSpline> curve = CubicBSpline::Fit(pts, false, BSplineOptions());
  ASSERT_TRUE(curve.ok()) << curve.status();
  EXPECT_FALSE(curve->closed());
  EXPECT_LT((curve->Evaluate(0) - circle.At(0)).norm(), 0.01);
  EXPECT_LT((curve->Evaluate(curve->domain_length()) - circle.At(kPi / 2)).norm(), 0.01);
  EXPECT_LT(ErrorToCircle(*curve, circle).max, 0.01);
  // Clamped: the ends are the end control points.
  EXPECT_EQ(curve->Evaluate(0), curve->control_points().front());
  EXPECT_LT((curve->Evaluate(curve->domain_length()) - curve->control_points().back()).norm(),
            1e-9);
}

TEST(BSplineTest, BendingPenaltyWouldPullOpenEndsInwards) {
  // Why the default is not ∫‖C''‖²: its natural end condition C'' = 0 straightens the ends.
  const Circle circle;
  const std::vector<Eigen::Vector3d> pts = Sample(circle, 0, kPi / 2, 200, false, 0, 1);
  BSplineOptions bending;
  bending.penalty_order = 2;
  absl::StatusOr<CubicBSpline> curve = CubicBSpline::Fit(pts, false, bending);
  ASSERT_TRUE(curve.ok()) << curve.status();
  EXPECT_GT((curve->Evaluate(0) - circle.At(0)).norm(), 0.3);
}

TEST(BSplineTest, NoisyOpenArcEndsNearTheTrueEndPoints) {
  // 0.05 mm RMS noise. Across the curve the fit is far better than the noise. At an end, the
  // position along the curve is only known from the first (last) sample itself, so its
  // tangential noise stays; the error across the curve is smoothed away like elsewhere.
  const Circle circle;
  for (std::uint64_t seed : {11, 12, 13, 14, 15}) {
    const std::vector<Eigen::Vector3d> pts = Sample(circle, 0, kPi / 2, 200, false, 0.05, seed);
    absl::StatusOr<CubicBSpline> curve = CubicBSpline::Fit(pts, false, BSplineOptions());
    ASSERT_TRUE(curve.ok()) << curve.status();
    const CurveError e = ErrorToCircle(*curve, circle);
    EXPECT_LT(e.rms, 0.02) << seed;
    EXPECT_LT(e.max, 0.06) << seed;
    const Eigen::Vector3d start = curve->Evaluate(0);
    const Eigen::Vector3d end = curve->Evaluate(curve->domain_length());
    // (Over 300 seeds: normal error at the ends ≤ 0.042 mm, excess over the sample's own error
    // ≤ 0.024 mm, total ≤ 0.085 mm with median 0.036 mm.)
    EXPECT_LT(circle.Distance(start), 0.05) << seed;
    EXPECT_LT(circle.Distance(end), 0.05) << seed;
    EXPECT_LT((start - circle.At(0)).norm(), (pts.front() - circle.At(0)).norm() + 0.03) << seed;
    EXPECT_LT((end - circle.At(kPi / 2)).norm(), (pts.back() - circle.At(kPi / 2)).norm() + 0.03)
        << seed;
    EXPECT_LT((start - circle.At(0)).norm(), 0.1) << seed;
    EXPECT_LT((end - circle.At(kPi / 2)).norm(), 0.1) << seed;
  }
}

TEST(BSplineTest, ShortAndLongCurvesAreSmoothedAlike) {
  // Same noise level and point spacing (1 mm) on a 50 mm arc and a 700 mm open curve: the fit
  // removes a similar share of the noise on both.
  const Circle circle;
  const double short_angle = 50.0 / kRadius, long_angle = 700.0 / kRadius;
  const std::vector<Eigen::Vector3d> short_pts =
      Sample(circle, 0, short_angle, 51, false, 0.05, 21);
  const std::vector<Eigen::Vector3d> long_pts = Sample(circle, 0, long_angle, 701, false, 0.05, 22);
  absl::StatusOr<CubicBSpline> short_curve = CubicBSpline::Fit(short_pts, false, BSplineOptions());
  absl::StatusOr<CubicBSpline> long_curve = CubicBSpline::Fit(long_pts, false, BSplineOptions());
  ASSERT_TRUE(short_curve.ok() && long_curve.ok());
  EXPECT_EQ(short_curve->segments(), 5);
  EXPECT_EQ(long_curve->segments(), 70);
  const double short_ratio =
      ErrorToCircle(*short_curve, circle).rms / RmsToCircle(short_pts, circle);
  const double long_ratio = ErrorToCircle(*long_curve, circle).rms / RmsToCircle(long_pts, circle);
  EXPECT_LT(short_ratio, 0.5);
  EXPECT_LT(long_ratio, 0.5);
  EXPECT_NEAR(short_ratio, long_ratio, 0.2);
}

TEST(BSplineTest, FitIsScaleEquivariant) {
  const Circle circle;
  const std::vector<Eigen::Vector3d> pts = Sample(circle, 0, 2.0, 80, false, 0.05, 5);
  std::vector<Eigen::Vector3d> scaled;
  for (const Eigen::Vector3d& p : pts) scaled.push_back(4.0 * p);
  BSplineOptions options, scaled_options;
  scaled_options.knot_spacing_mm = 4.0 * options.knot_spacing_mm;
  absl::StatusOr<CubicBSpline> a = CubicBSpline::Fit(pts, false, options);
  absl::StatusOr<CubicBSpline> b = CubicBSpline::Fit(scaled, false, scaled_options);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->control_points().size(), b->control_points().size());
  for (std::size_t i = 0; i < a->control_points().size(); ++i) {
    EXPECT_LT((4.0 * a->control_points()[i] - b->control_points()[i]).norm(), 1e-6);
  }
}

TEST(BSplineTest, KnotVectors) {
  const Circle circle;
  absl::StatusOr<CubicBSpline> open =
      CubicBSpline::Fit(Sample(circle, 0, 1.0, 50, false, 0, 1), false, BSplineOptions());
  ASSERT_TRUE(open.ok());
  const std::vector<double> k = open->knots();
  const double length = open->domain_length();
  const int n = open->segments();
  ASSERT_EQ(k.size(), open->control_points().size() + 4);
  ASSERT_EQ(open->control_points().size(), static_cast<std::size_t>(n + 3));
  for (int j = 0; j < 4; ++j) {
    EXPECT_EQ(k[j], 0.0);
    EXPECT_EQ(k[k.size() - 1 - j], length);
  }
  for (int j = 3; j < 3 + n; ++j) EXPECT_NEAR(k[j + 1] - k[j], length / n, 1e-9);

  absl::StatusOr<CubicBSpline> closed =
      CubicBSpline::Fit(Sample(circle, 0, 2 * kPi, 50, true, 0, 1), true, BSplineOptions());
  ASSERT_TRUE(closed.ok());
  const std::vector<double> kc = closed->knots();
  const int nc = closed->segments();
  ASSERT_EQ(kc.size(), static_cast<std::size_t>(nc + 7));
  EXPECT_EQ(kc[3], 0.0);
  EXPECT_EQ(kc[3 + nc], closed->domain_length());
  for (std::size_t j = 0; j + 1 < kc.size(); ++j) {
    EXPECT_NEAR(kc[j + 1] - kc[j], closed->domain_length() / nc, 1e-9);
  }
}

TEST(BSplineTest, SegmentCount) {
  const Circle circle;
  BSplineOptions options;
  options.knot_spacing_mm = 25;
  absl::StatusOr<CubicBSpline> curve =
      CubicBSpline::Fit(Sample(circle, 0, 2 * kPi, 200, true, 0, 1), true, options);
  ASSERT_TRUE(curve.ok());
  EXPECT_EQ(curve->segments(), 27);  // round(681.7 / 25)
  options.min_segments = 40;
  curve = CubicBSpline::Fit(Sample(circle, 0, 2 * kPi, 200, true, 0, 1), true, options);
  ASSERT_TRUE(curve.ok());
  EXPECT_EQ(curve->segments(), 40);
  // At most one segment per data point.
  options = {};
  options.knot_spacing_mm = 0.1;
  curve = CubicBSpline::Fit(Sample(circle, 0, 2 * kPi, 30, true, 0, 1), true, options);
  ASSERT_TRUE(curve.ok());
  EXPECT_EQ(curve->segments(), 30);
}

void CheckResample(const CubicBSpline& curve, double max_spacing) {
  const std::vector<CurveSample> samples = curve.Resample(max_spacing);
  ASSERT_GE(samples.size(), 2u);
  const double arc = curve.ArcLength();
  const std::size_t intervals = curve.closed() ? samples.size() : samples.size() - 1;
  EXPECT_EQ(intervals, static_cast<std::size_t>(std::ceil(arc / max_spacing)));
  for (std::size_t j = 0; j < samples.size(); ++j) {
    const CurveSample& s = samples[j];
    EXPECT_LT((s.point - curve.Evaluate(s.u)).norm(), 1e-9);
    EXPECT_NEAR(s.tangent.norm(), 1.0, 1e-12);
    EXPECT_GT(s.tangent.dot(curve.Derivative(s.u).normalized()), 1.0 - 1e-12);
    if (j > 0) {
      EXPECT_GT(s.u, samples[j - 1].u);
    }
  }
  for (std::size_t j = 0; j < intervals; ++j) {
    const double d = (samples[(j + 1) % samples.size()].point - samples[j].point).norm();
    EXPECT_LE(d, max_spacing) << "interval " << j;
    EXPECT_GE(d, 0.5 * max_spacing) << "interval " << j;
  }
  EXPECT_EQ(samples.front().u, 0.0);
  if (!curve.closed()) {
    EXPECT_EQ(samples.back().u, curve.domain_length());
    EXPECT_EQ(samples.back().point, curve.Evaluate(curve.domain_length()));
  } else {
    EXPECT_LT(samples.back().u, curve.domain_length());
  }
}

TEST(BSplineTest, ResampleOpenAndClosed) {
  const Circle circle;
  absl::StatusOr<CubicBSpline> closed =
      CubicBSpline::Fit(Sample(circle, 0, 2 * kPi, 200, true, 0.05, 2), true, BSplineOptions());
  absl::StatusOr<CubicBSpline> open =
      CubicBSpline::Fit(Sample(circle, 0, 2.0, 100, false, 0.05, 3), false, BSplineOptions());
  ASSERT_TRUE(closed.ok() && open.ok());
  for (double spacing : {0.25, 1.0, 3.7, 10.0, 50.0}) {
    SCOPED_TRACE(spacing);
    CheckResample(*closed, spacing);
    CheckResample(*open, spacing);
  }
  // Evenly spaced: the spread of the spacing is tiny.
  const std::vector<CurveSample> s = closed->Resample(1.0);
  double lo = 1e9, hi = 0;
  for (std::size_t j = 0; j < s.size(); ++j) {
    const double d = (s[(j + 1) % s.size()].point - s[j].point).norm();
    lo = std::min(lo, d);
    hi = std::max(hi, d);
  }
  EXPECT_LT(hi - lo, 1e-4);
  EXPECT_TRUE(closed->Resample(0).empty());
  EXPECT_TRUE(closed->Resample(-1).empty());
  EXPECT_TRUE(closed->Resample(std::nan("")).empty());
  EXPECT_TRUE(closed->Resample(1e-12).empty());  // more than 10⁸ samples
}

TEST(BSplineTest, ResampleOfAShortOpenCurveKeepsBothEnds) {
  const std::vector<Eigen::Vector3d> pts = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}};
  absl::StatusOr<CubicBSpline> curve = CubicBSpline::Fit(pts, false, BSplineOptions());
  ASSERT_TRUE(curve.ok()) << curve.status();
  EXPECT_LT(curve->MaxDeviation(pts), 1e-6);
  const std::vector<CurveSample> s = curve->Resample(10.0);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_LT((s.front().point - pts.front()).norm(), 1e-6);
  EXPECT_LT((s.back().point - pts.back()).norm(), 1e-6);
  EXPECT_LT((s.front().tangent - Eigen::Vector3d::UnitX()).norm(), 1e-6);
}

TEST(BSplineTest, DeviationMeasures) {
  const Circle circle;
  const std::vector<Eigen::Vector3d> pts = Sample(circle, 0, 2 * kPi, 100, true, 0, 1);
  absl::StatusOr<CubicBSpline> curve = CubicBSpline::Fit(pts, true, BSplineOptions());
  ASSERT_TRUE(curve.ok());
  EXPECT_EQ(curve->MaxDeviation({}), 0.0);
  EXPECT_EQ(curve->RmsDeviation({}), 0.0);
  // Points 1 mm off the curve along the ring's plane normal, and 2 mm radially outwards.
  const Eigen::Vector3d normal = circle.e1.cross(circle.e2);
  std::vector<Eigen::Vector3d> off = {
      circle.At(0.1) + normal, circle.At(2.0) + normal,
      circle.centre + (circle.radius + 2.0) * (circle.At(4.0) - circle.centre).normalized()};
  EXPECT_NEAR(curve->MaxDeviation(off), 2.0, 1e-3);
  EXPECT_NEAR(curve->RmsDeviation(off), std::sqrt((1.0 + 1.0 + 4.0) / 3.0), 1e-3);
  const double u = curve->ClosestParameter(circle.At(kPi) + normal);
  EXPECT_NEAR(u, 0.5 * curve->domain_length(), 0.05);
}

TEST(BSplineTest, RepeatedFirstPointOfClosedCurveIsDropped) {
  const Circle circle;
  std::vector<Eigen::Vector3d> pts = Sample(circle, 0, 2 * kPi, 80, true, 0.05, 9);
  absl::StatusOr<CubicBSpline> a = CubicBSpline::Fit(pts, true, BSplineOptions());
  pts.push_back(pts.front());
  absl::StatusOr<CubicBSpline> b = CubicBSpline::Fit(pts, true, BSplineOptions());
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->domain_length(), b->domain_length());
  EXPECT_EQ(a->control_points(), b->control_points());
}

TEST(BSplineTest, MinimalInputs) {
  // 4 points (open) / 5 points (closed) are enough: the penalty fixes what the data do not.
  const Circle circle;
  absl::StatusOr<CubicBSpline> open =
      CubicBSpline::Fit(Sample(circle, 0, 0.5, 4, false, 0, 1), false, BSplineOptions());
  ASSERT_TRUE(open.ok()) << open.status();
  EXPECT_EQ(open->segments(), 4);
  EXPECT_LT(open->MaxDeviation(Sample(circle, 0, 0.5, 4, false, 0, 1)), 0.01);
  absl::StatusOr<CubicBSpline> closed =
      CubicBSpline::Fit(Sample(circle, 0, 2 * kPi, 5, true, 0, 1), true, BSplineOptions());
  ASSERT_TRUE(closed.ok()) << closed.status();
  EXPECT_EQ(closed->segments(), 5);
  // Repeated consecutive points and a plain least-squares fit.
  std::vector<Eigen::Vector3d> dup = Sample(circle, 0, 1.0, 30, false, 0, 1);
  dup.insert(dup.begin() + 10, dup[10]);
  BSplineOptions plain;
  plain.smoothing = 0;
  absl::StatusOr<CubicBSpline> c = CubicBSpline::Fit(dup, false, plain);
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_LT(c->MaxDeviation(dup), 1e-3);
}

TEST(BSplineTest, RejectsBadInput) {
  const Circle circle;
  const BSplineOptions options;
  auto code = [](const absl::StatusOr<CubicBSpline>& r) { return r.status().code(); };
  EXPECT_EQ(code(CubicBSpline::Fit({}, false, options)), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(code(CubicBSpline::Fit(Sample(circle, 0, 1, 3, false, 0, 1), false, options)),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(code(CubicBSpline::Fit(Sample(circle, 0, 6, 4, true, 0, 1), true, options)),
            absl::StatusCode::kInvalidArgument);
  // 5 points of which the last repeats the first: only 4 distinct.
  std::vector<Eigen::Vector3d> repeated = Sample(circle, 0, 2 * kPi, 4, true, 0, 1);
  repeated.push_back(repeated.front());
  absl::StatusOr<CubicBSpline> r = CubicBSpline::Fit(repeated, true, options);
  EXPECT_EQ(code(r), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(r.status().message(), "repeated")) << r.status();

  std::vector<Eigen::Vector3d> bad = Sample(circle, 0, 1, 10, false, 0, 1);
  bad[6].y() = std::numeric_limits<double>::quiet_NaN();
  r = CubicBSpline::Fit(bad, false, options);
  EXPECT_EQ(code(r), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(r.status().message(), "point 6")) << r.status();
  bad[6].y() = std::numeric_limits<double>::infinity();
  EXPECT_EQ(code(CubicBSpline::Fit(bad, true, options)), absl::StatusCode::kInvalidArgument);

  const std::vector<Eigen::Vector3d> same(12, Eigen::Vector3d(1, 2, 3));
  r = CubicBSpline::Fit(same, false, options);
  EXPECT_EQ(code(r), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(r.status().message(), "coincide")) << r.status();
  EXPECT_EQ(code(CubicBSpline::Fit(same, true, options)), absl::StatusCode::kInvalidArgument);
}

TEST(BSplineTest, Deterministic) {
  const Circle circle;
  const std::vector<Eigen::Vector3d> pts = Sample(circle, 0, 2 * kPi, 200, true, 0.05, 4);
  absl::StatusOr<CubicBSpline> a = CubicBSpline::Fit(pts, true, BSplineOptions());
  absl::StatusOr<CubicBSpline> b = CubicBSpline::Fit(pts, true, BSplineOptions());
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->control_points(), b->control_points());
  EXPECT_EQ(a->knots(), b->knots());
  const std::vector<CurveSample> sa = a->Resample(2.0), sb = b->Resample(2.0);
  ASSERT_EQ(sa.size(), sb.size());
  for (std::size_t i = 0; i < sa.size(); ++i) {
    EXPECT_EQ(sa[i].u, sb[i].u);
    EXPECT_EQ(sa[i].point, sb[i].point);
  }
  // Same seed ⇒ same data.
  EXPECT_EQ(Sample(circle, 0, 1, 10, false, 0.05, 4), Sample(circle, 0, 1, 10, false, 0.05, 4));
}

}  // namespace
}  // namespace inkcell::planning
