// The planning stage against the simulator's ground truth: scan → plan on simulated balls of all
// three patterns, with logos and noise; the path is compared with the true groove centrelines.
#include "services/planning/core/planner.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "gtest/gtest.h"
#include "services/scan/core/scan_stage.h"
#include "sim/scan/path_truth.h"
#include "sim/scan/scan_simulator.h"

namespace inkcell::planning {
namespace {

struct PlanRun {
  sim::SimulatedScan scan;
  scan::ScanResult scanned;
  PlanResult plan;
};

PlanRun ScanAndPlan(const sim::ScanSimOptions& so, const std::string& slicer) {
  PlanRun run;
  auto s = sim::SimulateScan(so);
  EXPECT_TRUE(s.ok()) << s.status();
  run.scan = *std::move(s);
  auto sc =
      scan::RunScanStage(run.scan.cloud, scan::ScanOptions::ForRecipe(*BuiltinRecipe("size5")));
  EXPECT_TRUE(sc.ok()) << sc.status();
  run.scanned = *std::move(sc);
  PlannerOptions po = PlannerOptions::ForRecipe(*BuiltinRecipe("size5"));
  po.slicer = slicer;
  auto p = PlanInkPath(run.scanned.groove_B, run.scanned.sphere.radius_mm, po);
  EXPECT_TRUE(p.ok()) << p.status();
  if (p.ok()) run.plan = *std::move(p);
  return run;
}

sim::PathScore Evaluate(const PlanRun& run) {
  std::vector<std::vector<Eigen::Vector3d>> curves;
  std::vector<bool> closed;
  for (const InkCurve& c : run.plan.curves) {
    std::vector<Eigen::Vector3d> ps;
    for (const auto& p : c.points) ps.push_back(run.scanned.T_S_B * p);
    curves.push_back(std::move(ps));
    closed.push_back(c.closed);
  }
  return sim::ScorePath(curves, closed, run.scan.truth);
}

sim::ScanSimOptions Hard(std::uint64_t seed, sim::GroovePattern pattern) {
  sim::ScanSimOptions o;
  o.seed = seed;
  o.pattern = pattern;
  o.points = 300'000;
  o.logos = 2;
  o.logo_radius_deg = 15;  // fits inside the panels of every pattern
  o.noise_sigma_mm = 0.05;
  return o;
}

class PlannerAccuracy : public ::testing::TestWithParam<sim::GroovePattern> {};

TEST_P(PlannerAccuracy, PathFollowsTheTrueCentrelines) {
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    PlanRun run = ScanAndPlan(Hard(seed, GetParam()), "conical");
    sim::PathScore s = Evaluate(run);
    const char* name = sim::GroovePatternName(GetParam()).data();
    std::printf("%s seed %llu: curves %d/%d, rms %.3f mm, max %.3f mm, covered %.2f %%\n", name,
                static_cast<unsigned long long>(seed), s.curves, s.grooves, s.rms_mm, s.max_mm,
                100 * s.covered);
    EXPECT_EQ(s.curves, s.grooves) << name << " seed " << seed;
    EXPECT_EQ(s.distinct_grooves, s.grooves) << name << " seed " << seed;
    EXPECT_EQ(s.closed_match, s.curves) << name << " seed " << seed;
    EXPECT_LE(s.rms_mm, 0.15) << name << " seed " << seed;
    EXPECT_LE(s.max_mm, 0.5) << name << " seed " << seed;
    EXPECT_GE(s.covered, 0.99) << name << " seed " << seed;
    // The self-check must not refuse a good plan.
    EXPECT_TRUE(run.plan.complete) << name << " seed " << seed << ": "
                                   << IncompletePlanReason(run.plan, 0.99, run.scanned.T_S_B);
    // Spacing of the output points.
    for (const InkCurve& c : run.plan.curves) {
      for (std::size_t i = 1; i < c.points.size(); ++i) {
        ASSERT_LE((c.points[i] - c.points[i - 1]).norm(), 1.0) << c.name;
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Patterns, PlannerAccuracy,
                         ::testing::Values(sim::GroovePattern::kPaper,
                                           sim::GroovePattern::kEightPanel,
                                           sim::GroovePattern::kTwelvePanel),
                         [](const auto& i) { return sim::GroovePatternTestName(i.param); });

TEST(Planner, OrderFollowsThePaper) {
  PlanRun run = ScanAndPlan(Hard(5, sim::GroovePattern::kPaper), "conical");
  ASSERT_EQ(run.plan.curves.size(), 3u);
  EXPECT_EQ(run.plan.curves[0].name, "ring-1");
  EXPECT_EQ(run.plan.curves[1].name, "ring-2");
  EXPECT_EQ(run.plan.curves[2].name, "loop-1");
  // Both rings start at the +X pole point.
  for (int k = 0; k < 2; ++k) {
    const Eigen::Vector3d u = run.plan.curves[k].points.front().normalized();
    EXPECT_GT(u.x(), std::cos(1.0 * std::numbers::pi / 180.0)) << k;
  }
  ASSERT_EQ(run.plan.transitions.size(), 2u);
  EXPECT_EQ(run.plan.transitions[0].kind, TransitionKind::kContinue);
  for (const Transition& t : run.plan.transitions) {
    ASSERT_FALSE(t.speed_factor.empty());
    for (double f : t.speed_factor) EXPECT_LE(f, 1.0);
  }
}

// The seed paper's claim (§3.5.1) measured: same scans, both slicers. "raw" are the paper's path
// points (segment centroids, which collapse into the sphere on curved segments), "path" the
// final curves after our centreline fit, topology and smoothing; polar = within 30° of ±X.
TEST(Planner, ConicalVersusPlanarSlicing) {
  struct Acc {
    double raw = 0, raw_polar = 0, path = 0, path_polar = 0, polar_nodes = 0;
    int right_count = 0;
  } acc[2];
  const char* names[2] = {"conical", "planar"};
  const int runs = 3;
  for (std::uint64_t seed = 10; seed < 10 + runs; ++seed) {
    const auto so = Hard(seed, sim::GroovePattern::kPaper);
    for (int k = 0; k < 2; ++k) {
      const PlanRun run = ScanAndPlan(so, names[k]);
      const sim::PathScore path = Evaluate(run);
      std::vector<Eigen::Vector3d> raw;
      for (const LayerNode& n : run.plan.nodes) {
        if (!n.crossing && !n.bridged) raw.push_back(run.scanned.T_S_B * n.centroid);
      }
      const sim::PathScore r = sim::ScorePath({raw}, {false}, run.scan.truth);
      double polar = 0;
      for (const LayerNode& n : run.plan.nodes) {
        if (n.bridged) continue;  // not measured: continues a groove through a junction
        polar += std::abs(n.point.normalized().x()) > std::cos(30.0 * std::numbers::pi / 180.0);
      }
      acc[k].raw += r.rms_mm / runs;
      acc[k].raw_polar += r.polar_rms_mm / runs;
      acc[k].path += path.rms_mm / runs;
      acc[k].path_polar += path.polar_rms_mm / runs;
      acc[k].polar_nodes += polar / runs;
      acc[k].right_count += path.curves == path.grooves && path.distinct_grooves == path.grooves;
    }
  }
  for (int k = 0; k < 2; ++k) {
    std::printf(
        "%-7s raw centroids: rms %.3f mm, polar rms %.3f mm | path: rms %.3f mm, polar rms %.3f "
        "mm | path points within 30 deg of the poles %.0f | right curves %d/%d\n",
        names[k], acc[k].raw, acc[k].raw_polar, acc[k].path, acc[k].path_polar, acc[k].polar_nodes,
        acc[k].right_count, runs);
  }
  EXPECT_EQ(acc[0].right_count, runs);
  EXPECT_LE(acc[0].path, 0.15);
  // What the measurement shows (see the closing note of the planning issue): with the centreline
  // fit both slicers reach the same accuracy, and the raw centroids are off by the depth band
  // (~0.4 mm) for both; the difference is density: planar slabs meet the sphere at a grazing
  // angle near the poles, so they give far fewer path points there.
  EXPECT_GT(acc[0].polar_nodes, 1.5 * acc[1].polar_nodes);
}

TEST(Planner, RejectsBadInput) {
  PlannerOptions o;
  EXPECT_EQ(PlanInkPath({}, 110.0, o).status().code(), absl::StatusCode::kInvalidArgument);
  o.slicer = "spiral";
  std::vector<Eigen::Vector3f> pts(10, Eigen::Vector3f(100, 0, 0));
  EXPECT_EQ(PlanInkPath(pts, 110.0, o).status().code(), absl::StatusCode::kInvalidArgument);
  o = {};
  o.slice_step_deg = 7.0;  // does not divide 180
  EXPECT_EQ(PlanInkPath(pts, 110.0, o).status().code(), absl::StatusCode::kInvalidArgument);
  o = {};
  o.resample_mm = 2.0;
  EXPECT_EQ(PlanInkPath(pts, 110.0, o).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace inkcell::planning
