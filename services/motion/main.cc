// inkcell-motiond: the motion service daemon (inkcell.v1.MotionService): plan → robot +
// turntable trajectory, and its execution over EtherCAT on the bus named by --bus (required):
// raw:IFNAME, a raw socket on that interface on the wall clock, or sim, the slave simulator
// inside this process on virtual time: inkcell-motiond-sim only, this main linked with the
// simulator (sim/ecat) instead of no_simulator.cc. See common/rpc/daemon_main.h for start-up,
// shutdown and exit statuses (2 for a bad command line, a missing or unknown --bus among them;
// 1 when the bus or the data directory cannot be opened, or for --bus sim without a simulator),
// and services/motion/execution/ for the rules.
//
//   inkcell-motiond --listen 127.0.0.1:7003 --data-dir DATA --plan-data PLANNING_DATA --bus
//   raw:eth1 # prints "listening on 127.0.0.1:7003 (bus: raw socket on eth1)"
#include <sys/mman.h>

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "common/retention_flags.h"
#include "common/rpc/daemon_main.h"
#include "common/rpc/log.h"
#include "services/motion/execution/execution_bus.h"
#include "services/motion/server/motion_service.h"

namespace {
using Defaults = inkcell::motion_server::MotionServiceOptions;
}  // namespace

ABSL_FLAG(std::string, data_dir, Defaults{}.data_dir,
          "trajectories, operation records and feedback (DIR/trajectories, DIR/ops, "
          "DIR/executions)");
ABSL_FLAG(std::string, plan_data, Defaults{}.plan_data,
          "the planning service's data dir (plans/<plan_id>/plan.json)");
ABSL_FLAG(std::string, cell, Defaults{}.cell_path, "cell JSON (default: the built-in cell)");
ABSL_FLAG(std::string, bus, "", inkcell::motion_exec::kBusFlagHelp);
ABSL_FLAG(std::string, sim_faults, "",
          "with --bus sim: simulator faults, ';'-separated (e.g. 'estop@500')");
ABSL_FLAG(double, cycle_ms, Defaults{}.cycle_ms, "bus cycle, ms");
ABSL_FLAG(int, rt_priority, Defaults{}.rt_priority,
          "SCHED_FIFO priority of the bus cycle thread (0 = normal; needs root; not with --bus "
          "sim, whose virtual-time cycle never sleeps)");
ABSL_FLAG(double, reply_timeout_cycles, Defaults{}.tolerance.reply_timeout_cycles,
          inkcell::motion_exec::kReplyTimeoutFlagHelp);
ABSL_FLAG(double, overrun_stop_cycles, Defaults{}.tolerance.overrun_stop_cycles,
          inkcell::motion_exec::kOverrunStopFlagHelp);
ABSL_FLAG(int, wkc_error_tolerance, Defaults{}.tolerance.wkc_error_tolerance,
          inkcell::motion_exec::kWkcToleranceFlagHelp);
ABSL_FLAG(bool, keep_bus_up, Defaults{}.keep_bus_up,
          "keep the EtherCAT bus in OP between executions, the drives holding the last one's end "
          "(false: every execution brings the bus up and leaves it in INIT)");
ABSL_FLAG(int, max_execute_streams, Defaults{}.max_execute_streams,
          "Execute streams open at once (each holds a thread); more get RESOURCE_EXHAUSTED");
ABSL_FLAG(std::uint64_t, max_trajectory_samples, Defaults{}.max_trajectory_samples,
          "longest trajectory planned or executed, in bus cycles (2000000 = 2000 s at 1 ms); "
          "longer is RESOURCE_EXHAUSTED");

int main(int argc, char** argv) {
  namespace mx = inkcell::motion_exec;
  // Chosen at link time: none in the production inkcell-motiond, the slave simulator in
  // inkcell-motiond-sim.
  const mx::Simulator* simulator = mx::DaemonSimulator();
  inkcell::rpc::ServerOptions defaults;
  defaults.listen = "127.0.0.1:7003";
  inkcell::rpc::Daemon daemon(
      simulator != nullptr ? "inkcell-motiond-sim" : "inkcell-motiond",
      absl::StrCat(
          "The motion service: plan -> joint trajectory of the robot and the turntable, and its "
          "execution on CiA 402 drives over EtherCAT with the ink valve; one execution at a "
          "time, each operation id at most once (inkcell.v1.MotionService). ",
          simulator != nullptr
              ? "This is inkcell-motiond-sim: the EtherCAT slave simulator is built in for --bus "
                "sim (simulated cells, the demo, tests), never for a real cell."
              : "This is the production build: no simulator, --bus raw:IFNAME; --bus sim is "
                "inkcell-motiond-sim's."),
      "inkcell-motiond --listen 127.0.0.1:7003 --data-dir DATA --plan-data PLANNING_DATA --bus "
      "raw:eth1",
      defaults);
  daemon.command_line().Take(FLAGS_bus, absl::StrCat(mx::kBusFlagHelp, " (required)"));
  inkcell::TakeRetentionFlags(daemon.command_line());
  if (std::optional<int> exit = daemon.ParseFlags(argc, argv)) return *exit;
  inkcell::motion_server::MotionServiceOptions options;
  options.data_dir = absl::GetFlag(FLAGS_data_dir);
  options.plan_data = absl::GetFlag(FLAGS_plan_data);
  options.cell_path = absl::GetFlag(FLAGS_cell);
  options.bus.spec = absl::GetFlag(FLAGS_bus);
  options.bus.sim_faults = absl::GetFlag(FLAGS_sim_faults);
  options.cycle_ms = absl::GetFlag(FLAGS_cycle_ms);
  options.rt_priority = absl::GetFlag(FLAGS_rt_priority);
  options.tolerance.reply_timeout_cycles = absl::GetFlag(FLAGS_reply_timeout_cycles);
  options.tolerance.overrun_stop_cycles = absl::GetFlag(FLAGS_overrun_stop_cycles);
  options.tolerance.wkc_error_tolerance = absl::GetFlag(FLAGS_wkc_error_tolerance);
  options.keep_bus_up = absl::GetFlag(FLAGS_keep_bus_up);
  options.max_execute_streams = absl::GetFlag(FLAGS_max_execute_streams);
  options.max_trajectory_samples =
      static_cast<std::size_t>(absl::GetFlag(FLAGS_max_trajectory_samples));
  options.bus.simulator = simulator;
  // A missing or unknown bus is a command-line error (exit 2) before anything starts.
  absl::StatusOr<mx::BusSpec> bus = mx::ParseBusSpec(options.bus.spec);
  if (!bus.ok()) return daemon.Fail(bus.status());
  if (bus->kind == mx::BusSpec::Kind::kSim && simulator == nullptr) {
    return daemon.Fail(absl::FailedPreconditionError(
        "--bus sim: this build has no slave simulator; run inkcell-motiond-sim for a simulated "
        "cell, or use --bus raw:IFNAME"));
  }
  if (options.rt_priority > 0 && ::mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
    // Real-time cycles want no page faults; without the right (CAP_IPC_LOCK) it runs on.
    std::fprintf(stderr, "inkcell-motiond: mlockall failed (%s); memory stays pageable\n",
                 std::strerror(errno));
  }
  auto server = daemon.CreateServer();
  if (!server.ok()) return daemon.Fail(server.status());
  options.metrics = &(*server)->metrics();
  auto service = inkcell::motion_server::MakeMotionService(options, &(*server)->pool());
  if (!service.ok()) return daemon.Fail(service.status());
  (*server)->AddService(*std::move(service), inkcell::motion_server::kMotionServiceName,
                        inkcell::motion_server::MotionServiceRoles());
  (*server)->WatchFreeSpace(options.data_dir);
  // The operation records (ops/) stay: they keep an operation from ever running twice.
  auto janitor = inkcell::StartJanitorFromFlags(
      {{.kind = "trajectories", .dir = options.data_dir + "/trajectories"},
       {.kind = "executions", .dir = options.data_dir + "/executions"}},
      [](absl::string_view line) { inkcell::rpc::Log(inkcell::rpc::LogLevel::kInfo, line); });
  if (!janitor.ok()) return daemon.Fail(janitor.status());
  return daemon.Serve(**server,
                      {.listening_suffix = absl::StrCat(" (bus: ", mx::DescribeBus(*bus), ")")});
}
