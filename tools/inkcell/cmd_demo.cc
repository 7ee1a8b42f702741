// inkcell demo: the cell in simulation on generated balls, one process.
//
// Today this runs the stages that exist — simulated scan → scan stage → planning stage — on N
// generated balls, judges every plan against the simulator's ground truth and writes the
// artifacts (scan, plan JSON, preview PNG) into the work directory. The motion, EtherCAT,
// inspection and job stages join this command as they land.
#include <sys/stat.h>

#include <chrono>
#include <cstdio>
#include <iostream>

#include "absl/strings/str_cat.h"
#include "common/cloud_io.h"
#include "common/file_util.h"
#include "common/json_util.h"
#include "common/stopwatch.h"
#include "services/motion/core/motion_planner.h"
#include "services/planning/core/planner.h"
#include "services/planning/core/preview.h"
#include "tools/inkcell/args.h"
#include "tools/inkcell/commands.h"
#include "tools/inkcell/reports.h"
#include "tools/sim/path_truth.h"
#include "tools/sim/scan_simulator.h"

namespace inkcell::cli {
namespace {

absl::Status MakeDirs(const std::string& dir) {
  std::string path;
  for (std::size_t i = 0; i <= dir.size(); ++i) {
    if (i == dir.size() || dir[i] == '/') {
      if (!path.empty() && ::mkdir(path.c_str(), 0755) != 0 && errno != EEXIST) {
        return absl::PermissionDeniedError(absl::StrCat("cannot create directory '", path, "'"));
      }
    }
    if (i < dir.size()) path.push_back(dir[i]);
  }
  return absl::OkStatus();
}

struct BallOutcome {
  bool ok = false;
  std::string error;
  nlohmann::json summary;
};

BallOutcome RunBall(int index, std::uint64_t seed, const std::string& dir, bool write_files) {
  BallOutcome out;
  const std::string id = absl::StrCat("ball-", index + 1);
  sim::ScanSimOptions so;
  so.seed = seed;
  so.pattern = static_cast<sim::GroovePattern>(index % 3);
  so.logos = 1 + index % 2;
  so.logo_radius_deg = so.pattern == sim::GroovePattern::kPaper ? 22 : 15;
  so.noise_sigma_mm = 0.05;
  so.outlier_fraction = 0.01;
  so.random_pose = false;  // on the default cell's holder, in a random orientation
  so.random_rotation = true;
  auto scan_sim = sim::SimulateScan(so);
  if (!scan_sim.ok()) {
    out.error = std::string(scan_sim.status().message());
    return out;
  }
  const std::string prefix = absl::StrCat(dir, "/", id);
  if (write_files) {
    if (absl::Status s = WritePly(prefix + ".ply", scan_sim->cloud, {}); !s.ok()) {
      out.error = std::string(s.message());
      return out;
    }
  }
  const Recipe recipe = *BuiltinRecipe("size5");
  const auto t0 = Clock::now();
  auto scanned = scan::RunScanStage(scan_sim->cloud, scan::ScanOptions::ForRecipe(recipe));
  if (!scanned.ok()) {
    out.error = absl::StrCat("scan: ", scanned.status().message());
    return out;
  }
  auto plan = planning::PlanInkPath(scanned->groove_B, scanned->sphere.radius_mm,
                                    planning::PlannerOptions::ForRecipe(recipe));
  const double ms = MillisecondsSince(t0);
  if (!plan.ok()) {
    out.error = absl::StrCat("plan: ", plan.status().message());
    return out;
  }
  // Motion: the trajectory in the default cell.
  const motion::Cell cell = motion::DefaultCell();
  auto input = motion::MotionInputFromBallFrame(cell, plan->curves, plan->transitions,
                                                scanned->T_S_B, cell.T_W_S);
  if (!input.ok()) {
    out.error = absl::StrCat("motion: ", input.status().message());
    return out;
  }
  motion::MotionOptions mo;
  mo.ink_speed_mm_s = recipe.ink_speed_mm_s;
  auto traj = motion::PlanMotion(cell, *input, mo);
  if (!traj.ok()) {
    out.error = absl::StrCat("motion: ", traj.status().message());
    return out;
  }
  if (write_files) {
    if (absl::Status st = motion::WriteTrajectoryCsv(prefix + ".traj.csv", traj->trajectory);
        !st.ok()) {
      out.error = std::string(st.message());
      return out;
    }
  }
  std::vector<std::vector<Eigen::Vector3d>> curves;
  std::vector<bool> closed;
  for (const auto& c : plan->curves) {
    std::vector<Eigen::Vector3d> ps;
    for (const auto& p : c.points) ps.push_back(scanned->T_S_B * p);
    curves.push_back(std::move(ps));
    closed.push_back(c.closed);
  }
  const sim::PathScore score = sim::ScorePath(curves, closed, scan_sim->truth);
  const double centre_err = (scanned->sphere.center - scan_sim->truth.center_mm).norm();
  std::string preview_path;
  if (write_files) {
    nlohmann::json plan_json = PlanReport(*scanned, *plan, std::nullopt);
    plan_json["scan"] = ScanReport(*scanned);
    if (absl::Status s = WriteFileAtomic(prefix + ".plan.json", plan_json.dump() + "\n"); !s.ok()) {
      out.error = std::string(s.message());
      return out;
    }
    planning::PreviewInput pin;
    pin.cloud_B = scanned->cleaned_B;
    pin.radius_mm = scanned->sphere.radius_mm;
    pin.curves = plan->curves;
    pin.transitions = plan->transitions;
    pin.title = absl::StrCat(id, " (", sim::GroovePatternName(so.pattern), ", seed ", seed, ")");
    preview_path = prefix + ".plan.png";
    if (absl::Status s = planning::WritePlanPreview(preview_path, pin, {}); !s.ok()) {
      out.error = std::string(s.message());
      return out;
    }
  }
  out.ok = score.curves == score.grooves && score.distinct_grooves == score.grooves;
  if (!out.ok) out.error = absl::StrCat(score.curves, " curves for ", score.grooves, " grooves");
  out.summary = {{"ball", id},
                 {"pattern", sim::GroovePatternName(so.pattern)},
                 {"seed", seed},
                 {"state", out.ok ? "TRAJECTORY" : "FAILED"},
                 {"fit_rms_mm", scanned->sphere.rms_residual_mm},
                 {"centre_error_mm", centre_err},
                 {"curves", plan->curves.size()},
                 {"grooves", score.grooves},
                 {"inked_length_mm", plan->stats.inked_length_mm},
                 {"path_rms_mm", score.rms_mm},
                 {"path_max_mm", score.max_mm},
                 {"covered", score.covered},
                 {"scan_plan_ms", ms},
                 {"cycle_time_s", traj->report.cycle_time_s},
                 {"cycle_lower_bound_s", traj->report.lower_bound_s},
                 {"max_vel_ratio", traj->report.max_vel_ratio},
                 {"max_acc_ratio", traj->report.max_acc_ratio},
                 {"preview", preview_path}};
  std::printf(
      "%s  %-7s  %s  fit rms %.3f mm, centre error %.4f mm | %zu curves (%d grooves), %.0f mm "
      "inked | path vs truth: rms %.3f mm, max %.3f mm, covered %.1f %% | %.0f ms\n",
      id.c_str(), std::string(sim::GroovePatternName(so.pattern)).c_str(),
      out.ok ? "PLANNED" : "FAILED ", scanned->sphere.rms_residual_mm, centre_err,
      plan->curves.size(), score.grooves, plan->stats.inked_length_mm, score.rms_mm, score.max_mm,
      100 * score.covered, ms);
  for (const auto& c : plan->curves) {
    std::printf("          %-8s %-6s %6.1f mm\n", c.name.c_str(), c.closed ? "closed" : "open",
                c.length_mm);
  }
  std::printf(
      "          trajectory: cycle %.2f s (lower bound %.2f s) at %.0f mm/s; max %.0f %% "
      "of a velocity and %.0f %% of an acceleration limit\n",
      traj->report.cycle_time_s, traj->report.lower_bound_s, mo.ink_speed_mm_s,
      100 * traj->report.max_vel_ratio, 100 * traj->report.max_acc_ratio);
  if (!preview_path.empty()) std::printf("          preview: %s\n", preview_path.c_str());
  std::fflush(stdout);
  return out;
}

}  // namespace

int RunDemo(int argc, char** argv) {
  std::int64_t balls = 3, seed = 1;
  std::string workdir = "out/demo";
  bool no_files = false;
  Args args("inkcell demo [--balls N] [--workdir DIR] [--seed S]",
            "Runs the cell in simulation on N generated balls (patterns paper, 8-panel,\n"
            "12-panel in turn, with logos, noise and outliers): simulated scan -> scan stage ->\n"
            "planning stage, each plan judged against the simulator's ground truth. Prints one\n"
            "block per ball and, as the last line, a JSON summary. Stages still to come (motion,\n"
            "EtherCAT execution, inspection, the job service) are listed as not run.");
  args.AddInt("balls", &balls, "number of balls");
  args.AddInt("seed", &seed, "seed of the first ball (ball k uses seed + k)");
  args.AddString("workdir", &workdir, "directory for the artifacts (created if missing)");
  args.AddBool("no-files", &no_files, "write no artifacts");
  if (int rc = args.Parse(argc, argv); rc >= 0) return rc;
  if (balls < 1 || balls > 1000) {
    std::cerr << "inkcell demo: --balls must be in [1, 1000], got " << balls << "\n";
    return 2;
  }
  if (!no_files) {
    if (absl::Status s = MakeDirs(workdir); !s.ok()) {
      return Fail("demo", s);
    }
  }
  std::printf(
      "inkcell demo: %lld ball(s); stages: scan, plan (motion, execution, inspection, "
      "jobs: not built yet)\n",
      static_cast<long long>(balls));
  nlohmann::json per_ball = nlohmann::json::array();
  int ok = 0;
  for (int i = 0; i < balls; ++i) {
    std::printf("[%d/%lld] ", i + 1, static_cast<long long>(balls));
    BallOutcome b = RunBall(i, static_cast<std::uint64_t>(seed + i), workdir, !no_files);
    if (!b.ok) std::printf("ball-%d FAILED: %s\n", i + 1, b.error.c_str());
    ok += b.ok;
    per_ball.push_back(b.summary.is_null() ? nlohmann::json{{"ball", i + 1}, {"error", b.error}}
                                           : b.summary);
  }
  nlohmann::json summary = {{"balls", balls},
                            {"planned", ok},
                            {"failed", balls - ok},
                            {"workdir", no_files ? "" : workdir},
                            {"stages_run", {"scan", "plan", "trajectory"}},
                            {"stages_not_built", {"execute", "inspect", "jobs"}},
                            {"per_ball", per_ball}};
  std::printf("%s\n", summary.dump().c_str());
  return ok == balls ? 0 : 1;
}

}  // namespace inkcell::cli
