// The motion planner on simulated balls in the default cell: the sampled trajectory is checked by
// forward kinematics and finite differences, not by trusting the planner's own numbers. The limit
// checks run on the samples as traj.csv carries them to the executor (written and read back).
#include "services/motion/core/motion_planner.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <numbers>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "gtest/gtest.h"
#include "services/motion/core/fcl_collision_checker.h"
#include "services/planning/core/planner.h"
#include "services/scan/core/scan_stage.h"
#include "sim/scan/scan_simulator.h"

namespace inkcell::motion {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// traj.csv writes angles with 9 decimals (trajectory.h): each is off by at most 0.5e-9 rad, so
// the third difference over one cycle — |1| + |3| + |3| + |1| = 8 samples' worth — is off by at
// most 4e-9 rad / dt³ = 4 rad/s³ at 1 ms, under 1 % of the default jerk limits (500 rad/s³).
// That is why jerk is checked over one cycle: a wider window w would also average away an
// acceleration step (it reads Δa as at most Δa / w), which one cycle shows at Δa / (2 dt) or
// more (trajectory_test.cc checks both on the file).
constexpr double kCsvAngleQuantumRad = 1e-9;
double CsvJerkNoise(double dt) { return 8 * 0.5 * kCsvAngleQuantumRad / (dt * dt * dt); }

// The trajectory as the executor gets it: written to traj.csv and read back.
Trajectory ThroughCsv(const Trajectory& traj, const std::string& name) {
  const std::string path =
      absl::StrCat(::testing::TempDir(), "/motion_planner_test_", name, ".csv");
  const absl::Status w = WriteTrajectoryCsv(path, traj);
  EXPECT_TRUE(w.ok()) << w;
  auto back = ReadTrajectoryCsv(path, {});
  EXPECT_TRUE(back.ok()) << back.status();
  std::filesystem::remove(path);
  return back.ok() ? *back : Trajectory{};
}

// Per axis the largest |finite difference| of the samples: velocity over one cycle,
// acceleration and jerk as the second and third differences over one cycle each.
struct Peaks {
  std::array<double, kAxes> vel{}, acc{}, jerk{};
  std::array<double, kAxes> jerk_t{};  // when the jerk peaked, s
};
Peaks FiniteDifferencePeaks(const Trajectory& traj) {
  Peaks p;
  const auto& q = traj.samples;
  const double dt = traj.cycle_s;
  for (std::size_t k = 1; k < q.size(); ++k) {
    for (int j = 0; j < kAxes; ++j) {
      p.vel[j] = std::max(p.vel[j], std::abs(q[k].q[j] - q[k - 1].q[j]) / dt);
      if (k + 1 < q.size()) {
        p.acc[j] =
            std::max(p.acc[j], std::abs(q[k + 1].q[j] - 2 * q[k].q[j] + q[k - 1].q[j]) / (dt * dt));
      }
      if (k + 2 < q.size()) {
        const double jk =
            std::abs(q[k + 2].q[j] - 3 * q[k + 1].q[j] + 3 * q[k].q[j] - q[k - 1].q[j]) /
            (dt * dt * dt);
        if (jk > p.jerk[j]) {
          p.jerk[j] = jk;
          p.jerk_t[j] = q[k].t;
        }
      }
    }
  }
  return p;
}

// Simulates a ball on the default cell's holder (random orientation), scans and plans.
absl::StatusOr<MotionInput> InputFor(const Cell& cell, std::uint64_t seed,
                                     sim::GroovePattern pattern) {
  sim::ScanSimOptions so;
  so.seed = seed;
  so.pattern = pattern;
  so.points = 200'000;
  so.random_pose = false;
  so.random_rotation = true;
  so.clamp_axis_S = sim::kCellClampAxisS;  // clamped in the default cell's gripper on panels
  so.noise_sigma_mm = 0.05;
  auto scan_sim = sim::SimulateScan(so);
  if (!scan_sim.ok()) return scan_sim.status();
  const Recipe recipe = *BuiltinRecipe("size5");
  auto scanned = scan::RunScanStage(scan_sim->cloud, scan::ScanOptions::ForRecipe(recipe));
  if (!scanned.ok()) return scanned.status();
  auto plan = planning::PlanInkPath(scanned->groove_B, scanned->sphere.radius_mm,
                                    planning::PlannerOptions::ForRecipe(recipe));
  if (!plan.ok()) return plan.status();
  return MotionInputFromBallFrame(cell, plan->curves, plan->transitions, scanned->T_S_B,
                                  cell.T_W_S);
}

// Distance from q to the polyline through the path samples near index `hint`.
double DistanceToPath(const std::vector<PathSample>& path, const Eigen::Vector3d& q,
                      std::size_t* hint) {
  double best = 1e300;
  std::size_t best_i = *hint;
  const std::size_t lo = *hint > 40 ? *hint - 40 : 0, hi = std::min(path.size() - 1, *hint + 400);
  for (std::size_t i = lo; i < hi; ++i) {
    const Eigen::Vector3d a = path[i].p_B, b = path[i + 1].p_B;
    const Eigen::Vector3d ab = b - a;
    const double t = std::clamp((q - a).dot(ab) / std::max(ab.squaredNorm(), 1e-12), 0.0, 1.0);
    const double d = (a + t * ab - q).norm();
    if (d < best) {
      best = d;
      best_i = i;
    }
  }
  *hint = best_i;
  return best;
}

class MotionPlannerTest : public ::testing::TestWithParam<sim::GroovePattern> {};

TEST_P(MotionPlannerTest, TrajectoryFollowsThePathWithinEveryLimit) {
  const Cell cell = DefaultCell();
  auto input = InputFor(cell, 3, GetParam());
  ASSERT_TRUE(input.ok()) << input.status();
  MotionOptions options;
  auto r = PlanMotion(cell, *input, options);
  ASSERT_TRUE(r.ok()) << r.status();
  const Trajectory& traj = r->trajectory;
  ASSERT_GT(traj.samples.size(), 1000u);
  const Kinematics kin(cell.robot);
  const double dt = traj.cycle_s;

  // Every joint's velocity, acceleration and jerk limit, by finite differences of the samples
  // read back from traj.csv; the file's rounding is allowed for (see CsvJerkNoise).
  const std::string name(sim::GroovePatternName(GetParam()));
  const Peaks csv = FiniteDifferencePeaks(ThroughCsv(traj, name));
  const double noise = CsvJerkNoise(dt);
  std::string jerks;
  for (int j = 0; j < kAxes; ++j) {
    ASSERT_LT(noise, 0.01 * cell.limits.jerk[j]);  // the window is one the file cannot fake
    EXPECT_LE(csv.vel[j], cell.limits.vel[j] * (1 + 1e-6)) << "q" << j + 1;
    EXPECT_LE(csv.acc[j], cell.limits.acc[j] + 4 * 0.5e-9 / (dt * dt)) << "q" << j + 1;
    EXPECT_LE(csv.jerk[j], cell.limits.jerk[j] + noise)
        << "q" << j + 1 << " at t = " << csv.jerk_t[j] << " s";
    jerks += absl::StrFormat(" q%d %.0f", j + 1, csv.jerk[j]);
  }

  // Joint limits by finite differences of the samples.
  double worst_vel = 0, worst_acc = 0, worst_acc_at = 0;
  int worst_acc_axis = -1;
  for (std::size_t k = 1; k < traj.samples.size(); ++k) {
    for (int j = 0; j < 7; ++j) {
      const double qk = traj.samples[k].q[j];
      EXPECT_GE(qk, cell.limits.pos_min[j]);
      EXPECT_LE(qk, cell.limits.pos_max[j]);
      worst_vel =
          std::max(worst_vel, std::abs(qk - traj.samples[k - 1].q[j]) / dt / cell.limits.vel[j]);
      if (k + 1 < traj.samples.size()) {
        const double a = (traj.samples[k + 1].q[j] - 2 * qk + traj.samples[k - 1].q[j]) / (dt * dt);
        if (std::abs(a) / cell.limits.acc[j] > worst_acc) {
          worst_acc = std::abs(a) / cell.limits.acc[j];
          worst_acc_at = traj.samples[k].t;
          worst_acc_axis = j;
        }
      }
    }
  }
  EXPECT_LE(worst_vel, 1.0);
  {
    std::size_t i = 0;
    while (i + 2 < r->path.size() && r->path[i + 1].t_s <= worst_acc_at) ++i;
    EXPECT_LE(worst_acc, 1.0) << "axis q" << worst_acc_axis + 1 << " at t = " << worst_acc_at
                              << " s = " << r->path[i].s_mm << " v = " << r->path[i].v << " ink "
                              << r->path[i].ink << " limited " << r->path[i].limited;
  }

  // Pen tip on the path, pen along the normal, speed on the curves.
  std::size_t hint = 0, seg = 0;
  double worst_pos = 0, worst_angle = 0, worst_speed = 0;
  std::size_t speed_checked = 0;
  Eigen::Vector3d prev_B = Eigen::Vector3d::Zero();
  // The path's samples: after the move from the park pose, before the move back to it.
  const auto k0 = static_cast<std::size_t>(std::lround(r->report.park_in_s / dt));
  const std::size_t k1 =
      traj.samples.size() - static_cast<std::size_t>(std::lround(r->report.park_out_s / dt));
  ASSERT_GT(k0, 0u);
  ASSERT_LT(k1, traj.samples.size());
  for (std::size_t k = k0; k < k1; ++k) {
    const auto& q = traj.samples[k].q;
    const Joints j6 = {q[0], q[1], q[2], q[3], q[4], q[5]};
    const Eigen::Isometry3d T_W_P = kin.Forward(j6) * cell.T_F_P;
    const Eigen::Isometry3d T_B_W = BallInWorld(cell, input->R_T_B, q[6]).inverse();
    const Eigen::Vector3d p_B = T_B_W * T_W_P.translation();
    const double d = DistanceToPath(r->path, p_B, &hint);
    worst_pos = std::max(worst_pos, d);
    const Eigen::Vector3d z_B = T_B_W.linear() * T_W_P.linear().col(2);
    const double ang = std::acos(std::clamp(z_B.dot(-r->path[hint].n_B), -1.0, 1.0));
    worst_angle = std::max(worst_angle, ang);
    while (seg + 2 < r->path.size() && r->path[seg + 1].t_s <= traj.samples[k].t) ++seg;
    const PathSample& a = r->path[seg];
    const PathSample& b = r->path[seg + 1];
    if (k > k0 && a.ink && b.ink && !a.limited && !b.limited &&
        std::abs(a.v - a.v_desired) < 1e-3 * a.v_desired &&
        std::abs(b.v - b.v_desired) < 1e-3 * b.v_desired) {
      const double v = (p_B - prev_B).norm() / dt;
      worst_speed = std::max(worst_speed, std::abs(v / options.ink_speed_mm_s - 1.0));
      ++speed_checked;
    }
    prev_B = p_B;
  }
  const MotionReport& rep = r->report;
  std::printf(
      "%s: cycle %.2f s (lower bound %.2f s, +%.1f %%), pen off path max %.4f mm, pen axis off "
      "normal max %.3f deg, speed error max %.2f %% over %zu samples, max vel %.2f / acc %.2f of "
      "limits, %zu binding stretch(es)\n",
      sim::GroovePatternName(GetParam()).data(), rep.cycle_time_s, rep.lower_bound_s,
      100 * (rep.cycle_time_s / rep.lower_bound_s - 1), worst_pos, worst_angle / kDeg,
      100 * worst_speed, speed_checked, worst_vel, worst_acc, rep.bindings.size());
  EXPECT_LE(worst_pos, 0.05);
  EXPECT_LE(worst_angle, 1.0 * kDeg);
  EXPECT_GT(speed_checked, traj.samples.size() / 4);
  EXPECT_LE(worst_speed, 0.02);
  std::printf(
      "%s: path/bound %.3f (%.2f s / %.2f s; park moves %.2f + %.2f s), jerk window %.0f ms, "
      "peak jerk rad/s³ (limit %.0f, from traj.csv):%s\n",
      name.c_str(), (rep.cycle_time_s - rep.park_in_s - rep.park_out_s) / rep.lower_bound_s,
      rep.cycle_time_s - rep.park_in_s - rep.park_out_s, rep.lower_bound_s, rep.park_in_s,
      rep.park_out_s, 1000 * rep.jerk_window_s, cell.limits.jerk[0], jerks.c_str());
  // The path's time (the park moves are the cell's, not the path's).
  EXPECT_LE(rep.cycle_time_s - rep.park_in_s - rep.park_out_s, 1.15 * rep.lower_bound_s);
  // The valve is open about as long as the inked length takes.
  double open = 0;
  for (const auto& sm : traj.samples) open += sm.valve ? dt : 0;
  EXPECT_NEAR(open, rep.inked_length_mm / options.ink_speed_mm_s, 0.15 * open);
}

INSTANTIATE_TEST_SUITE_P(
    Patterns, MotionPlannerTest,
    ::testing::Values(sim::GroovePattern::kPaper, sim::GroovePattern::kEightPanel,
                      sim::GroovePattern::kTwelvePanel, sim::GroovePattern::kClassicEight,
                      sim::GroovePattern::kClassicEightGap, sim::GroovePattern::kTwelveCurved,
                      sim::GroovePattern::kShallowCrossing, sim::GroovePattern::kSideBySide),
    [](const auto& i) { return sim::GroovePatternTestName(i.param); });

// The simulator clamps the cell's balls on kCellClampAxisS, a constant (the simulator does not
// link the motion stage): it must be the default cell's gripper axis seen from its scanner.
TEST(MotionPlanner, TheSimulatorsClampAxisIsTheDefaultCellsGripperAxis) {
  const Cell cell = DefaultCell();
  const Eigen::Vector3d axis_S = cell.T_W_S.linear().transpose() * cell.T_W_T.linear().col(2);
  EXPECT_LT((axis_S - sim::kCellClampAxisS).norm(), 1e-12) << axis_S.transpose();
}

// Many orientations of the ball in the gripper: every one gives a trajectory within the limits.
TEST(MotionPlanner, ManyOrientations) {
  const Cell cell = DefaultCell();
  int ok = 0;
  const int n = 8;
  for (std::uint64_t seed = 20; seed < 20 + n; ++seed) {
    auto input = InputFor(cell, seed, static_cast<sim::GroovePattern>(seed % 3));
    ASSERT_TRUE(input.ok()) << input.status();
    auto r = PlanMotion(cell, *input, {});
    EXPECT_TRUE(r.ok()) << "seed " << seed << ": " << r.status();
    if (!r.ok()) continue;
    const Peaks p = FiniteDifferencePeaks(r->trajectory);
    double worst = 0;
    for (int j = 0; j < kAxes; ++j) {
      worst = std::max({worst, p.vel[j] / cell.limits.vel[j], p.acc[j] / cell.limits.acc[j],
                        p.jerk[j] / cell.limits.jerk[j]});
    }
    EXPECT_LE(worst, 1.0) << "seed " << seed;
    EXPECT_LE(r->report.cycle_time_s - r->report.park_in_s - r->report.park_out_s,
              1.15 * r->report.lower_bound_s)
        << "seed " << seed;
    // It starts at the park pose and ends there (the table at a whole turn of it).
    const AxisState& first = r->trajectory.samples.front().q;
    const AxisState& last = r->trajectory.samples.back().q;
    for (int j = 0; j < kAxes; ++j) {
      EXPECT_EQ(first[j], cell.park[j]) << "seed " << seed << " q" << j + 1;
      const double d = last[j] - cell.park[j];
      EXPECT_NEAR(j == kTurntableAxis ? std::remainder(d, 2 * std::numbers::pi) : d, 0.0, 1e-9)
          << "seed " << seed << " q" << j + 1;
    }
    ok += worst <= 1.0;
  }
  std::printf("%d of %d orientations within every limit\n", ok, n);
}

TEST(MotionPlanner, UnreachableBallIsRefusedNamingThePoint) {
  Cell cell = DefaultCell();
  auto input = InputFor(cell, 5, sim::GroovePattern::kPaper);
  ASSERT_TRUE(input.ok()) << input.status();
  cell.T_W_T.translation().x() += 1500;  // the table out of reach
  auto r = PlanMotion(cell, *input, {});
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kOutOfRange);
  EXPECT_NE(r.status().message().find("not reachable"), absl::string_view::npos) << r.status();
}

TEST(MotionPlanner, SlowJointsBindAndAreReported) {
  Cell cell = DefaultCell();
  auto input = InputFor(cell, 6, sim::GroovePattern::kPaper);
  ASSERT_TRUE(input.ok()) << input.status();
  cell.limits.vel[6] = 1.0;  // a slow turntable
  auto r = PlanMotion(cell, *input, {});
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_FALSE(r->report.bindings.empty());
  bool table = false;
  for (const auto& b : r->report.bindings) table |= b.axis == 6;
  EXPECT_TRUE(table);
  EXPECT_LE(r->report.max_vel[6], 1.0001);
}

// A cell with a third of the default jerk limits: the law stays within them by finite
// differences, widens its window (2·acc / jerk) and reports where jerk set the speed.
TEST(MotionPlanner, TightJerkLimitsAreHonoured) {
  Cell cell = DefaultCell();
  auto input = InputFor(cell, 7, sim::GroovePattern::kPaper);
  ASSERT_TRUE(input.ok()) << input.status();
  const auto base = PlanMotion(cell, *input, {});
  ASSERT_TRUE(base.ok()) << base.status();
  cell.limits.jerk.fill(150.0);
  auto r = PlanMotion(cell, *input, {});
  ASSERT_TRUE(r.ok()) << r.status();
  const Peaks p = FiniteDifferencePeaks(r->trajectory);
  for (int j = 0; j < kAxes; ++j) EXPECT_LE(p.jerk[j], 150.0) << "q" << j + 1;
  EXPECT_NEAR(r->report.jerk_window_s, 2 * 20.0 / 150.0, 1e-12);  // the turntable's 20 rad/s²
  for (int j = 0; j < kAxes; ++j) EXPECT_EQ(r->report.max_jerk[j], p.jerk[j]);
  EXPECT_GT(r->report.cycle_time_s, base->report.cycle_time_s);
  std::printf("jerk limits 500 → 150 rad/s³: cycle %.2f → %.2f s, window %.0f → %.0f ms\n",
              base->report.cycle_time_s, r->report.cycle_time_s, 1000 * base->report.jerk_window_s,
              1000 * r->report.jerk_window_s);
}

// The path's own jerk limit sets the window when it is the tighter one.
TEST(MotionPlanner, PathJerkLimitSetsTheWindow) {
  const Cell cell = DefaultCell();
  auto input = InputFor(cell, 8, sim::GroovePattern::kPaper);
  ASSERT_TRUE(input.ok()) << input.status();
  MotionOptions o;
  o.path_jerk_mm_s3 = 20'000;  // 2 · 2000 / 20 000 = 0.2 s > the axes' 0.08 s
  auto r = PlanMotion(cell, *input, o);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_NEAR(r->report.jerk_window_s, 0.2, 1e-12);
  o.path_jerk_mm_s3 = -1;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  o = MotionOptions{};
  o.jerk_window_s = 5;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
}

TEST(MotionPlanner, ScanFromAnotherCellIsRefused) {
  const Cell cell = DefaultCell();
  std::vector<planning::InkCurve> curves(1);
  curves[0].points = {{0, 0, 108}, {1, 0, 108}};
  curves[0].normals = {{0, 0, 1}, {0, 0, 1}};
  Eigen::Isometry3d T_S_B = Eigen::Isometry3d::Identity();
  T_S_B.translation() = Eigen::Vector3d(0, 0, 900);  // nowhere near the holder
  auto in = MotionInputFromScanFrame(cell, curves, {}, T_S_B, cell.T_W_S);
  EXPECT_EQ(in.status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST(MotionPlanner, RejectsBadInput) {
  const Cell cell = DefaultCell();
  MotionInput in;
  EXPECT_EQ(PlanMotion(cell, in, {}).status().code(), absl::StatusCode::kInvalidArgument);
  MotionOptions o;
  o.ink_speed_mm_s = -1;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  in.curves.resize(1);
  in.curves[0].points = {{0, 0, 108}, {std::nan(""), 0, 108}};
  in.curves[0].normals = {{0, 0, 1}, {0, 0, 1}};
  EXPECT_EQ(PlanMotion(cell, in, {}).status().code(), absl::StatusCode::kInvalidArgument);
}

// A 216 mm arc on a 108 mm radius, in B (its reachability does not matter: every case below is
// refused before the kinematics).
MotionInput ArcInput() {
  MotionInput in;
  planning::InkCurve arc;
  arc.name = "ring-1";
  for (int i = 0; i <= 100; ++i) {
    const double a = 0.02 * i;
    arc.points.emplace_back(108 * std::cos(a), 108 * std::sin(a), 0);
    arc.normals.push_back(arc.points.back().normalized());
  }
  arc.length_mm = 216;
  in.curves.push_back(arc);
  return in;
}

TEST(MotionPlanner, InkSpeedBelowTheMinimumOrNotFiniteIsInvalidArgument) {
  // Before: 1e-6 mm/s passed the check (> 0) and sized ~2e11 samples (std::bad_alloc, abort).
  for (double v :
       {1e-9, 1e-6, 0.99, std::nan(""), std::numeric_limits<double>::infinity(), 2001.0}) {
    MotionOptions o;
    o.ink_speed_mm_s = v;
    const absl::Status s = PlanMotion(DefaultCell(), ArcInput(), o).status();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << v << ": " << s;
    EXPECT_EQ(s.message().rfind("ink_speed_mm_s: ", 0), 0u) << s;
  }
}

TEST(MotionPlanner, TrajectoryBeyondMaxSamplesIsResourceExhaustedBeforeSampling) {
  MotionOptions o;
  o.ink_speed_mm_s = kMinInkSpeedMmS;  // 216 mm: > 216 s
  o.max_samples = 100'000;             // 100 s at 1 ms
  const absl::Status s = PlanMotion(DefaultCell(), ArcInput(), o).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kResourceExhausted) << s;
  EXPECT_NE(s.message().find("the limit is 100000"), std::string::npos) << s;
}

TEST(MotionPlanner, PathBeyondMaxPathSamplesIsResourceExhaustedBeforeBuildingIt) {
  MotionInput in = ArcInput();
  in.curves[0].points.back() = Eigen::Vector3d(1e7, 0, 0);  // a 10 km stretch (metres as mm?)
  const absl::Status s = PlanMotion(DefaultCell(), in, {}).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kResourceExhausted) << s;
  EXPECT_NE(s.message().find("path: "), std::string::npos) << s;
}

// A 22 mm arc on a 110 mm ball, 60° from its top, in B (= T's orientation).
MotionInput ShortArcInput() {
  MotionInput in;
  planning::InkCurve arc;
  arc.name = "arc";
  for (int i = 0; i <= 40; ++i) {
    const double az = kDeg * (170.0 + 0.3 * i), polar = 60 * kDeg;
    arc.points.emplace_back(110 * std::sin(polar) * std::cos(az),
                            110 * std::sin(polar) * std::sin(az), 110 * std::cos(polar));
    arc.normals.push_back(arc.points.back().normalized());
  }
  arc.length_mm = 110 * std::sin(60 * kDeg) * 12 * kDeg;
  in.curves.push_back(arc);
  in.ball_radius_mm = 110;
  return in;
}

// Only the pen's bodies (the test's own obstacles added to them).
Cell PenOnlyCell() {
  Cell cell = DefaultCell();
  std::vector<CollisionBody> keep;
  for (const CollisionBody& b : cell.collision.bodies) {
    if (b.name == "pen" || b.name == "pen_nib") keep.push_back(b);
  }
  cell.collision.bodies = keep;
  cell.collision.allowed = {{"pen_nib", "ball"}};
  // A turntable under the ball (a vertical axis; the default cell's gripper axis is horizontal)
  // and the arm parked folded over the ball: the arcs of the tests below are laid out about a
  // vertical table axis, and their obstacles stay off these park moves.
  cell.T_W_T = Eigen::Isometry3d::Identity();
  cell.T_W_T.translation() = Eigen::Vector3d(520.0, 0.0, -150.0);
  cell.T_T_B = Eigen::Isometry3d::Identity();
  cell.T_T_B.translation() = Eigen::Vector3d(0.0, 0.0, 280.0);
  cell.park = {0.2592, -2.0301, -1.8578, -0.9704, -1.5708, 0.0, 0.0};
  return cell;
}

double PairDistanceAt(const CollisionChecker& c, const AxisState& q, const std::string& a,
                      const std::string& b) {
  for (std::size_t p = 0; p < c.pairs().size(); ++p) {
    const std::string& x = c.body_names()[c.pairs()[p].a];
    const std::string& y = c.body_names()[c.pairs()[p].b];
    if ((x == a && y == b) || (x == b && y == a)) {
      const std::size_t w[] = {p};
      double d[1];
      c.Distances(q, w, d);
      return d[0];
    }
  }
  ADD_FAILURE() << a << " / " << b << " is not checked";
  return NAN;
}

// What a refusal said, recomputed on the same plan reported instead: sample k is at time t and
// bodies a and b are d mm apart there (the ball at 110 mm), and every earlier sample of the pair
// keeps the cell's clearance.
void ExpectFirstUnderTheClearanceAt(const Cell& cell, const Trajectory& traj, std::size_t k,
                                    double t, const std::string& a, const std::string& b,
                                    double d) {
  auto checker = MakeFclCollisionChecker(cell, 110);
  ASSERT_TRUE(checker.ok());
  const auto& samples = traj.samples;
  ASSERT_LT(k, samples.size());
  EXPECT_NEAR(samples[k].t, t, 5e-4);
  EXPECT_NEAR(PairDistanceAt(**checker, samples[k].q, a, b), d, 0.005);
  for (std::size_t i = 0; i < k; ++i) {
    ASSERT_GE(PairDistanceAt(**checker, samples[i].q, a, b), cell.collision.clearance_mm) << i;
  }
}

// A 12 mm pen: its tool flange reaches past the tip, into the ball. The refusal names the first
// sample closer than the clearance; the same plan reported (not refused) gives the trajectory,
// where the named distance is recomputed and every earlier sample of the pair is clear.
TEST(MotionPlannerCollisions, ImpossiblePenIsRefusedAtTheFirstCollidingSample) {
  Cell cell = PenOnlyCell();
  cell.T_F_P.translation() = Eigen::Vector3d(0, 0, 12);
  cell.collision.bodies =
      DefaultCollisionModel(cell.robot, cell.T_F_P, cell.T_W_T, cell.T_T_B).bodies;
  cell.collision.bodies.erase(cell.collision.bodies.begin(), cell.collision.bodies.begin() + 6);
  cell.collision.bodies.resize(2);  // pen (tool flange only: no room for a shaft) and nib
  ASSERT_EQ(cell.collision.bodies[0].name, "pen");
  MotionOptions o;
  o.collisions = CollisionPolicy::kRefuse;
  const MotionInput in = ShortArcInput();
  auto r = PlanMotion(cell, in, o);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition) << r.status();
  const std::string msg(r.status().message());
  std::printf("%s\n", msg.c_str());
  std::size_t k = 0;
  double t = 0, d = 0;
  char where[64] = {0};
  ASSERT_EQ(std::sscanf(msg.c_str(), "collision at trajectory sample %zu (t = %lf s), the %63s", &k,
                        &t, where),
            3)
      << msg;
  EXPECT_STREQ(where, "approach");  // the flange meets the ball before the tip does
  const std::size_t at = msg.find("'pen' and 'ball' are ");
  ASSERT_NE(at, std::string::npos) << msg;
  ASSERT_EQ(std::sscanf(msg.c_str() + at, "'pen' and 'ball' are %lf mm apart", &d), 1);
  EXPECT_LT(d, 5.0);
  EXPECT_GT(d, 4.9);  // the approach moves 0.05 mm per sample
  EXPECT_NE(msg.find("under the cell's clearance of 5.0 mm"), std::string::npos);
  // 5 azimuths × 3 IK branches: the round pen on the flange axis makes every roll alike, so
  // rolls are not searched (they were: 90 choices).
  EXPECT_NE(msg.find("none of the 15 choices tried"), std::string::npos);
  // Reported instead of refused: the same first sample.
  o.collisions = CollisionPolicy::kReport;
  o.roll_offsets_rad = {0};
  o.azimuth_offsets_rad = {0};
  auto rep = PlanMotion(cell, in, o);
  ASSERT_TRUE(rep.ok()) << rep.status();
  ASSERT_FALSE(rep->report.collision.empty());
  EXPECT_EQ(rep->report.collision.substr(0, 60), msg.substr(0, 60));
  ExpectFirstUnderTheClearanceAt(cell, rep->trajectory, k, t, "pen", "ball", d);
}

// The plan an obstacle test starts from: planned with `o` and clear of every body, so what the
// test then places is the only thing in the way.
void PlanClearBase(const Cell& cell, const MotionInput& in, const MotionOptions& o,
                   absl::StatusOr<MotionResult>* base) {
  *base = PlanMotion(cell, in, o);
  ASSERT_TRUE(base->ok()) << base->status();
  EXPECT_TRUE((*base)->report.collision.empty()) << (*base)->report.collision;
}

// An obstacle beside the pen's shaft where the preferred choice puts it: the planner turns the
// table to another azimuth and keeps every sample clear; with only the preferred choice it
// refuses naming the obstacle. (The check off, nothing notices.)
TEST(MotionPlannerCollisions, AnotherTableAngleAvoidsAnObstacle) {
  Cell cell = PenOnlyCell();
  const MotionInput in = ShortArcInput();
  MotionOptions o;
  absl::StatusOr<MotionResult> base;
  ASSERT_NO_FATAL_FAILURE(PlanClearBase(cell, in, o, &base));
  // The pen's shaft halfway along the arc.
  const AxisState& q = base->trajectory.samples[base->trajectory.samples.size() / 2].q;
  const Kinematics kin(cell.robot);
  const Eigen::Isometry3d T_W_F = kin.Forward({q[0], q[1], q[2], q[3], q[4], q[5]});
  const Eigen::Vector3d mid = T_W_F * Eigen::Vector3d(0, 0, 60);
  const Eigen::Vector3d axis = T_W_F.linear().col(2);
  const Eigen::Vector3d side = axis.cross(Eigen::Vector3d::UnitZ()).normalized();
  CollisionShape obstacle;
  obstacle.kind = CollisionShape::Kind::kSphere;
  obstacle.a = mid + 11.0 * side;  // 11 − 7 (shaft) − 2 = 2 mm from the shaft
  obstacle.radius = 2;
  cell.collision.bodies.push_back({"obstacle", CollisionFrame::kW, {obstacle}});
  ASSERT_TRUE(cell.Validate().ok());

  o.collisions = CollisionPolicy::kRefuse;
  auto r = PlanMotion(cell, in, o);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_NE(r->report.azimuth_offset_rad, 0.0);
  EXPECT_GT(r->report.avoidance_candidates, 1u);
  EXPECT_GE(r->report.min_clearance_mm, 5.0);
  auto checker = MakeFclCollisionChecker(cell, 110);
  ASSERT_TRUE(checker.ok());
  double worst = 1e9;
  for (const auto& s : r->trajectory.samples) {
    worst = std::min(worst, PairDistanceAt(**checker, s.q, "pen", "obstacle"));
  }
  EXPECT_GE(worst, 5.0);
  std::printf(
      "obstacle avoided at azimuth offset %.2f rad, roll %.2f rad (choice %zu): pen / "
      "obstacle ≥ %.2f mm at every sample, closest pair %s %.2f mm\n",
      r->report.azimuth_offset_rad, r->report.roll_offset_rad, r->report.avoidance_candidates,
      worst, r->report.min_clearance_pair.c_str(), r->report.min_clearance_mm);

  o.roll_offsets_rad = {0};
  o.azimuth_offsets_rad = {0};
  o.try_other_branches = false;
  auto refused = PlanMotion(cell, in, o);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(refused.status().message().find("curve 0 'arc' at "), absl::string_view::npos)
      << refused.status();
  EXPECT_NE(refused.status().message().find("'pen' and 'obstacle' are "), absl::string_view::npos)
      << refused.status();
  o.collisions = CollisionPolicy::kOff;
  EXPECT_TRUE(PlanMotion(cell, in, o).ok());
}

// The move from the park pose to the start is checked like the path: a post where the pen's
// nib passes halfway through the direct move is gone round through a via pose (every sample then
// clear of it, the report counting the move), and where every route passes it the plan is
// refused naming the move and both bodies. With the check off, the direct move goes through it.
TEST(MotionPlannerCollisions, ACollisionInTheMoveFromTheParkPoseIsGoneRoundOrRefused) {
  Cell cell = PenOnlyCell();
  const MotionInput in = ShortArcInput();
  MotionOptions o;
  absl::StatusOr<MotionResult> base;
  ASSERT_NO_FATAL_FAILURE(PlanClearBase(cell, in, o, &base));
  EXPECT_EQ(base->report.park_moves_via, 0);
  const auto park_in =
      static_cast<std::size_t>(std::lround(base->report.park_in_s / base->trajectory.cycle_s));
  ASSERT_GT(park_in, 100u);
  const AxisState& q = base->trajectory.samples[park_in / 2].q;
  const Kinematics kin(cell.robot);
  const Eigen::Isometry3d T_W_F = kin.Forward({q[0], q[1], q[2], q[3], q[4], q[5]});
  CollisionShape post;
  post.kind = CollisionShape::Kind::kSphere;
  post.a = T_W_F * Eigen::Vector3d(0, 0, 119);  // at the nib's tip, 9 mm beyond the shaft
  post.radius = 5;
  cell.collision.bodies.push_back({"post", CollisionFrame::kW, {post}});
  ASSERT_TRUE(cell.Validate().ok());

  o.collisions = CollisionPolicy::kRefuse;
  auto around = PlanMotion(cell, in, o);
  ASSERT_TRUE(around.ok()) << around.status();
  EXPECT_GE(around->report.park_moves_via, 1);
  EXPECT_TRUE(around->report.collision.empty()) << around->report.collision;
  auto checker = MakeFclCollisionChecker(cell, 110);
  ASSERT_TRUE(checker.ok());
  double nib = 1e9, pen = 1e9;
  for (const TrajectorySample& sm : around->trajectory.samples) {
    nib = std::min(nib, PairDistanceAt(**checker, sm.q, "pen_nib", "post"));
    pen = std::min(pen, PairDistanceAt(**checker, sm.q, "pen", "post"));
  }
  EXPECT_GE(nib, 5.0);
  EXPECT_GE(pen, 5.0);
  EXPECT_GT(around->report.park_in_s, base->report.park_in_s);
  EXPECT_EQ(around->trajectory.samples.front().q, cell.park);

  o.collisions = CollisionPolicy::kOff;
  auto unchecked = PlanMotion(cell, in, o);
  ASSERT_TRUE(unchecked.ok()) << unchecked.status();
  EXPECT_LT(
      PairDistanceAt(**checker, unchecked->trajectory.samples[park_in / 2].q, "pen_nib", "post"),
      0.0);

  // A post on the park pose's pen tip itself: no route leaves it.
  const Eigen::Isometry3d T_W_park = kin.Forward(
      {cell.park[0], cell.park[1], cell.park[2], cell.park[3], cell.park[4], cell.park[5]});
  post.a = T_W_park * Eigen::Vector3d(0, 0, 119);
  cell.collision.bodies.back().shapes = {post};
  o.collisions = CollisionPolicy::kRefuse;
  auto refused = PlanMotion(cell, in, o);
  ASSERT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition) << refused.status();
  const absl::string_view m = refused.status().message();
  EXPECT_NE(m.find("the move from the park pose to the start"), absl::string_view::npos) << m;
  EXPECT_NE(m.find("'pen_nib' and 'post'"), absl::string_view::npos) << m;
}

}  // namespace
}  // namespace inkcell::motion

namespace inkcell::motion {
namespace {

// Two arcs of 12° about the axis of a 110 mm ball, 'a' 40° from its top and 'b' 75° (so the pen
// inks them 56 mm apart in height: the table brings each to the robot), joined by a transition
// along the great circle lifted up to 10 mm off the surface. The table's smoothing along the
// path (±3σ = 120 mm) mixes some of one curve's angle into the other.
MotionInput TwoArcInput() {
  auto dir = [](double az_deg, double polar_deg) {
    const double polar = polar_deg * kDeg, az = az_deg * kDeg;
    return Eigen::Vector3d(std::sin(polar) * std::cos(az), std::sin(polar) * std::sin(az),
                           std::cos(polar));
  };
  auto arc = [&](const char* name, double az0_deg, double polar_deg) {
    planning::InkCurve c;
    c.name = name;
    for (int i = 0; i <= 40; ++i) {
      c.points.push_back(110 * dir(az0_deg + 0.3 * i, polar_deg));
      c.normals.push_back(c.points.back().normalized());
    }
    c.length_mm = 110 * std::sin(polar_deg * kDeg) * 12 * kDeg;
    return c;
  };
  MotionInput in;
  in.curves = {arc("a", 170, 40), arc("b", 170, 75)};
  planning::Transition t;
  t.from = "a";
  t.to = "b";
  const Eigen::Vector3d u0 = dir(182, 40), u1 = dir(170, 75);
  const double angle = std::acos(u0.dot(u1));
  const int k = static_cast<int>(std::ceil(110 * angle));  // ~1 mm apart
  for (int i = 1; i < k; ++i) {
    const double f = static_cast<double>(i) / k;
    const Eigen::Vector3d u =
        (std::sin((1 - f) * angle) * u0 + std::sin(f * angle) * u1) / std::sin(angle);
    t.points.push_back((110 + 10 * std::sin(std::numbers::pi * f)) * u);
    t.normals.push_back(u);
    t.speed_factor.push_back(1.0);
  }
  t.length_mm = 110 * angle;
  in.transitions = {t};
  in.ball_radius_mm = 110;
  return in;
}

// Where the preferred choice with only table azimuth offset `az` puts the pen's shaft at the
// middle of curve `curve`, 2 mm beside it (the shaft's radius is 7 mm): a sphere of 2 mm fixed
// in W (one turning with the ball would stay beside the shaft at every table angle, which keeps
// the contact point under the pen).
CollisionShape ObstacleBesideTheShaft(const Cell& cell, const MotionInput& in, int curve,
                                      double az) {
  MotionOptions o;
  o.collisions = CollisionPolicy::kReport;
  o.azimuth_offsets_rad = {az};
  o.roll_offsets_rad = {0};
  o.try_other_branches = false;
  auto r = PlanMotion(cell, in, o);
  EXPECT_TRUE(r.ok()) << r.status();
  if (!r.ok()) return {};
  EXPECT_TRUE(r->report.collision.empty()) << r->report.collision;
  const Eigen::Vector3d mid = in.curves[curve].points[20];
  std::size_t best = 0;
  for (std::size_t i = 0; i < r->path.size(); ++i) {
    if ((r->path[i].p_B - mid).norm() < (r->path[best].p_B - mid).norm()) best = i;
  }
  const auto& q = r->path[best].q;
  const Eigen::Isometry3d T_W_F =
      Kinematics(cell.robot).Forward({q[0], q[1], q[2], q[3], q[4], q[5]});
  const Eigen::Vector3d axis = T_W_F.linear().col(2);
  const Eigen::Vector3d p_W =
      T_W_F * Eigen::Vector3d(0, 0, 60) + 11.0 * axis.cross(Eigen::Vector3d::UnitZ()).normalized();
  CollisionShape s;
  s.kind = CollisionShape::Kind::kSphere;
  s.a = p_W;
  s.radius = 2;
  return s;
}

double MinPairDistance(const CollisionChecker& c, const Trajectory& traj, const std::string& a,
                       const std::string& b) {
  double worst = std::numeric_limits<double>::infinity();
  for (const auto& s : traj.samples) worst = std::min(worst, PairDistanceAt(c, s.q, a, b));
  return worst;
}

// Curve 'a' meets an obstacle at the preferred table azimuth, curve 'b' one at every other
// azimuth offset: no single choice for the whole path is clear (each refused), but choosing per
// curve — 'a' turned to another azimuth, 'b' left at the preferred one — keeps every bus-cycle
// sample at the cell's clearance.
TEST(MotionPlannerCollisions, EachCurveGetsItsOwnTableAngle) {
  Cell cell = PenOnlyCell();
  const MotionInput in = TwoArcInput();
  const MotionOptions defaults;
  CollisionBody block_a{"obstacle_a", CollisionFrame::kW, {}};
  CollisionBody block_b{"obstacle_b", CollisionFrame::kW, {}};
  block_a.shapes.push_back(ObstacleBesideTheShaft(cell, in, 0, 0.0));
  for (std::size_t i = 1; i < defaults.azimuth_offsets_rad.size(); ++i) {
    block_b.shapes.push_back(ObstacleBesideTheShaft(cell, in, 1, defaults.azimuth_offsets_rad[i]));
  }
  ASSERT_FALSE(HasFailure());
  cell.collision.bodies.push_back(block_a);
  cell.collision.bodies.push_back(block_b);
  ASSERT_TRUE(cell.Validate().ok());

  MotionOptions o;
  o.collisions = CollisionPolicy::kRefuse;
  for (double az : defaults.azimuth_offsets_rad) {
    MotionOptions one = o;
    one.azimuth_offsets_rad = {az};
    one.try_other_branches = false;
    const absl::Status st = PlanMotion(cell, in, one).status();
    EXPECT_EQ(st.code(), absl::StatusCode::kFailedPrecondition) << "azimuth offset " << az;
    EXPECT_NE(st.message().find(az == 0.0 ? "'pen' and 'obstacle_a'" : "'pen' and 'obstacle_b'"),
              absl::string_view::npos)
        << st;
  }

  auto r = PlanMotion(cell, in, o);
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->report.curve_azimuth_offsets_rad.size(), 2u);
  // 'a' at another azimuth (−0.35 rad: at +0.35 the table's smoothing along the path still
  // brings 'b' near its obstacle for +0.35), 'b' at the preferred one.
  EXPECT_NE(r->report.curve_azimuth_offsets_rad[0], 0.0);
  EXPECT_EQ(r->report.curve_azimuth_offsets_rad[1], 0.0);
  EXPECT_GE(r->report.avoidance_candidates, 2u);
  EXPECT_TRUE(r->report.collision.empty()) << r->report.collision;
  EXPECT_GE(r->report.min_clearance_mm, 5.0);
  auto checker = MakeFclCollisionChecker(cell, 110);
  ASSERT_TRUE(checker.ok());
  const double to_a = MinPairDistance(**checker, r->trajectory, "pen", "obstacle_a");
  const double to_b = MinPairDistance(**checker, r->trajectory, "pen", "obstacle_b");
  EXPECT_GE(to_a, 5.0);
  EXPECT_GE(to_b, 5.0);
  std::printf(
      "per curve: 'a' at azimuth offset %.2f rad, 'b' at %.2f rad (%zu choices solved); pen / "
      "obstacle_a ≥ %.1f mm, pen / obstacle_b ≥ %.1f mm at every sample (2.0 mm at the "
      "preferred choice); closest pair %s %.2f mm\n",
      r->report.curve_azimuth_offsets_rad[0], r->report.curve_azimuth_offsets_rad[1],
      r->report.avoidance_candidates, to_a, to_b, r->report.min_clearance_pair.c_str(),
      r->report.min_clearance_mm);
}

// An obstacle beside the shaft at the middle of curve 'a' for every table azimuth offset: no
// choice frees it. FAILED_PRECONDITION at the preferred choice's first sample under the
// clearance, naming the curve, the position along it, both bodies and their distance — which
// the same plan, reported instead of refused, gives at that sample.
TEST(MotionPlannerCollisions, ACurveNoChoiceFreesIsRefusedNamingCurvePositionBodiesDistance) {
  Cell cell = PenOnlyCell();
  const MotionInput in = TwoArcInput();
  const MotionOptions defaults;
  CollisionBody block{"obstacle_a", CollisionFrame::kW, {}};
  for (double az : defaults.azimuth_offsets_rad) {
    block.shapes.push_back(ObstacleBesideTheShaft(cell, in, 0, az));
  }
  ASSERT_FALSE(HasFailure());
  cell.collision.bodies.push_back(block);
  ASSERT_TRUE(cell.Validate().ok());

  MotionOptions o;
  o.collisions = CollisionPolicy::kRefuse;
  auto refused = PlanMotion(cell, in, o);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition) << refused.status();
  const std::string msg(refused.status().message());
  std::printf("%s\n", msg.c_str());
  std::size_t k = 0;
  double t = 0, at_mm = 0, of_mm = 0, path_mm = 0, d = 0;
  ASSERT_EQ(std::sscanf(msg.c_str(),
                        "collision at trajectory sample %zu (t = %lf s), curve 0 'a' at %lf mm of "
                        "%lf mm (path %lf mm): 'pen' and 'obstacle_a' are %lf mm apart",
                        &k, &t, &at_mm, &of_mm, &path_mm, &d),
            6)
      << msg;
  EXPECT_NEAR(of_mm, in.curves[0].length_mm, 0.05);
  // The shaft comes within the clearance before the middle of the arc (11 mm), where it is 2 mm
  // from the obstacle.
  EXPECT_GT(at_mm, 0.0);
  EXPECT_LT(at_mm, 11.0);
  EXPECT_LT(d, 5.0);
  EXPECT_GE(d, 2.0 - 0.05);
  EXPECT_NE(msg.find("under the cell's clearance of 5.0 mm"), std::string::npos);
  // Each branch: curve 'a' through its 5 azimuths.
  EXPECT_NE(msg.find("none of the 15 choices tried"), std::string::npos) << msg;

  o.collisions = CollisionPolicy::kReport;
  o.azimuth_offsets_rad = {0};
  o.try_other_branches = false;
  auto reported = PlanMotion(cell, in, o);
  ASSERT_TRUE(reported.ok()) << reported.status();
  EXPECT_EQ(reported->report.collision.substr(0, 80), msg.substr(0, 80));
  ExpectFirstUnderTheClearanceAt(cell, reported->trajectory, k, t, "pen", "obstacle_a", d);
}

}  // namespace
}  // namespace inkcell::motion
