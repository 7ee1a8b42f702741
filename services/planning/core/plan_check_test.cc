// The plan's self-check on hand-made groove networks: an inked ring with a valley beside it,
// detached or connected, short or long.
#include "services/planning/core/plan_check.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include "gtest/gtest.h"

namespace inkcell::planning {
namespace {

constexpr double kR = 110.0;    // ball radius, mm
constexpr double kW = 6.0;      // groove width, mm
constexpr double kDepth = 1.5;  // groove depth, mm
constexpr double kStep = 0.3;   // sampling of the groove points, mm

Eigen::Vector3d OnSphere(double lon, double lat, double r) {
  return r * Eigen::Vector3d(std::cos(lat) * std::cos(lon), std::cos(lat) * std::sin(lon),
                             std::sin(lat));
}

// U-shaped groove points along the parallel at latitude `lat` (rad) from longitude lon0 over
// `length_mm`, `width_mm` wide and `depth_mm` deep.
void AddGroove(std::vector<Eigen::Vector3f>* pts, double lat, double lon0, double length_mm,
               double width_mm, double depth_mm) {
  const double rho = kR * std::cos(lat);  // radius of the parallel
  for (double s = 0; s <= length_mm; s += kStep) {
    for (double d = -0.5 * width_mm; d <= 0.5 * width_mm; d += kStep) {
      const double u = d / (0.5 * width_mm);
      const double r = kR - depth_mm * (1.0 - u * u);
      pts->push_back(OnSphere(lon0 + s / rho, lat + d / kR, r).cast<float>());
    }
  }
}

// Groove points along the meridian at longitude `lon` from latitude lat0 upwards.
void AddMeridianGroove(std::vector<Eigen::Vector3f>* pts, double lon, double lat0,
                       double length_mm) {
  for (double s = 0; s <= length_mm; s += kStep) {
    for (double d = -0.5 * kW; d <= 0.5 * kW; d += kStep) {
      const double u = d / (0.5 * kW);
      const double r = kR - kDepth * (1.0 - u * u);
      pts->push_back(OnSphere(lon + d / kR, lat0 + s / kR, r).cast<float>());
    }
  }
}

// The equator inked on its floor, as one closed curve with 0.5 mm spacing.
InkCurve EquatorCurve() {
  InkCurve c;
  c.closed = true;
  const int n = static_cast<int>(2 * std::numbers::pi * kR / 0.5);
  for (int i = 0; i < n; ++i) {
    const double lon = 2 * std::numbers::pi * i / n;
    c.points.push_back(OnSphere(lon, 0, kR - kDepth));
    c.normals.push_back(OnSphere(lon, 0, 1));
    c.tangents.push_back(Eigen::Vector3d(-std::sin(lon), std::cos(lon), 0));
  }
  return c;
}

CoverageOptions Options() {
  CoverageOptions o;
  o.groove_width_mm = kW;
  return o;
}

std::vector<Eigen::Vector3f> Equator() {
  std::vector<Eigen::Vector3f> pts;
  AddGroove(&pts, 0, 0, 2 * std::numbers::pi * kR, kW, kDepth);
  return pts;
}

TEST(PlanCheck, InkedRingIsComplete) {
  const PlanCoverage c = MeasureCoverage(Equator(), {EquatorCurve()}, Options());
  EXPECT_GT(c.fraction, 0.999);
  EXPECT_TRUE(c.uncovered.empty());
  EXPECT_TRUE(c.detached.empty());
  EXPECT_TRUE(CoverageComplete(c, 0.99));
}

TEST(PlanCheck, ShortValleyApartFromTheNetworkIsDetachedNotMissed) {
  // A sunk sliver of panel 30° up: 22 mm long, 9 mm wide, 0.8 mm deep, touching no groove.
  std::vector<Eigen::Vector3f> pts = Equator();
  AddGroove(&pts, 30 * std::numbers::pi / 180, 1.0, 22.0, 9.0, 0.8);
  const PlanCoverage c = MeasureCoverage(pts, {EquatorCurve()}, Options());
  EXPECT_GT(c.fraction, 0.999);
  EXPECT_TRUE(c.uncovered.empty());
  ASSERT_EQ(c.detached.size(), 1u);
  EXPECT_EQ(c.detached[0].kind, "detached");
  EXPECT_NEAR(c.detached[0].length_mm, 22.0, 2.0);
  EXPECT_NEAR(c.detached[0].centre.z(), kR * std::sin(30 * std::numbers::pi / 180), 2.0);
  EXPECT_TRUE(CoverageComplete(c, 0.99));

  // Counted when the option is off.
  CoverageOptions o = Options();
  o.max_detached_mm = 0;
  const PlanCoverage all = MeasureCoverage(pts, {EquatorCurve()}, o);
  EXPECT_TRUE(all.detached.empty());
  ASSERT_EQ(all.uncovered.size(), 1u);
  EXPECT_EQ(all.uncovered[0].kind, "groove");
  EXPECT_LT(all.fraction, 0.98);
}

TEST(PlanCheck, LongGrooveApartFromTheNetworkIsMissed) {
  // 80 mm of groove nobody inked is longer than any sunk sliver: a seam, counted.
  std::vector<Eigen::Vector3f> pts = Equator();
  AddGroove(&pts, 30 * std::numbers::pi / 180, 1.0, 80.0, kW, kDepth);
  const PlanCoverage c = MeasureCoverage(pts, {EquatorCurve()}, Options());
  EXPECT_TRUE(c.detached.empty());
  ASSERT_EQ(c.uncovered.size(), 1u);
  EXPECT_NEAR(c.uncovered[0].length_mm, 80.0, 3.0);
  EXPECT_LT(c.fraction, 0.92);
  EXPECT_FALSE(CoverageComplete(c, 0.99));
}

TEST(PlanCheck, ShortBranchConnectedToTheNetworkIsMissed) {
  // 20 mm of groove leaving the inked ring and not inked: part of the network, counted.
  std::vector<Eigen::Vector3f> pts = Equator();
  AddMeridianGroove(&pts, 2.0, 0.0, 20.0);
  const PlanCoverage c = MeasureCoverage(pts, {EquatorCurve()}, Options());
  EXPECT_TRUE(c.detached.empty());
  ASSERT_FALSE(c.uncovered.empty());
  EXPECT_EQ(c.uncovered[0].kind, "groove");
  EXPECT_GT(c.uncovered[0].length_mm, 12.0);
  EXPECT_FALSE(CoverageComplete(c, 0.99));
}

TEST(PlanCheck, CurveBesideItsFloorIsOffFloor) {
  // 25 mm of the curve 1 mm up the wall: inked beside the floor, within reach of it.
  InkCurve c = EquatorCurve();
  for (std::size_t i = 0; i < c.points.size(); ++i) {
    const double lon =
        2 * std::numbers::pi * static_cast<double>(i) / static_cast<double>(c.points.size());
    if (lon > 0.5 && lon < 0.5 + 25.0 / kR) c.points[i] = OnSphere(lon, 1.0 / kR, kR - kDepth);
  }
  const PlanCoverage cov = MeasureCoverage(Equator(), {c}, Options());
  ASSERT_FALSE(cov.uncovered.empty());
  EXPECT_EQ(cov.uncovered[0].kind, "off_floor");
  EXPECT_NEAR(cov.uncovered[0].length_mm, 25.0, 5.0);
  EXPECT_NEAR(cov.uncovered[0].centre.y(), kR * std::sin(0.5 + 12.5 / kR), 5.0);
  EXPECT_FALSE(CoverageComplete(cov, 0.99));
}

// A flat-floored groove along the equator: a 0.6 mm deep floor 0.2 widths wide, cos² walls to
// the surface, no deepest line anywhere on the floor. (Narrower than the simulator's half-width
// floor, so that a path 0.6 mm aside still reaches all of it and only the walls can tell.)
std::vector<Eigen::Vector3f> FlatEquator() {
  constexpr double kFlatDepth = 0.6;
  std::vector<Eigen::Vector3f> pts;
  for (double s = 0; s <= 2 * std::numbers::pi * kR; s += kStep) {
    for (double d = -0.5 * kW; d <= 0.5 * kW; d += kStep) {
      const double wall = std::max(0.0, std::abs(d) - 0.1 * kW) / (0.8 * kW);
      const double c = std::cos(std::numbers::pi * wall);
      pts.push_back(OnSphere(s / kR, d / kR, kR - kFlatDepth * c * c).cast<float>());
    }
  }
  return pts;
}

// The equator curve with `length_mm` of it from longitude 0.5 moved `offset_mm` sideways.
InkCurve EquatorWithDetour(double offset_mm, double length_mm, double radius) {
  InkCurve c = EquatorCurve();
  for (std::size_t i = 0; i < c.points.size(); ++i) {
    const double lon =
        2 * std::numbers::pi * static_cast<double>(i) / static_cast<double>(c.points.size());
    c.points[i] = OnSphere(lon, 0, radius);
    if (lon > 0.5 && lon < 0.5 + length_mm / kR)
      c.points[i] = OnSphere(lon, offset_mm / kR, radius);
  }
  return c;
}

TEST(PlanCheck, CurveOnAFlatFloorsCentreIsComplete) {
  const std::vector<Eigen::Vector3f> pts = FlatEquator();
  const PlanCoverage c = MeasureCoverage(pts, {EquatorWithDetour(0.2, 30.0, kR - 0.6)}, Options());
  EXPECT_GT(c.fraction, 0.999);
  for (const auto& u : c.uncovered)
    ADD_FAILURE() << u.kind << " " << u.length_mm << " at " << u.centre.transpose();
  EXPECT_TRUE(CoverageComplete(c, 0.99));
}

TEST(PlanCheck, CurveOffAFlatFloorsCentreIsOffCentre) {
  // 30 mm of the curve 0.6 mm off the middle of a flat floor: still on the floor, but off the
  // centre of the walls. (The floor test and the fraction catch a few mm of its ends here too.)
  const std::vector<Eigen::Vector3f> pts = FlatEquator();
  const InkCurve detour = EquatorWithDetour(0.6, 30.0, kR - 0.6);
  const PlanCoverage c = MeasureCoverage(pts, {detour}, Options());
  double off_centre = 0;
  for (const UncoveredStretch& u : c.uncovered) {
    if (u.kind != "off_centre") continue;
    off_centre += u.length_mm;
    EXPECT_NEAR(u.centre.y(), kR * std::sin(0.5 + 15.0 / kR), 16.0);
  }
  EXPECT_GT(off_centre, 15.0);
  EXPECT_LT(off_centre, 35.0);
  EXPECT_FALSE(CoverageComplete(c, 0.99));

  // Not judged when the option is off.
  CoverageOptions o = Options();
  o.centre_search_mm = 0;
  for (const UncoveredStretch& u : MeasureCoverage(pts, {detour}, o).uncovered) {
    EXPECT_NE(u.kind, "off_centre");
  }
}

}  // namespace
}  // namespace inkcell::planning
