// The first of two programs for a command whose work needs heavy libraries (inspect: OpenCV's
// registration, segmentation and DNN, ~20 ms to load; demo: gRPC, ~17 ms). inkcell-COMMAND reads
// the command line with nothing but Abseil's flags loaded — --help, and every usage error, are
// answered at once — and only then executes inkcell-COMMAND-worker beside it with the same
// arguments: the whole command, which reads them again (microseconds) and does the work. The
// worker runs on its own as well. Exit statuses: the worker's; 0 for --help, 2 for a wrong
// command line, 1 when the worker is missing.
//
//   // front_main.cc, built per command with the command's CommandLine and worker name:
//   return ParseThenExecWorker(argc, argv, InspectCommandLine(), "inkcell-inspect-worker");
#pragma once

#include "common/command_line.h"

namespace inkcell::cli {

/// Parses argv with `command_line` (printing its help or the error), then replaces this process
/// with the program `worker` in this program's directory, argv unchanged. Returns only on --help,
/// a usage error or when the worker cannot be executed.
int ParseThenExecWorker(int argc, char** argv, CommandLine command_line, const char* worker);

}  // namespace inkcell::cli
