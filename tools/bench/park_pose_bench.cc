// Park-pose study: where the planner's paths start and end on the simulated cell's balls (the
// demo's balls: the paper, 8-panel and 12-panel patterns in turn, each in a random orientation on
// the holder), and what the moves from a park pose to each start and from each end back cost —
// the time of the planner's jerk-limited park moves (joint_move.h, at MotionOptions'
// park_limit_fraction) and the clearance of every body pair along them (the cell's collision
// model, the ball at its fitted radius). For the cell's park pose and, with --search, for the pose
// that minimises the mean time of both moves per ball under a clearance of --margin mm beyond the
// cell's at the pose itself and the cell's clearance along every move (coordinate descent over
// q1..q6 from the joints' mid-range of the starts and ends; the table at 0, the moves end at its
// nearest whole turn).
//
//   park_pose_bench --balls 30 --search
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "common/command_line.h"
#include "common/recipe.h"
#include "services/motion/core/collision_checker.h"
#include "services/motion/core/fcl_collision_checker.h"
#include "services/motion/core/joint_move.h"
#include "services/motion/core/kinematics.h"
#include "services/motion/core/motion_planner.h"
#include "services/planning/core/planner.h"
#include "services/scan/core/scan_stage.h"
#include "sim/scan/scan_simulator.h"

ABSL_FLAG(std::uint32_t, balls, 30, "simulated balls (1..300)");
ABSL_FLAG(std::uint64_t, seed, 1, "run seed of the balls (sim::CellBallScanOptions)");
ABSL_FLAG(std::string, cell, "", "cell file (default: the built-in default cell)");
ABSL_FLAG(bool, search, false, "also search the park pose that minimises the park moves");
ABSL_FLAG(double, margin, 25.0, "search: clearance beyond the cell's at the park pose, mm");
ABSL_FLAG(double, move_margin, 5.0,
          "search: clearance beyond the cell's along every park move, mm (other balls' moves "
          "differ a little from these)");

namespace inkcell::motion {
namespace {

using Pose = std::array<double, kAxes>;

struct BallEnds {
  int pattern = 0;
  Pose start{}, end{};
  double radius_mm = 0;
  MotionInput input;
};

const char* PatternName(int p) { return p == 0 ? "paper" : p == 1 ? "8panel" : "12panel"; }

double MoveSeconds(const Cell& cell, const Pose& a, const Pose& b, double fraction) {
  const Trajectory m = JerkLimitedJointMove(a, b, cell.limits, fraction, cell.bus_cycle_s);
  return static_cast<double>(m.samples.size() - 1) * m.cycle_s;
}

// Mean time of both moves per ball.
double MeanParkSeconds(const Cell& cell, const std::vector<BallEnds>& balls, const Pose& park,
                       double fraction) {
  double sum = 0;
  for (const BallEnds& b : balls) {
    sum += MoveSeconds(cell, park, b.start, fraction) +
           MoveSeconds(cell, b.end, EndParkPose(park, cell.limits, b.end), fraction);
  }
  return sum / static_cast<double>(balls.size());
}

// How many park moves (to each start, from each end) come closer than the cell's clearance at
// some sample (the ball at the checker's radius).
int MovesInCollision(const Cell& cell, const CollisionChecker& c,
                     const std::vector<BallEnds>& balls, const Pose& park, double fraction) {
  int n = 0;
  for (const BallEnds& b : balls) {
    for (const auto& [from, to] :
         {std::pair{park, b.start}, std::pair{b.end, EndParkPose(park, cell.limits, b.end)}}) {
      const Trajectory m = JerkLimitedJointMove(from, to, cell.limits, fraction, cell.bus_cycle_s);
      const ClearanceResult r = CheckClearance(
          c, m.samples.size(), [&](std::size_t k) -> const AxisState& { return m.samples[k].q; },
          cell.collision.clearance_mm + absl::GetFlag(FLAGS_move_margin), /*stop_at_first=*/true);
      n += r.first ? 1 : 0;
    }
  }
  return n;
}

// The smallest pair distance at one pose over the pairs with the ball, the holder or the table
// (`cell_side`) or over the arm's own pairs, and that pair.
double PoseClearance(const Cell& cell, const CollisionChecker& c, const Pose& q, bool cell_side,
                     std::string* pair) {
  std::vector<std::string> table_side = {std::string(kBallBodyName)};
  for (const CollisionBody& b : cell.collision.bodies) {
    if (b.frame == CollisionFrame::kT) table_side.push_back(b.name);
  }
  auto on_table = [&](int body) {
    return std::find(table_side.begin(), table_side.end(), c.body_names()[body]) !=
           table_side.end();
  };
  std::vector<std::size_t> which;
  for (std::size_t i = 0; i < c.pairs().size(); ++i) {
    const BodyPair& p = c.pairs()[i];
    if ((on_table(p.a) || on_table(p.b)) == cell_side) which.push_back(i);
  }
  std::vector<double> d(which.size());
  c.Distances(q, which, d);
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < d.size(); ++i) {
    if (d[i] < best) {
      best = d[i];
      const BodyPair& p = c.pairs()[which[i]];
      *pair = c.body_names()[p.a] + " / " + c.body_names()[p.b];
    }
  }
  return best;
}

// Plans every ball with the park moves from `park` and prints, per pattern, the moves' times and
// their closest pair.
void Report(const char* label, Cell cell, const std::vector<BallEnds>& balls, const Pose& park) {
  cell.park = park;
  const Kinematics kin(cell.robot);
  const Eigen::Vector3d tip = PenTipW(cell, kin, park);
  const Eigen::Vector3d centre = cell.T_W_T * cell.T_T_B.translation();
  std::printf("\n%s: park q =", label);
  for (double v : park) std::printf(" %.4f", v);
  std::printf(
      "\n  pen tip at W (%.1f, %.1f, %.1f) mm: %.1f mm from the ball centre, %.1f mm above it\n",
      tip.x(), tip.y(), tip.z(), (tip - centre).norm(), tip.z() - centre.z());
  std::printf("  %-8s %10s %10s %10s %10s %12s %-22s %12s %s\n", "pattern", "in_mean_s", "in_max_s",
              "out_mean_s", "out_max_s", "moves_min_mm", "(pair)", "ends_min_mm",
              "(pair; the path's first and last pose)");
  for (int pattern = 0; pattern < 3; ++pattern) {
    double in_sum = 0, in_max = 0, out_sum = 0, out_max = 0, min_mm = 1e9, ends_mm = 1e9;
    std::string min_pair, ends_pair;
    int n = 0;
    for (const BallEnds& b : balls) {
      if (b.pattern != pattern) continue;
      auto r = PlanMotion(cell, b.input, {});
      if (!r.ok()) {
        std::printf("  %s: %s\n", PatternName(pattern), std::string(r.status().message()).c_str());
        continue;
      }
      const MotionReport& rep = r->report;
      in_sum += rep.park_in_s;
      out_sum += rep.park_out_s;
      in_max = std::max(in_max, rep.park_in_s);
      out_max = std::max(out_max, rep.park_out_s);
      ++n;
      // The moves' samples alone, against the model at this ball's radius.
      auto checker = MakeFclCollisionChecker(cell, b.radius_mm);
      if (!checker.ok()) continue;
      const auto& s = r->trajectory.samples;
      const std::size_t k_in = std::lround(rep.park_in_s / cell.bus_cycle_s);
      const std::size_t k_out = s.size() - 1 - std::lround(rep.park_out_s / cell.bus_cycle_s);
      // The moves without the path's own first and last pose, and those two poses.
      for (const auto& range :
           {std::pair{std::size_t{0}, k_in}, std::pair{k_out + 1, s.size() - k_out - 1},
            std::pair{k_in, std::size_t{1}}, std::pair{k_out, std::size_t{1}}}) {
        const std::size_t from = range.first;
        const ClearanceResult cr = CheckClearance(
            **checker, range.second,
            [&](std::size_t k) -> const AxisState& { return s[from + k].q; },
            cell.collision.clearance_mm, false);
        const bool ends = range.second == 1;
        if (cr.closest && cr.pairs[*cr.closest].min_mm < (ends ? ends_mm : min_mm)) {
          (ends ? ends_mm : min_mm) = cr.pairs[*cr.closest].min_mm;
          (ends ? ends_pair : min_pair) = cr.pairs[*cr.closest].a + " / " + cr.pairs[*cr.closest].b;
        }
      }
    }
    if (n == 0) continue;
    std::printf("  %-8s %10.3f %10.3f %10.3f %10.3f %12.1f %-22s %12.1f %s\n", PatternName(pattern),
                in_sum / n, in_max, out_sum / n, out_max, min_mm, min_pair.c_str(), ends_mm,
                ends_pair.c_str());
  }
}

int Main(int argc, char** argv) {
  CommandLine command_line(
      "park_pose_bench",
      "usage: park_pose_bench [--balls N] [--seed S] [--cell FILE] [--search [--margin MM] "
      "[--move-margin MM]]\n\n"
      "Where the motion planner's paths start and end on the simulated cell's balls and what\n"
      "the park moves from a park pose cost (times, clearance along them); --search also finds\n"
      "the pose that minimises them under a clearance margin.\n\n"
      "example:\n  park_pose_bench --balls 30 --search\n");
  command_line.TakeFlagsDefinedIn(__FILE__);
  if (std::optional<int> exit = command_line.ParseForMain(argc, argv)) return *exit;
  const int n_balls =
      static_cast<int>(std::clamp<std::uint32_t>(absl::GetFlag(FLAGS_balls), 1, 300));
  Cell cell = DefaultCell();
  if (!absl::GetFlag(FLAGS_cell).empty()) {
    auto c = LoadCell(absl::GetFlag(FLAGS_cell));
    if (!c.ok()) {
      std::fprintf(stderr, "%s\n", std::string(c.status().message()).c_str());
      return 1;
    }
    cell = *c;
  }
  const MotionOptions defaults;
  const double fraction = defaults.park_limit_fraction;
  const Recipe recipe = *BuiltinRecipe("size5");

  // 1. The balls' path ends (no park moves).
  std::vector<BallEnds> balls;
  MotionOptions no_park;
  no_park.park_moves = false;
  std::printf("%-4s %-8s %-44s %s\n", "ball", "pattern", "start q1..q7", "end q1..q7");
  for (int i = 0; i < n_balls; ++i) {
    const sim::ScanSimOptions so = sim::CellBallScanOptions(absl::GetFlag(FLAGS_seed), i);
    auto scan_sim = sim::SimulateScan(so);
    if (!scan_sim.ok()) return 1;
    auto scanned = scan::RunScanStage(scan_sim->cloud, scan::ScanOptions::ForRecipe(recipe));
    if (!scanned.ok()) continue;
    auto plan = planning::PlanInkPath(scanned->groove_B, scanned->sphere.radius_mm,
                                      planning::PlannerOptions::ForRecipe(recipe));
    if (!plan.ok()) continue;
    auto input =
        MotionInputFromBallFrame(cell, plan->curves, plan->transitions, scanned->T_S_B, cell.T_W_S);
    if (!input.ok()) continue;
    input->ball_radius_mm = scanned->sphere.radius_mm;
    auto r = PlanMotion(cell, *input, no_park);
    if (!r.ok()) {
      std::printf("%-4d %s\n", i, std::string(r.status().message()).c_str());
      continue;
    }
    BallEnds b;
    b.pattern = static_cast<int>(so.pattern);
    b.start = r->trajectory.samples.front().q;
    b.end = r->trajectory.samples.back().q;
    b.radius_mm = scanned->sphere.radius_mm;
    b.input = std::move(*input);
    std::printf("%-4d %-8s", i, PatternName(b.pattern));
    for (double v : b.start) std::printf(" %6.3f", v);
    std::printf(" |");
    for (double v : b.end) std::printf(" %6.3f", v);
    std::printf("\n");
    balls.push_back(std::move(b));
  }
  if (balls.empty()) return 1;

  Report("the cell's park pose", cell, balls, cell.park);
  if (!absl::GetFlag(FLAGS_search)) return 0;

  // 2. The search: from the joints' mid-range, coordinate steps halving from 0.4 rad.
  double r_max = 0;
  for (const BallEnds& b : balls) r_max = std::max(r_max, b.radius_mm);
  auto checker = MakeFclCollisionChecker(cell, r_max);
  if (!checker.ok()) return 1;
  // The ball, holder and table kept at the margin beyond the cell's clearance; the arm's own
  // pairs at the clearance.
  const double need = cell.collision.clearance_mm + absl::GetFlag(FLAGS_margin);
  auto clear_enough = [&](const Pose& p) {
    std::string ignored;
    return PoseClearance(cell, **checker, p, true, &ignored) >= need &&
           PoseClearance(cell, **checker, p, false, &ignored) >= cell.collision.clearance_mm;
  };
  Pose park{};
  for (int j = 0; j < kRobotJoints; ++j) {
    double lo = 1e9, hi = -1e9;
    for (const BallEnds& b : balls) {
      lo = std::min({lo, b.start[j], b.end[j]});
      hi = std::max({hi, b.start[j], b.end[j]});
    }
    park[j] = 0.5 * (lo + hi);
  }
  std::string pair;
  // The pose itself at the margin; every move from and to it that is not clear costs 10 s more,
  // so the descent can leave a pose whose moves collide.
  auto cost = [&](const Pose& p) {
    return clear_enough(p) ? MeanParkSeconds(cell, balls, p, fraction) +
                                 10.0 * MovesInCollision(cell, **checker, balls, p, fraction) /
                                     static_cast<double>(balls.size())
                           : std::numeric_limits<double>::infinity();
  };
  double best = cost(park);
  if (!std::isfinite(best)) {
    park = cell.park;  // the mid-range is not clear: start from the cell's pose
    park[kTurntableAxis] = 0;
    best = cost(park);
  }
  if (!std::isfinite(best)) {
    std::printf("\nsearch: neither the joints' mid-range nor the cell's park pose is clear\n");
    return 1;
  }
  for (double step = 0.4; step >= 0.005; step *= 0.5) {
    for (bool improved = true; improved;) {
      improved = false;
      for (int j = 0; j < kRobotJoints; ++j) {
        for (double sign : {1.0, -1.0}) {
          Pose p = park;
          p[j] += sign * step;
          const double c = cost(p);
          if (c < best - 1e-4) {
            best = c;
            park = p;
            improved = true;
          }
        }
      }
    }
  }
  std::string self_pair;
  const double clear = PoseClearance(cell, **checker, park, true, &pair);
  const double self = PoseClearance(cell, **checker, park, false, &self_pair);
  std::printf(
      "\nsearch: mean park moves %.3f s per ball (the cell's pose: %.3f s); clearance at "
      "the pose %.1f mm to the ball, holder and table (%s; ball radius %.1f mm; asked "
      "%.1f), %.1f mm of the arm's own pairs (%s)\n",
      best, MeanParkSeconds(cell, balls, cell.park, fraction), clear, pair.c_str(), r_max, need,
      self, self_pair.c_str());
  Report("the searched park pose", cell, balls, park);
  return 0;
}

}  // namespace
}  // namespace inkcell::motion

int main(int argc, char** argv) { return inkcell::motion::Main(argc, argv); }
