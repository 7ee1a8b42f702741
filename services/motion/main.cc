// inkcell-motiond: the motion service daemon (inkcell.v1.MotionService): plan → robot +
// turntable trajectory, and its execution over EtherCAT (a raw socket on --interface, on the
// wall clock; or the slave simulator inside this process, on virtual time, when no interface is
// given).
//
//   inkcell-motiond --listen 127.0.0.1:7003 --data-dir DATA --plan-data PLANNING_DATA
//                   [--interface eth1]
#include <sys/mman.h>

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <iostream>

#include "common/rpc/flags.h"
#include "common/rpc/log.h"
#include "common/rpc/server.h"
#include "services/motion/server/motion_service.h"

int main(int argc, char** argv) {
  inkcell::rpc::BlockShutdownSignals();
  inkcell::rpc::SetLogService("inkcell-motiond");
  inkcell::rpc::ServerOptions server_options;
  server_options.listen = "127.0.0.1:7003";
  inkcell::motion_server::MotionServiceOptions options;
  std::uint64_t max_trajectory_samples = options.max_trajectory_samples;
  inkcell::rpc::FlagSet flags(
      "inkcell-motiond",
      "The motion service: plan -> joint trajectory of the robot and the turntable, and its "
      "execution on CiA 402 drives over EtherCAT with the ink valve; one execution at a time, "
      "each operation id at most once (inkcell.v1.MotionService).");
  inkcell::rpc::AddServerFlags(&flags, &server_options);
  flags.AddString("data-dir", &options.data_dir,
                  "trajectories, operation records and feedback (DIR/trajectories, DIR/ops, "
                  "DIR/executions)");
  flags.AddString("plan-data", &options.plan_data,
                  "the planning service's data dir (plans/<plan_id>/plan.json)");
  flags.AddString("cell", &options.cell_path, "cell JSON (default: the built-in cell)");
  flags.AddString("interface", &options.interface,
                  "network interface of the EtherCAT bus (needs root); empty: the slave "
                  "simulator inside this process");
  flags.AddString("sim-faults", &options.sim_faults,
                  "faults for the in-process simulator, ';'-separated (e.g. 'estop@500')");
  flags.AddDouble("cycle-ms", &options.cycle_ms, "bus cycle, ms");
  flags.AddInt("rt-priority", &options.rt_priority,
               "SCHED_FIFO priority of the bus cycle thread (0 = normal; needs root; not with the "
               "in-process simulator, whose virtual-time cycle never sleeps)");
  flags.AddDouble("reply-timeout-cycles", &options.reply_timeout_cycles,
                  "how long a cycle waits for its reply, in bus cycles");
  flags.AddDouble("overrun-stop-cycles", &options.overrun_stop_cycles,
                  "stop when the cycle thread wakes this many cycles late (0: 50; the "
                  "in-process simulator runs on virtual time, where no cycle is late)");
  flags.AddInt("wkc-error-tolerance", &options.wkc_error_tolerance,
               "consecutive cycles with a lost reply or a wrong working counter tolerated "
               "before the motion stops");
  flags.AddInt("max-execute-streams", &options.max_execute_streams,
               "Execute streams open at once (each holds a thread); more get RESOURCE_EXHAUSTED");
  flags.AddUint64("max-trajectory-samples", &max_trajectory_samples,
                  "longest trajectory planned or executed, in bus cycles (2000000 = 2000 s at "
                  "1 ms); longer is RESOURCE_EXHAUSTED");
  if (absl::Status s = flags.Parse(argc, argv); !s.ok()) {
    std::cerr << "inkcell-motiond: " << s.message() << "\n(see --help)\n";
    return 2;
  }
  if (flags.help_requested()) {
    std::cout << flags.Help();
    return 0;
  }
  options.max_trajectory_samples = static_cast<std::size_t>(max_trajectory_samples);
  if (options.rt_priority > 0 && ::mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
    // Real-time cycles want no page faults; without the right (CAP_IPC_LOCK) it runs on.
    std::cerr << "inkcell-motiond: mlockall failed (" << std::strerror(errno)
              << "); memory stays pageable\n";
  }
  auto server = inkcell::rpc::Server::Create(server_options, "inkcell-motiond");
  if (!server.ok()) {
    std::cerr << "inkcell-motiond: " << server.status().message() << "\n";
    return 2;
  }
  auto service = inkcell::motion_server::MakeMotionService(options, &(*server)->pool());
  if (!service.ok()) {
    std::cerr << "inkcell-motiond: " << service.status().message() << "\n";
    return 1;
  }
  (*server)->AddService(*std::move(service), inkcell::motion_server::kMotionServiceName,
                        inkcell::motion_server::MotionServiceRoles());
  if (absl::Status s = (*server)->Start(); !s.ok()) {
    std::cerr << "inkcell-motiond: " << s.message() << "\n";
    return 1;
  }
  std::printf("listening on %s (bus: %s)\n", (*server)->address().c_str(),
              options.interface.empty() ? "in-process simulator" : options.interface.c_str());
  std::fflush(stdout);
  return (*server)->RunUntilSignal();
}
