// The main() of one `inkcell-COMMAND` program (tools/inkcell/CMakeLists.txt builds one per
// command, INKCELL_COMMAND_RUN naming its Run function in commands.h). `inkcell COMMAND` executes
// it with argv[0] = COMMAND; started on its own it behaves the same.
#include "common/allocator_tuning.h"
#include "tools/inkcell/commands.h"

#ifndef INKCELL_COMMAND_RUN
#error "INKCELL_COMMAND_RUN must name the command's Run function"
#endif

int main(int argc, char** argv) {
  inkcell::KeepFreedMemoryInProcess();
  return inkcell::cli::INKCELL_COMMAND_RUN(argc, argv);
}
