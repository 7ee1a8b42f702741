// inkcell execute --trajectory traj.csv --bus raw:IF|sim: runs a trajectory on the cell's EtherCAT
// drives (or, with --bus sim, on the slave simulator inside this process, on virtual time)
// through the execution layer the motion service uses (services/motion/execution: the same bus
// opening, tolerance policy and session; the operation ledger with --data-dir), records the
// feedback and prints a summary; --repeat N also reports the paper's Table 1 repeatability.
#include <signal.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <memory>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/command_line.h"
#include "nlohmann/json.hpp"
#include "services/motion/core/cell.h"
#include "services/motion/core/trajectory.h"
#include "services/motion/ethercat/executor.h"
#include "services/motion/ethercat/repeatability.h"
#include "services/motion/execution/execution_bus.h"
#include "services/motion/execution/execution_session.h"
#include "services/motion/execution/feedback.h"
#include "services/motion/execution/operation_ledger.h"
#include "sim/ecat/execution_simulator.h"
#include "tools/inkcell/cli_flags.h"
#include "tools/inkcell/command_lines.h"
#include "tools/inkcell/commands.h"

namespace {
using Tolerance = inkcell::motion_exec::TolerancePolicy;
}  // namespace

namespace inkcell::cli {
namespace {

namespace ec = inkcell::ethercat;

std::atomic<bool> g_interrupted{false};
extern "C" void OnSignal(int) { g_interrupted.store(true); }

// The record path of run `run` (1-based) of `runs`: the path itself for one run, otherwise
// "<stem>.run<k><ext>" for runs after the first.
std::string RecordPath(const std::string& path, int run, int runs) {
  if (runs == 1 || run == 1) return path;
  const std::size_t dot = path.rfind('.');
  const std::size_t slash = path.rfind('/');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) {
    return absl::StrCat(path, ".run", run);
  }
  return absl::StrCat(path.substr(0, dot), ".run", run, path.substr(dot));
}

nlohmann::json AxisArray(const std::array<double, motion::kAxes>& a) {
  return nlohmann::json(std::vector<double>(a.begin(), a.end()));
}

}  // namespace

int RunExecute(int argc, char** argv) {
  CommandLine command_line = ExecuteCommandLine();
  if (std::optional<int> exit = command_line.ParseForMain(argc, argv)) return *exit;
  const std::string traj_path = absl::GetFlag(FLAGS_trajectory),
                    bus_spec = absl::GetFlag(FLAGS_bus), record = absl::GetFlag(FLAGS_record),
                    cell_path = absl::GetFlag(FLAGS_cell),
                    sim_faults = absl::GetFlag(FLAGS_sim_faults),
                    data_dir = absl::GetFlag(FLAGS_data_dir),
                    operation_id = absl::GetFlag(FLAGS_operation_id);
  const std::int64_t repeat = absl::GetFlag(FLAGS_repeat),
                     rt_priority = absl::GetFlag(FLAGS_rt_priority),
                     wkc_error_tolerance = absl::GetFlag(FLAGS_wkc_error_tolerance);
  const double cycle_ms = absl::GetFlag(FLAGS_cycle_ms),
               start_tolerance = absl::GetFlag(FLAGS_start_tolerance),
               fe_window = absl::GetFlag(FLAGS_following_error_window);
  motion_exec::TolerancePolicy tolerance;
  tolerance.reply_timeout_cycles = absl::GetFlag(FLAGS_reply_timeout_cycles);
  tolerance.overrun_stop_cycles = absl::GetFlag(FLAGS_overrun_stop_cycles);
  const bool dry_run = absl::GetFlag(FLAGS_dry_run),
             move_to_start = absl::GetFlag(FLAGS_move_to_start), quiet = absl::GetFlag(FLAGS_quiet);
  auto usage = [](const absl::Status& s) {
    std::cerr << "error: " << s.message() << "\n";
    return 2;
  };
  if (repeat < 1 || repeat > 1000) {
    std::cerr << "error: --repeat " << repeat << " is outside [1, 1000]\n";
    return 2;
  }
  if (data_dir.empty() != operation_id.empty()) {
    std::cerr << "error: --data-dir and --operation-id go together\n";
    return 2;
  }
  if (!operation_id.empty()) {
    if (absl::Status s = motion_exec::OperationLedger::CheckOperationId(operation_id); !s.ok()) {
      return usage(s);
    }
  }
  const motion_exec::BusOptions bus_options{
      .spec = bus_spec, .sim_faults = sim_faults, .simulator = &ecat_sim::ExecutionSimulator()};
  if (absl::Status s = bus_options.Validate(); !s.ok()) return usage(s);
  tolerance.wkc_error_tolerance = static_cast<int>(wkc_error_tolerance);
  motion_exec::SessionOptions session_options;
  session_options.cycle_ms = cycle_ms;
  session_options.progress_period_s = 0.05;  // Ctrl-C is looked at this often
  session_options.rt_priority = static_cast<int>(rt_priority);
  session_options.tolerance = tolerance;
  session_options.start_tolerance_rad = start_tolerance;
  session_options.following_error_window_rad = fe_window;
  if (absl::Status s = session_options.Validate(); !s.ok()) return usage(s);
  const ec::ExecutorOptions opt = session_options.ExecutorOptions();

  absl::StatusOr<motion::Cell> cell = cell_path.empty()
                                          ? absl::StatusOr<motion::Cell>(motion::DefaultCell())
                                          : motion::LoadCell(cell_path);
  if (!cell.ok()) return cli::Fail("execute", cell.status());
  absl::StatusOr<motion::Trajectory> traj = motion::ReadTrajectoryCsv(traj_path, {});
  if (!traj.ok()) return cli::Fail("execute", traj.status());

  std::unique_ptr<motion_exec::OperationLedger> ledger;
  if (!data_dir.empty()) {
    absl::StatusOr<std::unique_ptr<motion_exec::OperationLedger>> l =
        motion_exec::OperationLedger::Open({.dir = data_dir});
    if (!l.ok()) return cli::Fail("execute", l.status());
    ledger = *std::move(l);
  }
  absl::StatusOr<std::unique_ptr<motion_exec::ExecutionBus>> bus =
      motion_exec::ExecutionBus::Open(bus_options);
  if (!bus.ok()) return cli::Fail("execute", bus.status());
  if (!quiet) {
    if ((*bus)->simulated()) {
      std::printf(
          "bus: in-memory — the slave simulator (7 drives + 1 I/O) runs inside this process on "
          "virtual time; no network interface is used\n");
    } else {
      std::printf("bus: %s\n", (*bus)->Describe().c_str());
    }
    if (ledger == nullptr) {
      std::printf("operations: not recorded (no --data-dir)\n");
    } else {
      std::printf("operations: recorded in %s/ops\n", data_dir.c_str());
    }
  }
  motion_exec::ExecutionSession session(**bus, *cell, session_options, ledger.get());

  struct sigaction sa {};
  sa.sa_handler = OnSignal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);

  std::vector<std::vector<std::array<double, motion::kAxes>>> path_actual;
  nlohmann::json runs_json = nlohmann::json::array();
  int exit_code = 0;
  ec::ExecutionResult last;
  std::string result_word = "completed";
  for (int run = 1; run <= repeat; ++run) {
    const bool move = move_to_start || run > 1;
    if (run == 2 && !move_to_start && !quiet) {
      std::printf("runs 2..%lld start with a slow move back to the trajectory's start\n",
                  static_cast<long long>(repeat));
    }
    ec::ExecutionControl control;
    const std::size_t total = traj->samples.size();
    auto last_print = std::chrono::steady_clock::now();
    auto on_progress = [&](const motion_exec::ExecutionProgress& p) {
      if (g_interrupted.load()) control.stop = true;
      const auto now = std::chrono::steady_clock::now();
      if (!quiet && now - last_print >= std::chrono::seconds(1) && p.phase >= 1 && p.phase < 4) {
        last_print = now;
        std::printf("run %d/%lld: %s, %lld samples sent (path %zu), cycle %lld\n", run,
                    static_cast<long long>(repeat),
                    p.phase == 1   ? "enabling"
                    : p.phase == 2 ? "running"
                                   : "stopping",
                    static_cast<long long>(p.samples_sent), total,
                    static_cast<long long>(p.cycles));
        std::fflush(stdout);
      }
    };
    const std::string op =
        operation_id.empty() || run == 1 ? operation_id : absl::StrCat(operation_id, "/run", run);
    absl::StatusOr<motion_exec::ExecutionOutcome> r = session.Run(
        {.operation_id = op, .trajectory_id = traj_path, .dry_run = dry_run, .move_to_start = move},
        *traj, &control, on_progress);
    if (!r.ok()) {
      std::cerr << "inkcell execute: refused: " << r.status().message() << "\n";
      std::printf("{\"result\":\"refused\",\"run\":%d,\"code\":\"%s\",\"reason\":%s}\n", run,
                  absl::StatusCodeToString(r.status().code()).c_str(),
                  nlohmann::json(std::string(r.status().message())).dump().c_str());
      return 1;
    }
    if (!r->feedback_csv_path.empty() && !quiet) {
      std::printf("run %d/%lld: operation %s recorded, feedback %s\n", run,
                  static_cast<long long>(repeat), op.c_str(), r->feedback_csv_path.c_str());
    }
    last = std::move(r->result);
    if (!record.empty() && !dry_run) {
      if (absl::Status s = motion_exec::WriteFeedbackCsv(
              RecordPath(record, run, static_cast<int>(repeat)), last);
          !s.ok()) {
        return cli::Fail("execute", s);
      }
    }
    // Summary of the run.
    const ec::CycleTiming timing =
        ec::ComputeCycleTiming(last.wake_ns, static_cast<std::int64_t>(opt.cycle_s * 1e9));
    result_word = last.dry_run ? (last.completed ? "dry-run ok" : "dry-run failed")
                               : (last.completed ? "completed" : "stopped");
    std::printf("run %d/%lld: %s%s%s\n", run, static_cast<long long>(repeat), result_word.c_str(),
                last.completed ? "" : ": ", last.completed ? "" : last.reason_text.c_str());
    std::printf(
        "  cycles %lld (expected WKC %u), WKC errors %lld, lost frames %lld, late cycles %lld "
        "(max %.0f µs late; period jitter p50 %.1f µs, p99 %.1f µs, max %.1f µs)\n",
        static_cast<long long>(last.cycles), last.expected_wkc,
        static_cast<long long>(last.wkc_errors), static_cast<long long>(last.lost_frames),
        static_cast<long long>(last.late_cycles), last.max_lateness_us, timing.p50_us,
        timing.p99_us, timing.max_us);
    if (last.dry_run) {
      std::printf("  would run %zu samples (%.3f s); start error %.5f rad%s\n", total,
                  total * opt.cycle_s, last.start_error_rad,
                  last.start_error_rad > opt.start_tolerance_rad ? " (a move to start first)" : "");
    } else {
      std::printf("  samples sent %lld (move to start %lld, path %zu), valve on %.3f s\n",
                  static_cast<long long>(last.samples_sent),
                  static_cast<long long>(last.move_samples), total, last.valve_on_s);
      std::printf("  max following error:");
      for (int j = 0; j < motion::kAxes; ++j) {
        std::printf(" q%d %.5f rad (%lld)", j + 1,
                    last.max_following_error_counts[j] / opt.counts_per_rad[j],
                    static_cast<long long>(last.max_following_error_counts[j]));
      }
      std::printf("\n");
    }
    if (!last.cleanup_error.empty()) std::printf("  note: %s\n", last.cleanup_error.c_str());
    std::fflush(stdout);
    std::array<double, motion::kAxes> fe_rad{};
    for (int j = 0; j < motion::kAxes; ++j) {
      fe_rad[j] = last.max_following_error_counts[j] / opt.counts_per_rad[j];
    }
    runs_json.push_back(
        {{"run", run},
         {"result", result_word},
         {"reason", last.completed ? "" : last.reason_text},
         {"stop_reason", ec::StopReasonName(last.reason)},
         {"cycles", last.cycles},
         {"wkc_errors", last.wkc_errors},
         {"lost_frames", last.lost_frames},
         {"late_cycles", last.late_cycles},
         {"jitter_us", {{"p50", timing.p50_us}, {"p99", timing.p99_us}, {"max", timing.max_us}}},
         {"max_following_error_rad", AxisArray(fe_rad)},
         {"max_following_error_counts", last.max_following_error_counts},
         {"valve_on_s", last.valve_on_s},
         {"samples_sent", last.samples_sent}});
    if (!last.completed) {
      std::cerr << "inkcell execute: " << result_word << ": " << last.reason_text << "\n";
      exit_code = 1;
      break;
    }
    if (!last.dry_run) {
      std::vector<std::array<double, motion::kAxes>> actual(total);
      for (const ec::FeedbackRow& row : last.feedback) {
        if (row.phase != ec::RowPhase::kRun) continue;
        const std::int64_t k = row.sample - last.move_samples;
        if (k >= 0 && k < static_cast<std::int64_t>(total)) actual[k] = row.q;
      }
      path_actual.push_back(std::move(actual));
    }
    if (g_interrupted.load()) break;
  }

  nlohmann::json summary = {{"result", result_word},   {"runs", runs_json.size()},
                            {"trajectory", traj_path}, {"samples", traj->samples.size()},
                            {"bus", (*bus)->name()},   {"per_run", runs_json}};
  if (path_actual.size() >= 2) {
    absl::StatusOr<ec::RepeatabilityReport> rep = ec::ComputeRepeatability(path_actual, *cell);
    if (!rep.ok()) return cli::Fail("execute", rep.status());
    std::printf("repeatability over %d runs (pen tip in the robot base frame, mm; Table 1):\n",
                rep->runs);
    std::printf("  %-8s %10s %10s %10s %12s\n", "point", "sigma_x", "sigma_y", "sigma_z",
                "spatial");
    auto row = [](const char* name, const ec::PointRepeatability& p) {
      std::printf("  %-8s %10.5f %10.5f %10.5f %12.5f\n", name, p.sigma_x_mm, p.sigma_y_mm,
                  p.sigma_z_mm, p.spatial_mm);
    };
    row("start", rep->start);
    row("middle", rep->middle);
    row("end", rep->end);
    std::printf("  %-8s %10.5f %10.5f %10.5f %12.5f  (mean over %zu points; max %.5f)\n", "all",
                rep->mean_sigma_x_mm, rep->mean_sigma_y_mm, rep->mean_sigma_z_mm,
                rep->mean_spatial_mm, rep->points, rep->max_spatial_mm);
    auto point = [](const ec::PointRepeatability& p) {
      return nlohmann::json{{"sample", p.sample},
                            {"sigma_x_mm", p.sigma_x_mm},
                            {"sigma_y_mm", p.sigma_y_mm},
                            {"sigma_z_mm", p.sigma_z_mm},
                            {"spatial_mm", p.spatial_mm}};
    };
    summary["repeatability"] = {{"runs", rep->runs},
                                {"start", point(rep->start)},
                                {"middle", point(rep->middle)},
                                {"end", point(rep->end)},
                                {"all",
                                 {{"mean_sigma_x_mm", rep->mean_sigma_x_mm},
                                  {"mean_sigma_y_mm", rep->mean_sigma_y_mm},
                                  {"mean_sigma_z_mm", rep->mean_sigma_z_mm},
                                  {"mean_spatial_mm", rep->mean_spatial_mm},
                                  {"max_spatial_mm", rep->max_spatial_mm}}}};
  }
  std::printf("%s\n", summary.dump().c_str());
  std::fflush(stdout);
  return exit_code;
}

}  // namespace inkcell::cli
