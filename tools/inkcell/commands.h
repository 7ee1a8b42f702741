// The `inkcell` subcommands. Each takes argv with argv[0] = the subcommand name and returns the
// process exit code (0 success, 1 failure with a one-line reason on stderr, 2 usage error).
#pragma once

namespace inkcell::cli {

int RunSimulateScan(int argc, char** argv);
int RunScan(int argc, char** argv);
int RunPlan(int argc, char** argv);
int RunTrajectory(int argc, char** argv);
int RunDemo(int argc, char** argv);

}  // namespace inkcell::cli
