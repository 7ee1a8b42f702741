// inkcell trajectory's flags and command line (command_lines.h); the work is cmd_trajectory.cc.
#include "absl/flags/flag.h"
#include "tools/inkcell/cli_flags.h"
#include "tools/inkcell/command_lines.h"

ABSL_FLAG(std::string, report, "", "also write a JSON report (cycle time, limits, ...)");
ABSL_FLAG(std::string, plot, "", "also write a PNG of joint positions and velocities");
ABSL_FLAG(std::string, collisions, "refuse",
          "collision checking against the cell's collision model: refuse (the planner searches "
          "pen roll, table angle, IK branch and the park moves' route for a clear choice and "
          "refuses when there is none, naming the first collision), report (every sample "
          "checked and the clearances reported, the trajectory written whatever they are: for "
          "studying a cell model) or off");
ABSL_FLAG(double, ink_speed, 0,
          "pen speed on the curves in mm/s, 1 to 2000 (overrides the recipe); a plan whose "
          "trajectory would pass 2 M bus cycles (2000 s at 1 ms) is refused");

namespace inkcell::cli {

CommandLine TrajectoryCommandLine() {
  CommandLine command_line(
      "inkcell trajectory",
      "usage: inkcell trajectory --plan plan.json --out traj.csv [flags]\n\n"
      "Turns a plan into the cell's joint trajectory: 6 robot joints and the rotary axis\n"
      "that carries the ball, sampled at the bus cycle, pen speed constant over the ball\n"
      "surface on the curves, within every joint's velocity, acceleration and jerk limit,\n"
      "from the cell's park pose and back. Every sample is checked against the cell's\n"
      "collision model; a plan that cannot keep the clearance is refused (exit 1) naming the\n"
      "curve, the position, the two bodies and their distance. traj.csv has the header\n"
      "t,q1,...,q7,valve (seconds, radians, valve 0/1).\n\n"
      "example:\n  inkcell trajectory --plan plan.json --out traj.csv --report traj.json\n");
  command_line.Take(FLAGS_plan).Require(FLAGS_plan);
  command_line.Take(FLAGS_out, "trajectory CSV to write").Require(FLAGS_out).Take(FLAGS_cell);
  command_line.TakeFlagsDefinedIn(__FILE__);
  command_line.Take(FLAGS_recipe, "recipe for the ink speed: size5, size6, size7 or a file");
  command_line.Take(FLAGS_quiet);
  return command_line;
}

}  // namespace inkcell::cli
