// inkcell demo's flags and command line (command_lines.h); the work is cmd_demo.cc.
#include "absl/flags/flag.h"
#include "tools/inkcell/cli_flags.h"
#include "tools/inkcell/command_lines.h"

ABSL_FLAG(std::int64_t, balls, 3, "number of generated balls (1–50)");
ABSL_FLAG(std::string, workdir, "inkcell-demo",
          "work directory (created; reused runs add new jobs)");
ABSL_FLAG(std::string, log_format, "text",
          "the events (each ball's every state change, the ball first) and the services' logs in "
          "DIR/logs: 'text' (a line of words each) or 'json' (a JSON object each, for machines)");
ABSL_FLAG(bool, keep_bus_up, true,
          "keep the EtherCAT bus in OP between balls (false: every execution brings it up, the "
          "way to see what holding it saves)");

namespace inkcell::cli {

CommandLine DemoCommandLine() {
  absl::SetFlag(&FLAGS_bus, "auto");
  absl::SetFlag(&FLAGS_seed, 1);
  CommandLine command_line(
      "inkcell demo",
      "usage: inkcell demo [--balls N] [--workdir DIR] [--bus auto|veth|in-memory]\n"
      "                   [--log-format text|json]\n\n"
      "Runs the whole cell in simulation: the scan, planning, motion, inspection and job\n"
      "services as processes on loopback, the job store (SQLite) in DIR, the EtherCAT slave\n"
      "simulator on a veth pair (root) or inside the motion service, and a simulated camera.\n"
      "N generated balls (paper, 8-panel and 12-panel patterns in turn, each in a random\n"
      "orientation on the holder) are submitted as jobs and followed to the end. Logs of\n"
      "every service are in DIR/logs; artifacts under DIR/data and DIR/camera. The last\n"
      "line is a JSON summary.\n\n"
      "Per ball it prints the job's record of the robot's time: the inking (the path's own\n"
      "time, valve phases included, without the park moves), the park moves (park pose to the\n"
      "path's start and back), and the overhead: everything of the robot's time for the ball\n"
      "that is not inking (park moves, bus bring-up, move to the start, settle and, on a\n"
      "wall-clock bus, the idle before it; on virtual time the idle is not comparable and is\n"
      "left out). The summary's overhead_mean_s and overhead_max_s are over balls 2..N (the\n"
      "first ball's is the cell's start); per_ball has every ball's numbers.\n\n"
      "example:\n  inkcell demo --balls 5 --workdir out/demo\n");
  command_line.TakeFlagsDefinedIn(__FILE__);
  command_line.Take(FLAGS_bus, "auto (veth when root, else in-memory), veth or in-memory");
  command_line.Take(FLAGS_seed, "seed of the generated balls");
  return command_line;
}

}  // namespace inkcell::cli
