// inkcell trajectory --plan plan.json --out traj.csv: the motion stage's planner on one plan.
#include <chrono>
#include <cstdio>
#include <iostream>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "common/command_line.h"
#include "common/file_util.h"
#include "common/recipe.h"
#include "common/resource_usage.h"
#include "common/stopwatch.h"
#include "nlohmann/json.hpp"
#include "services/motion/core/motion_planner.h"
#include "services/motion/core/trajectory_plot.h"
#include "services/planning/core/plan_artifact.h"
#include "tools/inkcell/cli_flags.h"
#include "tools/inkcell/command_lines.h"
#include "tools/inkcell/commands.h"

namespace inkcell::cli {
namespace {

nlohmann::json Array7(const std::array<double, 7>& a) {
  return nlohmann::json::array({a[0], a[1], a[2], a[3], a[4], a[5], a[6]});
}

}  // namespace

int RunTrajectory(int argc, char** argv) {
  CommandLine command_line = TrajectoryCommandLine();
  if (std::optional<int> exit = command_line.ParseForMain(argc, argv)) return *exit;
  const std::string plan_path = absl::GetFlag(FLAGS_plan), out = absl::GetFlag(FLAGS_out),
                    cell_path = absl::GetFlag(FLAGS_cell),
                    report_path = absl::GetFlag(FLAGS_report),
                    plot_path = absl::GetFlag(FLAGS_plot),
                    recipe_name = absl::GetFlag(FLAGS_recipe);
  const double ink_speed = absl::GetFlag(FLAGS_ink_speed);
  const bool quiet = absl::GetFlag(FLAGS_quiet);
  // Checked before anything is read: NaN, inf, negative and too slow are refused (too slow
  // would size an enormous trajectory).
  if (ink_speed != 0 &&
      !(ink_speed >= motion::kMinInkSpeedMmS && ink_speed <= motion::kMaxInkSpeedMmS)) {
    return cli::Fail("trajectory",
                     absl::InvalidArgumentError(absl::StrCat(
                         "--ink-speed: ", ink_speed, " mm/s is outside ", motion::kMinInkSpeedMmS,
                         "–", motion::kMaxInkSpeedMmS, " mm/s")));
  }

  absl::StatusOr<motion::Cell> cell = cell_path.empty()
                                          ? absl::StatusOr<motion::Cell>(motion::DefaultCell())
                                          : motion::LoadCell(cell_path);
  if (!cell.ok()) return cli::Fail("trajectory", cell.status());
  absl::StatusOr<Recipe> recipe = LoadRecipe(recipe_name);
  if (!recipe.ok()) return cli::Fail("trajectory", recipe.status());
  const auto t0 = Clock::now();
  absl::StatusOr<planning::PlanArtifact> plan = planning::ReadPlanArtifact(plan_path);
  if (!plan.ok()) return cli::Fail("trajectory", plan.status());
  const Eigen::Isometry3d T_W_S = plan->T_W_S.value_or(cell->T_W_S);
  absl::StatusOr<motion::MotionInput> input =
      motion::MotionInputFromScanFrame(*cell, plan->curves, plan->transitions, plan->T_S_B, T_W_S);
  if (!input.ok()) return cli::Fail("trajectory", input.status());
  motion::MotionOptions options;
  options.ink_speed_mm_s = ink_speed != 0 ? ink_speed : recipe->ink_speed_mm_s;
  input->ball_radius_mm = plan->radius_mm;
  const std::string collisions = absl::GetFlag(FLAGS_collisions);
  if (collisions == "off") {
    options.collisions = motion::CollisionPolicy::kOff;
  } else if (collisions == "refuse") {
    options.collisions = motion::CollisionPolicy::kRefuse;
  } else if (collisions == "report") {
    options.collisions = motion::CollisionPolicy::kReport;
  } else {
    return cli::Fail("trajectory",
                     absl::InvalidArgumentError(absl::StrCat("--collisions: '", collisions,
                                                             "' is not refuse, report or off")));
  }
  const auto t1 = Clock::now();
  absl::StatusOr<motion::MotionResult> r = motion::PlanMotion(*cell, *input, options);
  if (!r.ok()) return cli::Fail("trajectory", r.status());
  const auto t2 = Clock::now();
  const motion::MotionReport& rep = r->report;

  if (!report_path.empty()) {
    nlohmann::json bindings = nlohmann::json::array();
    for (const auto& b : rep.bindings) {
      bindings.push_back({{"t_start_s", b.t_start_s},
                          {"t_end_s", b.t_end_s},
                          {"axis", absl::StrCat("q", b.axis + 1)},
                          {"kind", b.kind},
                          {"where", b.where},
                          {"speed_ratio", b.speed_ratio}});
    }
    nlohmann::json pairs = nlohmann::json::array();
    for (const motion::PairClearance& c : rep.clearances) {
      pairs.push_back({{"a", c.a},
                       {"b", c.b},
                       {"min_mm", c.min_mm},
                       {"lower_bound_mm", c.lower_bound_mm},
                       {"sample", c.sample},
                       {"t_s", r->trajectory.samples[c.sample].t}});
    }
    const nlohmann::json collisions_json = {
        {"policy", collisions},
        {"clearance_mm", rep.clearance_mm},
        {"ball_radius_mm", rep.ball_radius_mm},
        {"ball_radius_source", rep.ball_radius_source},
        {"min_clearance_mm", rep.min_clearance_mm},
        {"min_clearance_pair", rep.min_clearance_pair},
        {"min_clearance_sample", rep.min_clearance_sample},
        {"min_clearance_t_s", rep.min_clearance_t_s},
        {"min_clearance_where", rep.min_clearance_where},
        {"first_collision", rep.collision},
        {"roll_offset_rad", rep.roll_offset_rad},
        {"azimuth_offset_rad", rep.azimuth_offset_rad},
        {"curve_roll_offsets_rad", rep.curve_roll_offsets_rad},
        {"curve_azimuth_offsets_rad", rep.curve_azimuth_offsets_rad},
        {"ik_branch", rep.ik_branch},
        {"choices_tried", rep.avoidance_candidates},
        {"distance_queries", rep.collision_queries},
        {"check_ms", rep.collision_check_ms},
        {"pairs", pairs}};
    nlohmann::json j = {{"cycle_time_s", rep.cycle_time_s},
                        {"park_in_s", rep.park_in_s},
                        {"park_moves_via", rep.park_moves_via},
                        {"park_out_s", rep.park_out_s},
                        {"lower_bound_s", rep.lower_bound_s},
                        {"inked_length_mm", rep.inked_length_mm},
                        {"transition_length_mm", rep.transition_length_mm},
                        {"ink_speed_mm_s", rep.ink_speed_mm_s},
                        {"limits",
                         {{"vel", Array7(rep.vel_limits)},
                          {"acc", Array7(rep.acc_limits)},
                          {"jerk", Array7(rep.jerk_limits)}}},
                        {"max_vel", Array7(rep.max_vel)},
                        {"max_acc", Array7(rep.max_acc)},
                        {"max_jerk", Array7(rep.max_jerk)},
                        {"max_vel_ratio", rep.max_vel_ratio},
                        {"max_acc_ratio", rep.max_acc_ratio},
                        {"max_jerk_ratio", rep.max_jerk_ratio},
                        {"jerk_window_s", rep.jerk_window_s},
                        {"corner_stops", rep.corner_stops},
                        {"table_travel_rad", rep.table_travel_rad},
                        {"min_wrist_singularity", rep.min_wrist_singularity},
                        {"bus_cycle_s", r->trajectory.cycle_s},
                        {"samples", r->trajectory.samples.size()},
                        {"path_samples", rep.path_samples},
                        {"limits_bind", bindings},
                        {"collisions", collisions_json},
                        {"cell", cell->name},
                        {"plan", plan_path},
                        {"timings_ms",
                         {{"read_plan", MillisecondsBetween(t0, t1)},
                          {"plan_motion", MillisecondsBetween(t1, t2)}}},
                        {"peak_rss_mb", PeakRssMb()}};
    if (absl::Status s = WriteFileAtomic(report_path, j.dump(2) + "\n"); !s.ok())
      return cli::Fail("trajectory", s);
  }
  if (!plot_path.empty()) {
    motion::TrajectoryPlotMarks marks;
    if (!rep.clearances.empty()) {
      marks.min_clearance_sample = rep.min_clearance_sample;
      marks.min_clearance_label =
          absl::StrCat("min clearance ", rep.min_clearance_mm, " mm, ", rep.min_clearance_pair);
    }
    if (absl::Status s = motion::WriteTrajectoryPlot(plot_path, r->trajectory, cell->limits, marks);
        !s.ok()) {
      return cli::Fail("trajectory", s);
    }
  }
  if (absl::Status s = motion::WriteTrajectoryCsv(out, r->trajectory); !s.ok())
    return cli::Fail("trajectory", s);
  if (!quiet) {
    std::printf(
        "trajectory: %zu samples at %.1f ms, cycle time %.2f s (lower bound %.2f s), "
        "%.0f mm inked at %.0f mm/s\n",
        r->trajectory.samples.size(), 1000 * r->trajectory.cycle_s, rep.cycle_time_s,
        rep.lower_bound_s, rep.inked_length_mm, rep.ink_speed_mm_s);
    std::printf(
        "limits: max %.0f %% of a velocity limit, %.0f %% of an acceleration limit, %.0f %% of a "
        "jerk limit; %zu stretch(es) where a joint limit sets the speed; turntable %.1f rad\n",
        100 * rep.max_vel_ratio, 100 * rep.max_acc_ratio, 100 * rep.max_jerk_ratio,
        rep.bindings.size(), rep.table_travel_rad);
    if (!rep.clearances.empty()) {
      std::printf("collisions: closest %s %.2f mm at %.3f s (%s); clearance %.1f mm%s%s\n",
                  rep.min_clearance_pair.c_str(), rep.min_clearance_mm, rep.min_clearance_t_s,
                  rep.min_clearance_where.c_str(), rep.clearance_mm,
                  rep.collision.empty() ? "" : "; COLLISION: ", rep.collision.c_str());
    }
    std::printf("-> %s\n", out.c_str());
  }
  return 0;
}

}  // namespace inkcell::cli
