// inkcell: the cell's command-line tool. Runs the stages in one process (same cores as the
// services, no gRPC) for trying the system on a laptop and for the accuracy benchmarks.
#include <cstring>
#include <iostream>

#include "absl/strings/string_view.h"
#include "common/allocator_tuning.h"
#include "tools/inkcell/commands.h"

namespace {

struct Command {
  const char* name;
  int (*run)(int, char**);
  const char* summary;
};

constexpr Command kCommands[] = {
    {"simulate-scan", inkcell::cli::RunSimulateScan,
     "generate a scan of a ball with known ground truth (PLY + truth JSON)"},
    {"scan", inkcell::cli::RunScan,
     "clean a scan, fit the ball, build the ball frame, extract the groove points"},
    {"plan", inkcell::cli::RunPlan, "scan + plan: ordered, smooth ink curves with tool poses"},
    {"trajectory", inkcell::cli::RunTrajectory,
     "plan -> robot + turntable joint trajectory at the bus cycle (traj.csv)"},
    {"render", inkcell::cli::RunRender,
     "synthetic before/after images of a ball with the true groove and ink masks"},
    {"inspect", inkcell::cli::RunInspect,
     "before/after images -> coverage, overflow, pass/fail (report JSON, overlay PNG)"},
    {"execute", inkcell::cli::RunExecute,
     "run traj.csv on the EtherCAT drives (or the in-process simulator), record the feedback"},
    {"demo", inkcell::cli::RunDemo, "run the cell in simulation on generated balls"},
};

void PrintUsage(std::ostream& o) {
  o << "usage: inkcell COMMAND [options]   (inkcell COMMAND --help for details)\n\ncommands:\n";
  for (const Command& c : kCommands) o << "  " << c.name << "\n      " << c.summary << "\n";
}

}  // namespace

int main(int argc, char** argv) {
  inkcell::ReexecWithHugePageHeap(argv);
  inkcell::KeepFreedMemoryInProcess();
  if (argc < 2 || std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0) {
    PrintUsage(argc < 2 ? std::cerr : std::cout);
    return argc < 2 ? 2 : 0;
  }
  for (const Command& c : kCommands) {
    if (absl::string_view(argv[1]) == c.name) return c.run(argc - 1, argv + 1);
  }
  std::cerr << "inkcell: unknown command '" << argv[1] << "'\n";
  PrintUsage(std::cerr);
  return 2;
}
