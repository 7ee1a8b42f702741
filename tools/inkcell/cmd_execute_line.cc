// inkcell execute's flags and command line (command_lines.h); the work is cmd_execute.cc.
#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "services/motion/execution/execution_bus.h"
#include "tools/inkcell/cli_flags.h"
#include "tools/inkcell/command_lines.h"

namespace {
using Tolerance = inkcell::motion_exec::TolerancePolicy;
}  // namespace

ABSL_FLAG(std::string, trajectory, "", "trajectory CSV (from `inkcell trajectory`)");
ABSL_FLAG(std::string, data_dir, "",
          "record each run as an operation (DIR/ops, feedback in DIR/executions) and refuse an "
          "operation id already used there; needs --operation-id. Without it nothing is recorded "
          "and the same trajectory may run again");
ABSL_FLAG(std::string, operation_id, "",
          "with --data-dir: the operation's id (runs after the first of --repeat are ID/run<k>)");
ABSL_FLAG(std::string, record, "",
          "feedback CSV: t,q1..q7,valve,target_q1..q7,wkc,status (actual positions; with "
          "--repeat, runs after the first go to <stem>.run<k>.csv)");
ABSL_FLAG(std::int64_t, repeat, 1, "run the path N times and report its repeatability (Table 1)");
ABSL_FLAG(bool, dry_run, false, "validate and bring the bus to OP, never enable the drives");
ABSL_FLAG(bool, move_to_start, false,
          "first move slowly (joint space, 25 % of the limits) from the actual position to the "
          "trajectory's start");
ABSL_FLAG(double, cycle_ms, 1.0, "bus cycle in ms (must equal the trajectory's step)");
ABSL_FLAG(double, reply_timeout_cycles, Tolerance{}.reply_timeout_cycles,
          inkcell::motion_exec::kReplyTimeoutFlagHelp);
ABSL_FLAG(double, overrun_stop_cycles, Tolerance{}.overrun_stop_cycles,
          inkcell::motion_exec::kOverrunStopFlagHelp);
ABSL_FLAG(std::int64_t, wkc_error_tolerance, 0, inkcell::motion_exec::kWkcToleranceFlagHelp);
ABSL_FLAG(double, start_tolerance, 0.002, "allowed |start − actual| per axis, rad");
ABSL_FLAG(double, following_error_window, 0.03,
          "following error window per axis, rad (0x6065 and the master's own check)");
ABSL_FLAG(std::int64_t, rt_priority, 0,
          "SCHED_FIFO priority of the cycle thread (0 = normal scheduling; needs root; ignored "
          "with --bus sim, where the cycle runs on virtual time and never sleeps)");
ABSL_FLAG(std::string, sim_faults, "",
          "with --bus sim: simulator faults, ';'-separated (e.g. 'stall:2@300;estop@900')");

namespace inkcell::cli {

CommandLine ExecuteCommandLine() {
  CommandLine command_line(
      "inkcell execute",
      "usage: inkcell execute --trajectory traj.csv --bus raw:IFNAME|sim [flags]\n\n"
      "Runs a joint trajectory (traj.csv: t,q1..q7,valve) on the cell's EtherCAT bus: 7 CiA 402\n"
      "drives in cyclic synchronous position (q1..q6 robot, q7 turntable) and the ink-valve I/O\n"
      "slave. Refuses, before anything moves, a trajectory beyond the cell's limits or one whose\n"
      "start is far from the drives' actual position (--move-to-start moves there slowly\n"
      "first). Any fault (working counter, lost frame, slave leaving OP, drive fault, following\n"
      "error, e-stop, Ctrl-C) quick-stops every axis and turns the valve off. With --data-dir\n"
      "each run is an operation recorded before anything moves, as the motion service does, and\n"
      "an operation id already used is refused. Exit status 0 when the trajectory ran to the\n"
      "end, 1 when refused or stopped, 2 for usage errors.\n\n"
      "example:\n  inkcell execute --trajectory traj.csv --bus sim --record feedback.csv\n");
  command_line.TakeFlagsDefinedIn(__FILE__).Require(FLAGS_trajectory);
  command_line
      .Take(FLAGS_bus, absl::StrCat(motion_exec::kBusFlagHelp,
                                    "; sim is for machines without root or a network interface"))
      .Require(FLAGS_bus);
  command_line.Take(FLAGS_cell).Take(FLAGS_quiet, "print only the summary");
  return command_line;
}

}  // namespace inkcell::cli
