// A daemon started as a child process: stdout's first lines are read until one starts with a
// given prefix (the daemons print "listening on HOST:PORT" once they serve), everything else goes
// to a log file. The child gets SIGTERM (then SIGKILL) when the object goes away, and SIGKILL
// when the thread that spawned it ends (PR_SET_PDEATHSIG: a killed test or demo leaves no
// daemons behind), so spawn from a thread that outlives the child.
//
//   auto p = ChildProcess::Spawn({"inkcell-scand", "--listen", "127.0.0.1:0"}, "scand.log",
//                                "listening on ", absl::Seconds(20));
//   std::string address = (*p)->ready_line().substr(13);
#pragma once

#include <sys/types.h>

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"

namespace inkcell::cell {

class ChildProcess {
 public:
  /// Starts argv[0] (a path) with its arguments; stdout and stderr are appended to `log_path`
  /// after the ready line. Waits up to `timeout` for a stdout line starting with `ready_prefix`.
  /// UNAVAILABLE (with the log's tail) when the child exits first or the time runs out.
  static absl::StatusOr<std::unique_ptr<ChildProcess>> Spawn(const std::vector<std::string>& argv,
                                                             const std::string& log_path,
                                                             const std::string& ready_prefix,
                                                             absl::Duration timeout);
  /// Terminate(absl::Seconds(10)).
  ~ChildProcess();

  pid_t pid() const { return pid_; }
  const std::string& ready_line() const { return ready_line_; }
  const std::string& name() const { return name_; }

  /// Sends `sig` (e.g. SIGKILL for a crash test).
  void Signal(int sig);
  /// SIGTERM, waits up to `grace`, then SIGKILL. Returns the exit status as from waitpid, or -1
  /// when the child was already reaped.
  int Terminate(absl::Duration grace);
  /// Waits for the child to exit by itself, up to `timeout`; the waitpid status, or
  /// DEADLINE_EXCEEDED.
  absl::StatusOr<int> Wait(absl::Duration timeout);

 private:
  ChildProcess() = default;
  pid_t pid_ = -1;
  bool reaped_ = false;
  std::string ready_line_, name_;
};

/// The last `lines` lines of a text file ("" when it cannot be read).
std::string TailOfFile(const std::string& path, int lines);

}  // namespace inkcell::cell
