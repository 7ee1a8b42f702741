#include "tools/inkcell/command_stage.h"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>

#include "tools/inkcell/self_dir.h"

namespace inkcell::cli {

int ParseThenExecWorker(int argc, char** argv, CommandLine command_line, const char* worker) {
  if (std::optional<int> exit = command_line.ParseForMain(argc, argv)) return *exit;
  const std::string program = SelfDir() + worker;
  ::execv(program.c_str(), argv);
  std::fprintf(stderr, "%s: cannot run %s: %s (it is installed beside this program)\n",
               command_line.program().c_str(), program.c_str(), std::strerror(errno));
  return 1;
}

}  // namespace inkcell::cli
