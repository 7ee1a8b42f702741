// Scan + plan on real ball layouts and surfaces (issue: tangent seams, junctions of four grooves,
// shallow crossings, seams side by side, pillowed / out-of-round / faceted balls, other groove
// profiles), scored against the simulator's exact centrelines, several seeds and random poses
// each; and the self-check on a ball that cannot be planned completely.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "services/planning/core/planner.h"
#include "services/planning/core/preview.h"
#include "services/scan/core/scan_stage.h"
#include "sim/scan/path_truth.h"
#include "sim/scan/scan_simulator.h"

namespace inkcell::planning {
namespace {

// `accurate`: the case meets the accuracy bar against the truth (≥ 99.5 % of the true length
// within 0.5 mm, lateral RMS ≤ 0.05 mm and max ≤ 0.3 mm, one closed curve per seam). Every case,
// accurate or not, must be safe: a plan that misses more than 2 % of the true grooves is
// refused by its own self-check, whose fraction agrees with the truth within 12 points.
struct Case {
  std::string name;
  sim::ScanSimOptions sim;
  bool accurate = false;
  int seeds = 3;
  /// No seed's lateral max may exceed this, accurate or not: where each case stands now (worst
  /// seed, with about 20 % to spare), so that a change that loses accuracy fails here.
  double max_lateral_mm = 1.0;
};

struct Outcome {
  sim::PathScore score;
  PlanResult plan;
  bool ok = false;
};

Outcome ScanAndPlan(const sim::ScanSimOptions& so) {
  Outcome out;
  absl::StatusOr<sim::SimulatedScan> s = sim::SimulateScan(so);
  EXPECT_TRUE(s.ok()) << s.status();
  if (!s.ok()) return out;
  Recipe recipe = *BuiltinRecipe("size5");
  recipe.groove_width_mm = so.groove_width_mm;
  recipe.groove_depth_mm = so.groove_depth_mm;
  absl::StatusOr<scan::ScanResult> sc =
      scan::RunScanStage(s->cloud, scan::ScanOptions::ForRecipe(recipe));
  EXPECT_TRUE(sc.ok()) << sc.status();
  if (!sc.ok()) return out;
  absl::StatusOr<PlanResult> p =
      PlanInkPath(sc->groove_B, sc->sphere.radius_mm, PlannerOptions::ForRecipe(recipe));
  EXPECT_TRUE(p.ok()) << p.status();
  if (!p.ok()) return out;
  std::vector<std::vector<Eigen::Vector3d>> curves;
  std::vector<bool> closed;
  for (const InkCurve& c : p->curves) {
    std::vector<Eigen::Vector3d> ps;
    for (const auto& q : c.points) ps.push_back(sc->T_S_B * q);
    curves.push_back(std::move(ps));
    closed.push_back(c.closed);
  }
  out.score = sim::ScorePath(curves, closed, s->truth);
  // Diagnosis: INKCELL_TEST_DEBUG_BRIDGES=1 prints each run of bridge nodes and its error.
  if (std::getenv("INKCELL_TEST_DEBUG_BRIDGES") != nullptr) {
    std::vector<std::vector<Eigen::Vector3d>> runs;
    Eigen::Vector3d last(1e9, 0, 0);
    for (const LayerNode& n : p->nodes) {
      if (!n.bridged) continue;
      if ((n.point - last).norm() > 5.0) runs.emplace_back();
      runs.back().push_back(sc->T_S_B * n.point);
      last = n.point;
    }
    for (const auto& r : runs) {
      const sim::PathScore e = sim::ScorePath({r}, {false}, s->truth);
      const Eigen::Vector3d a = sc->T_S_B.inverse() * r.front(), b = sc->T_S_B.inverse() * r.back();
      std::printf("  bridge %zu nodes (%.0f %.0f %.0f)->(%.0f %.0f %.0f): max %.2f rms %.2f mm\n",
                  r.size(), a.x(), a.y(), a.z(), b.x(), b.y(), b.z(), e.max_mm, e.rms_mm);
    }
  }
  // Analysis: INKCELL_TEST_DUMP_DIR=dir writes the path nodes, curves, groove points and true
  // centrelines (true frame B, mm) as CSV there.
  if (const char* dir = std::getenv("INKCELL_TEST_DUMP_DIR"); dir != nullptr) {
    const Eigen::Isometry3d to_true = s->truth.T_S_B.inverse() * sc->T_S_B;
    const std::string stem =
        absl::StrCat(dir, "/", sim::GroovePatternName(so.pattern), "-", so.seed, "-");
    if (FILE* f = std::fopen((stem + "nodes.csv").c_str(), "w"); f != nullptr) {
      for (const LayerNode& n : p->nodes) {
        const Eigen::Vector3d q = to_true * n.point;
        std::fprintf(f, "%.4f,%.4f,%.4f,%d,%d,%d\n", q.x(), q.y(), q.z(), n.crossing ? 1 : 0,
                     n.bridged ? 1 : 0, n.layer);
      }
      std::fclose(f);
    }
    if (FILE* f = std::fopen((stem + "curves.csv").c_str(), "w"); f != nullptr) {
      for (std::size_t i = 0; i < p->curves.size(); ++i) {
        for (const Eigen::Vector3d& x : p->curves[i].points) {
          const Eigen::Vector3d q = to_true * x;
          std::fprintf(f, "%zu,%.4f,%.4f,%.4f\n", i, q.x(), q.y(), q.z());
        }
      }
      std::fclose(f);
    }
    if (FILE* f = std::fopen((stem + "groove.csv").c_str(), "w"); f != nullptr) {
      for (const Eigen::Vector3f& x : sc->groove_B) {
        const Eigen::Vector3d q = to_true * x.cast<double>();
        std::fprintf(f, "%.3f,%.3f,%.3f\n", q.x(), q.y(), q.z());
      }
      std::fclose(f);
    }
    if (FILE* f = std::fopen((stem + "truth.csv").c_str(), "w"); f != nullptr) {
      for (std::size_t i = 0; i < s->truth.centrelines.size(); ++i) {
        for (const Eigen::Vector3d& x : s->truth.centrelines[i].points) {
          const Eigen::Vector3d q = s->truth.T_S_B.inverse() * x;
          std::fprintf(f, "%zu,%.4f,%.4f,%.4f\n", i, q.x(), q.y(), q.z());
        }
      }
      std::fclose(f);
    }
  }
  // Pictures for people: INKCELL_TEST_PREVIEW_DIR=dir writes each plan's preview there.
  if (const char* dir = std::getenv("INKCELL_TEST_PREVIEW_DIR"); dir != nullptr) {
    PreviewInput pin;
    pin.cloud_B = sc->cleaned_B;
    pin.radius_mm = sc->sphere.radius_mm;
    pin.curves = p->curves;
    pin.transitions = p->transitions;
    pin.nodes = p->nodes;
    pin.title = absl::StrCat(sim::GroovePatternName(so.pattern), " seed ", so.seed);
    (void)WritePlanPreview(
        absl::StrCat(dir, "/", sim::GroovePatternName(so.pattern), "-", so.seed, ".png"), pin, {});
  }
  out.plan = *std::move(p);
  out.ok = true;
  return out;
}

sim::ScanSimOptions Base(sim::GroovePattern pattern) {
  sim::ScanSimOptions o;
  o.pattern = pattern;
  o.points = 500'000;
  o.noise_sigma_mm = 0.03;
  return o;
}

std::vector<Case> Cases() {
  using P = sim::GroovePattern;
  std::vector<Case> cases;
  // Worst lateral max over the seeds (10 seeds in brackets, INKCELL_TEST_SEEDS=10). The seams
  // are tracked into tangent junctions on a kernel-weighted cross-section profile until the
  // other groove's valley, or another seam's bridge alongside, is within 0.3 widths. Meet the
  // bar: classic8 0.14 mm [0.14, 10 of 10], classic8-gap 0.16 [0.16], 12curved 0.08 [0.09,
  // 10 of 10; 9 of 10 before the points the outlier statistic removed linked the groove
  // network's pieces: a loop left open over 40 mm was refused], shallow 5° 0.25 [0.25, 10 of 10],
  // 8° 0.07 [0.07], 12° 0.05 [0.18], 18° 0.08 [0.08], 20° 0.04 [0.07], side-by-side 0.04 [0.07],
  // out-of-round 0.05, flat-floored 0.6 mm grooves on a pillowed ball 0.17 [0.17, 10 of 10; 0.33,
  // 9 of 10 before a path point off the curve through its neighbours was dropped], 3 mm V grooves
  // (3-D RMS 0.03 mm), 8 mm grooves 0.22 [0.22], pillowed classic ball 0.22 [0.22], faceted
  // classic ball 0.16 [0.22, 10 of 10; 0.32, 9 of 10, before a track's last floor that jumps off
  // the bridge held by the rest was dropped: a curved seam's track into its tangent junction
  // ended 0.40 mm towards the equator and the bridge started there; 18°, 20°, side-by-side and
  // curved_shallow_5 were 0.20, 0.10, 0.10 and 0.15 on 10 seeds then]. Two great circles
  // crossing at 5° (never more than 9.5 mm apart, merged for 140 mm at each crossing) are planned
  // as two grooves wherever the other lies beside one (within 13° of parallel, ≥ 0.9 widths away)
  // and bridged through the merged channel; they were refused before. A curved seam crossing ring-1
  // at 5° (curved_shallow_5) 0.10 [0.10, 10 of 10]: the merged channel's middle, a run of path
  // points along ring-1's bridge, is reflected about it onto the curved seam (0.36 [0.65, 1 of 10]
  // kept as measured, 1.03 dropped and bridged over).
  {
    Case c{"classic8", Base(P::kClassicEight)};
    c.accurate = true;
    cases.push_back(c);
  }
  {
    Case c{"classic8_gap", Base(P::kClassicEightGap)};
    c.accurate = true;
    cases.push_back(c);
  }
  {
    Case c{"twelve_curved", Base(P::kTwelveCurved)};
    c.accurate = true;
    cases.push_back(c);
  }
  for (double a : {5.0, 8.0, 12.0, 18.0, 20.0}) {
    Case c{absl::StrCat("shallow_", static_cast<int>(a)), Base(P::kShallowCrossing)};
    c.sim.crossing_deg = a;
    // 5° is the hardest (longest merged channel); the others are well within the bar on 10
    // seeds, two each keep the run short.
    if (a != 5.0) c.seeds = 2;
    c.max_lateral_mm = 0.3;
    c.accurate = true;
    cases.push_back(c);
  }
  {
    // A curved, non-planar seam crossing ring-1 at 5°: the bridge through the merged channel
    // must follow its bend, not a great circle's.
    Case c{"curved_shallow_5", Base(P::kCurvedShallowCrossing)};
    c.sim.crossing_deg = 5.0;
    c.max_lateral_mm = 0.3;
    c.accurate = true;
    cases.push_back(c);
  }
  {
    Case c{"side_by_side", Base(P::kSideBySide)};
    c.accurate = true;
    cases.push_back(c);
  }
  {
    Case c{"pillowed", Base(P::kClassicEight)};
    c.sim.pillow_mm = 1.5;
    c.accurate = true;
    cases.push_back(c);
  }
  {
    Case c{"out_of_round", Base(P::kPaper)};
    c.sim.out_of_round = 0.005;
    c.accurate = true;
    cases.push_back(c);
  }
  {
    Case c{"v_3mm", Base(P::kTwelvePanel)};
    c.sim.profile = sim::GrooveProfile::kV;
    c.sim.groove_depth_mm = 3.0;
    c.accurate = true;
    cases.push_back(c);
  }
  {
    Case c{"flat_0_6mm", Base(P::kPaper)};
    c.sim.profile = sim::GrooveProfile::kFlat;
    c.sim.groove_depth_mm = 0.6;
    c.sim.pillow_mm = 1.0;
    c.accurate = true;
    cases.push_back(c);
  }
  {
    Case c{"width_4", Base(P::kEightPanel)};
    c.sim.groove_width_mm = 4.0;
    c.sim.groove_depth_mm = 0.9;
    c.accurate = true;
    cases.push_back(c);
  }
  {
    Case c{"width_8", Base(P::kClassicEight)};
    c.sim.groove_width_mm = 8.0;
    c.sim.groove_depth_mm = 2.0;
    c.accurate = true;
    cases.push_back(c);
  }
  {
    Case c{"faceted", Base(P::kClassicEight)};
    c.sim.facet_mm = 1.5;
    c.sim.pebble_amplitude_mm = 0.0;
    c.max_lateral_mm = 0.3;
    c.accurate = true;
    cases.push_back(c);
  }
  return cases;
}

class RealLayout : public ::testing::TestWithParam<Case> {};

TEST_P(RealLayout, PathFollowsTheTrueCentrelines) {
  const Case& c = GetParam();
  // More seeds for a longer check: INKCELL_TEST_SEEDS=N.
  const char* more = std::getenv("INKCELL_TEST_SEEDS");
  const int seeds = more != nullptr ? std::max(1, std::atoi(more)) : c.seeds;
  // One seed's diagnosis: INKCELL_TEST_FIRST_SEED=K (with INKCELL_TEST_SEEDS=K: seed K alone).
  const char* first = std::getenv("INKCELL_TEST_FIRST_SEED");
  for (int seed = first != nullptr ? std::max(1, std::atoi(first)) : 1; seed <= seeds; ++seed) {
    sim::ScanSimOptions so = c.sim;
    so.seed = static_cast<std::uint64_t>(seed);
    const Outcome o = ScanAndPlan(so);
    ASSERT_TRUE(o.ok) << c.name << " seed " << seed;
    const sim::PathScore& s = o.score;
    std::printf(
        "%-14s seed %d: curves %d/%d (closed ok %d), covered %.2f %%, lateral rms %.3f max %.3f "
        "mm, rms %.3f max %.3f mm | self-check %.2f %% %s, %zu junctions\n",
        c.name.c_str(), seed, s.curves, s.grooves, s.closed_match, 100 * s.covered,
        s.lateral_rms_mm, s.lateral_max_mm, s.rms_mm, s.max_mm, 100 * o.plan.coverage.fraction,
        o.plan.complete ? "complete" : "INCOMPLETE", o.plan.junctions.size());
    if (!o.plan.coverage.uncovered.empty()) {
      const UncoveredStretch& u = o.plan.coverage.uncovered.front();
      std::printf("  largest uncovered: %s %.1f mm at B (%.1f, %.1f, %.1f); %zu in all\n",
                  u.kind.c_str(), u.length_mm, u.centre.x(), u.centre.y(), u.centre.z(),
                  o.plan.coverage.uncovered.size());
    }
    const std::string where = absl::StrCat(c.name, " seed ", seed);
    EXPECT_LE(s.lateral_max_mm, c.max_lateral_mm) << where;
    // Safety, every case: a plan called complete follows the grooves; one that misses them is
    // refused, and the self-check's estimate agrees with the truth.
    // Since the self-check measures the path against the groove's centre of symmetry
    // (off_centre), no plan called complete on 10 seeds of any case is more than 0.46 mm off.
    if (o.plan.complete) {
      EXPECT_EQ(s.curves, s.grooves) << where;
      EXPECT_LE(s.lateral_max_mm, 0.5) << where;
      EXPECT_GE(s.covered, 0.98) << where;
    }
    // Worst case seen: +11 points (classic8, 8 mm grooves), where a path gone astray in a
    // tangent junction still lies within reach of the other seam's floor.
    EXPECT_NEAR(o.plan.coverage.fraction, s.covered, 0.12) << where;
    if (!c.accurate) continue;
    EXPECT_EQ(s.curves, s.grooves) << where;
    EXPECT_EQ(s.distinct_grooves, s.grooves) << where;
    EXPECT_EQ(s.closed_match, s.curves) << where;
    EXPECT_GE(s.covered, 0.995) << where;
    EXPECT_LE(s.lateral_rms_mm, 0.05) << where;
    EXPECT_LE(s.lateral_max_mm, 0.3) << where;
    EXPECT_LE(s.max_mm, 1.0) << where;
    EXPECT_TRUE(o.plan.complete) << where << ": " << o.plan.coverage.fraction;
  }
}

INSTANTIATE_TEST_SUITE_P(Layouts, RealLayout, ::testing::ValuesIn(Cases()),
                         [](const auto& i) { return i.param.name; });

// A seam under a holder cap cannot be inked: the self-check must say so, not pass.
TEST(SelfCheck, FlagsASeamHiddenUnderAWideHolderCap) {
  sim::ScanSimOptions so = Base(sim::GroovePattern::kPaper);
  so.holder_cap_deg = 55;
  so.seed = 3;
  const Outcome o = ScanAndPlan(so);
  ASSERT_TRUE(o.ok);
  std::printf("hidden seam: covered %.2f %% of the truth; self-check %.2f %%, %zu uncovered\n",
              100 * o.score.covered, 100 * o.plan.coverage.fraction,
              o.plan.coverage.uncovered.size());
  ASSERT_LT(o.score.covered, 0.99);  // the case is really impossible
  EXPECT_FALSE(o.plan.complete);
  ASSERT_FALSE(o.plan.coverage.uncovered.empty());
  const std::string reason = IncompletePlanReason(o.plan, 0.99, Eigen::Isometry3d::Identity());
  EXPECT_NE(reason.find("minimum 99.0 %"), std::string::npos) << reason;
}

}  // namespace
}  // namespace inkcell::planning
