// inkcell: the cell's command-line tool. Runs the stages in one process (same cores as the
// services, no gRPC) for trying the system on a laptop and for the accuracy benchmarks.
//
// This front end only dispatches: `inkcell COMMAND ARGS...` executes the program
// `inkcell-COMMAND` that lies beside it (the directory of /proc/self/exe), with argv[0] =
// COMMAND, so each command loads only the libraries it uses (the point-cloud commands no OpenCV
// and no gRPC) and `inkcell --help` loads none of them. Each `inkcell-COMMAND` also runs on its
// own. The front end starts every command with glibc's heap on transparent huge pages
// (GLIBC_TUNABLES=glibc.malloc.hugetlb=1, which only works when set before a process starts):
// with 500 k-point clouds the page faults of fresh memory are a fifth of `inkcell plan`'s time;
// the exec it does anyway costs nothing more. Exit statuses are the command's: 0 success, 1 failure
// with a one-line reason on stderr, 2 usage error (also for an unknown command); 1 when the
// command's program is missing.
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "tools/inkcell/self_dir.h"

namespace {

struct Command {
  const char* name;
  const char* summary;
};

constexpr Command kCommands[] = {
    {"simulate-scan", "generate a scan of a ball with known ground truth (PLY + truth JSON)"},
    {"scan", "clean a scan, fit the ball, build the ball frame, extract the groove points"},
    {"plan", "scan + plan: ordered, smooth ink curves with tool poses"},
    {"trajectory", "plan -> robot + turntable joint trajectory at the bus cycle (traj.csv)"},
    {"render", "synthetic before/after images of a ball with the true groove and ink masks"},
    {"inspect", "before/after images -> coverage, overflow, pass/fail (report JSON, overlay PNG)"},
    {"execute",
     "run traj.csv on the EtherCAT drives (or the in-process simulator), record the feedback"},
    {"demo", "run the cell in simulation on generated balls"},
};

void PrintUsage(std::FILE* o) {
  std::fputs(
      "usage: inkcell COMMAND [options]   (inkcell COMMAND --help for details)\n\n"
      "commands:\n",
      o);
  for (const Command& c : kCommands) std::fprintf(o, "  %s\n      %s\n", c.name, c.summary);
}

// Adds glibc.malloc.hugetlb=1 to GLIBC_TUNABLES unless the caller chose a hugetlb setting.
void AskForHugePageHeap() {
  const char* current = std::getenv("GLIBC_TUNABLES");
  if (current != nullptr && std::strstr(current, "glibc.malloc.hugetlb") != nullptr) return;
  std::string tunables = "glibc.malloc.hugetlb=1";
  if (current != nullptr && *current != '\0') tunables = std::string(current) + ":" + tunables;
  ::setenv("GLIBC_TUNABLES", tunables.c_str(), 1);  // best effort: without it, slower, not wrong
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0) {
    PrintUsage(argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  for (const Command& c : kCommands) {
    if (std::strcmp(argv[1], c.name) != 0) continue;
    const std::string program = inkcell::cli::SelfDir() + "inkcell-" + c.name;
    AskForHugePageHeap();
    // argv[1] (the command's name) becomes the program's argv[0], as each command expects.
    ::execv(program.c_str(), argv + 1);
    std::fprintf(stderr, "inkcell %s: cannot run %s: %s (it is installed beside inkcell)\n", c.name,
                 program.c_str(), std::strerror(errno));
    return 1;
  }
  std::fprintf(stderr, "inkcell: unknown command '%s'\n", argv[1]);
  PrintUsage(stderr);
  return 2;
}
