// The main() of the first program of a two-program command (command_stage.h):
// INKCELL_COMMAND_LINE names the function that builds the command's CommandLine, INKCELL_WORKER
// the program that does the work (tools/inkcell/CMakeLists.txt sets both).
#include "tools/inkcell/command_lines.h"
#include "tools/inkcell/command_stage.h"

#if !defined(INKCELL_COMMAND_LINE) || !defined(INKCELL_WORKER)
#error "INKCELL_COMMAND_LINE and INKCELL_WORKER must be defined"
#endif

int main(int argc, char** argv) {
  return inkcell::cli::ParseThenExecWorker(argc, argv, inkcell::cli::INKCELL_COMMAND_LINE(),
                                           INKCELL_WORKER);
}
