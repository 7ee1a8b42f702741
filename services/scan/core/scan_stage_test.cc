// The scan stage against the simulator's ground truth: many seeds, poses and the hard cases.
#include "services/scan/core/scan_stage.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "gtest/gtest.h"
#include "sim/scan/scan_simulator.h"

namespace inkcell::scan {
namespace {

struct Errors {
  double center_mm;
  double radius_mm;
  double polar_axis_deg;
};

sim::SimulatedScan Simulate(sim::ScanSimOptions o) {
  auto s = sim::SimulateScan(o);
  EXPECT_TRUE(s.ok()) << s.status();
  return *std::move(s);
}

Errors Compare(const ScanResult& r, const sim::ScanTruth& t) {
  const Eigen::Vector3d x_true = t.T_S_B.linear().col(0);
  const Eigen::Vector3d x_est = r.T_S_B.linear().col(0);
  const double c = std::min(1.0, std::abs(x_true.dot(x_est)));
  return {(r.sphere.center - t.center_mm).norm(), std::abs(r.sphere.radius_mm - t.radius_mm),
          std::acos(c) * 180.0 / std::numbers::pi};
}

ScanOptions OptionsFor(const char* recipe) {
  return ScanOptions::ForRecipe(*BuiltinRecipe(recipe));
}

TEST(ScanStage, ManySeedsMeetTheAccuracyGoals) {
  std::vector<double> centre;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    sim::ScanSimOptions o;
    o.seed = seed;
    o.points = 250'000;
    o.logos = static_cast<int>(seed % 3);
    o.noise_sigma_mm = 0.05;
    o.pattern = static_cast<sim::GroovePattern>(seed % 3);
    o.logo_radius_deg = 15;  // the 8- and 12-panel balls' panels are too small for 22°
    sim::SimulatedScan s = Simulate(o);
    auto r = RunScanStage(s.cloud, OptionsFor("size5"));
    ASSERT_TRUE(r.ok()) << "seed " << seed << ": " << r.status();
    Errors e = Compare(*r, s.truth);
    EXPECT_LE(e.center_mm, 0.05) << "seed " << seed;
    EXPECT_LE(e.radius_mm, 0.1) << "seed " << seed;
    EXPECT_LE(e.polar_axis_deg, 0.2) << "seed " << seed;
    EXPECT_EQ(r->frame.chosen.method, FrameMethod::kRings) << "seed " << seed;
    EXPECT_NEAR(r->frame.ring_angle_deg, 90.0, 0.5) << "seed " << seed;
    centre.push_back(e.center_mm);
    std::printf("seed %llu %s logos %d: centre %.4f mm, radius %.4f mm, polar axis %.4f deg\n",
                static_cast<unsigned long long>(seed), sim::GroovePatternName(o.pattern).data(),
                o.logos, e.center_mm, e.radius_mm, e.polar_axis_deg);
  }
  std::sort(centre.begin(), centre.end());
  EXPECT_LE(centre[centre.size() / 2], 0.02);
}

struct HardCase {
  const char* name;
  void (*apply)(sim::ScanSimOptions&);
  const char* recipe;
};

class ScanStageHard : public ::testing::TestWithParam<HardCase> {};

TEST_P(ScanStageHard, MeetsTheAccuracyGoals) {
  const HardCase& hc = GetParam();
  for (std::uint64_t seed : {11u, 12u}) {
    sim::ScanSimOptions o;
    o.seed = seed;
    o.points = 250'000;
    hc.apply(o);
    sim::SimulatedScan s = Simulate(o);
    auto r = RunScanStage(s.cloud, OptionsFor(hc.recipe));
    ASSERT_TRUE(r.ok()) << hc.name << " seed " << seed << ": " << r.status();
    Errors e = Compare(*r, s.truth);
    std::printf("%s seed %llu: centre %.4f mm (RANSAC alone %.4f), radius %.4f mm, axis %.4f deg\n",
                hc.name, static_cast<unsigned long long>(seed), e.center_mm,
                (r->sphere.ransac_center - s.truth.center_mm).norm(), e.radius_mm,
                e.polar_axis_deg);
    EXPECT_LE(e.center_mm, 0.05) << hc.name << " seed " << seed;
    EXPECT_LE(e.radius_mm, 0.1) << hc.name << " seed " << seed;
    EXPECT_LE(e.polar_axis_deg, 0.2) << hc.name << " seed " << seed;
  }
}

INSTANTIATE_TEST_SUITE_P(
    Cases, ScanStageHard,
    ::testing::Values(
        HardCase{"logos", [](sim::ScanSimOptions& o) { o.logos = 3; }, "size5"},
        HardCase{"holder_cap", [](sim::ScanSimOptions& o) { o.holder_cap_deg = 35; }, "size5"},
        HardCase{"one_sided", [](sim::ScanSimOptions& o) { o.one_sided = true; }, "size5"},
        HardCase{"outliers_5pct",
                 [](sim::ScanSimOptions& o) {
                   o.outlier_fraction = 0.05;
                   o.floating_blobs = 3;
                 },
                 "size5"},
        HardCase{"noise_0_08", [](sim::ScanSimOptions& o) { o.noise_sigma_mm = 0.08; }, "size5"},
        HardCase{"size7", [](sim::ScanSimOptions& o) { o.radius_mm = 121.5; }, "size7"},
        HardCase{"metres", [](sim::ScanSimOptions& o) { o.metres = true; }, "size5"},
        HardCase{"eight_panel",
                 [](sim::ScanSimOptions& o) { o.pattern = sim::GroovePattern::kEightPanel; },
                 "size5"},
        HardCase{"twelve_panel_all_hard",
                 [](sim::ScanSimOptions& o) {
                   o.pattern = sim::GroovePattern::kTwelvePanel;
                   o.logos = 2;
                   o.logo_radius_deg = 15;
                   o.noise_sigma_mm = 0.08;
                   o.outlier_fraction = 0.05;
                 },
                 "size5"}),
    [](const ::testing::TestParamInfo<HardCase>& i) { return std::string(i.param.name); });

// The seed paper's finding (§3.4.1): with logo holes the centroid-based origin drifts by
// millimetres, the sphere-fit origin does not.
TEST(ScanStage, CentroidDriftsWithLogosSphereFitDoesNot) {
  sim::ScanSimOptions o;
  o.seed = 21;
  o.points = 250'000;
  o.logos = 2;
  o.logo_radius_deg = 25;
  sim::SimulatedScan s = Simulate(o);
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : s.cloud.points) centroid += p.cast<double>();
  centroid /= static_cast<double>(s.cloud.size());
  const double drift = (centroid - s.truth.center_mm).norm();
  auto r = RunScanStage(s.cloud, OptionsFor("size5"));
  ASSERT_TRUE(r.ok()) << r.status();
  const double fit_error = (r->sphere.center - s.truth.center_mm).norm();
  EXPECT_GT(drift, 2.0);
  EXPECT_LE(fit_error, 0.02);
  std::printf("centroid drift %.2f mm, sphere-fit error %.4f mm\n", drift, fit_error);
}

TEST(ScanStage, RefinementBeatsRansacAlone) {
  double ransac = 0, refined = 0;
  for (std::uint64_t seed = 30; seed < 34; ++seed) {
    sim::ScanSimOptions o;
    o.seed = seed;
    o.points = 250'000;
    o.logos = 2;
    o.noise_sigma_mm = 0.08;
    sim::SimulatedScan s = Simulate(o);
    auto r = RunScanStage(s.cloud, OptionsFor("size5"));
    ASSERT_TRUE(r.ok()) << r.status();
    ransac += (r->sphere.ransac_center - s.truth.center_mm).norm();
    refined += (r->sphere.center - s.truth.center_mm).norm();
  }
  EXPECT_LT(refined, 0.5 * ransac);
}

TEST(ScanStage, WrongRecipeNamesTheRadiusSeen) {
  sim::ScanSimOptions o;
  o.points = 50'000;
  sim::SimulatedScan s = Simulate(o);
  auto r = RunScanStage(s.cloud, OptionsFor("size7"));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(r.status().message().find("the points fit a sphere of radius 110."),
            absl::string_view::npos)
      << r.status();
}

TEST(ScanStage, MetresGivenAsMillimetresIsRefused) {
  sim::ScanSimOptions o;
  o.points = 50'000;
  o.metres = true;
  sim::SimulatedScan s = Simulate(o);
  ScanOptions opt = OptionsFor("size5");
  opt.units = Units::kMillimetres;
  auto r = RunScanStage(s.cloud, opt);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(r.status().message().find("wrong units"), absl::string_view::npos) << r.status();
  opt.units = Units::kAuto;
  auto a = RunScanStage(s.cloud, opt);
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->units_detected, Units::kMetres);
  EXPECT_DOUBLE_EQ(a->scale_to_mm, 1000.0);
}

TEST(ScanStage, BadInput) {
  PointCloud tiny;
  tiny.points.assign(10, Eigen::Vector3f(1, 2, 3));
  EXPECT_EQ(RunScanStage(tiny, {}).status().code(), absl::StatusCode::kInvalidArgument);
  sim::ScanSimOptions o;
  o.points = 5000;
  sim::SimulatedScan s = Simulate(o);
  s.cloud.points[17].y() = std::nanf("");
  auto r = RunScanStage(s.cloud, {});
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("point 17"), absl::string_view::npos);
  ScanOptions bad;
  bad.voxel.leaf_mm = -1;
  EXPECT_EQ(RunScanStage(s.cloud, bad).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ScanStage, Deterministic) {
  sim::ScanSimOptions o;
  o.points = 100'000;
  sim::SimulatedScan s = Simulate(o);
  auto a = RunScanStage(s.cloud, {});
  auto b = RunScanStage(s.cloud, {});
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->sphere.center, b->sphere.center);
  EXPECT_EQ(a->T_S_B.matrix(), b->T_S_B.matrix());
  EXPECT_EQ(a->groove_B.size(), b->groove_B.size());
}

}  // namespace
}  // namespace inkcell::scan
