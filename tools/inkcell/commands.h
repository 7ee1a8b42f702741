// The `inkcell` subcommands. Each takes argv with argv[0] = the subcommand name and returns the
// process exit code (0 success, 1 failure with a one-line reason on stderr, 2 usage error).
#pragma once

#include <iostream>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace inkcell::cli {

int RunSimulateScan(int argc, char** argv);
int RunScan(int argc, char** argv);
int RunPlan(int argc, char** argv);
int RunTrajectory(int argc, char** argv);
int RunDemo(int argc, char** argv);
int RunRender(int argc, char** argv);
int RunInspect(int argc, char** argv);
int RunExecute(int argc, char** argv);

/// Prints "inkcell COMMAND: reason" on one line to stderr and returns exit code 1.
inline int Fail(absl::string_view command, const absl::Status& status) {
  std::cerr << "inkcell " << command << ": " << status.message() << "\n";
  return 1;
}

}  // namespace inkcell::cli
