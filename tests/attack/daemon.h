// A daemon of the cell started as a real child process for the attack suite: its own working
// directory, stdout and stderr into a log file, the "listening on HOST:PORT" line read from that
// log, killed with the test process (PR_SET_PDEATHSIG) so nothing outlives a crashed test.
// Besides starting and stopping it, it reads what the kernel says about it: whether it still
// runs (and how it ended), its peak and current resident set, its CPU time, its open files.
//
//   auto d = Daemon::Start({"inkcell-scand", {path, "--listen", "127.0.0.1:0"}, cwd, log});
//   auto stub = v1::ScanService::NewStub((*d)->channel());
//   EXPECT_EQ((*d)->ExitDescription(), "");        // still running
//   Daemon::Stop s = (*d)->Terminate(absl::Seconds(20));
#pragma once

#include <sys/types.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "grpcpp/channel.h"

namespace inkcell::attack {

struct DaemonSpec {
  std::string name;               ///< for messages, e.g. "inkcell-scand"
  std::vector<std::string> argv;  ///< argv[0] is the program's path
  std::string cwd;                ///< working directory (created when missing)
  std::string log_path;           ///< stdout + stderr (appended)
};

class Daemon {
 public:
  /// Starts the program and waits up to `timeout` for its "listening on " line. UNAVAILABLE with
  /// the log's tail when it exits first or does not get there in time (it is killed then).
  static absl::StatusOr<std::unique_ptr<Daemon>> Start(const DaemonSpec& spec,
                                                       absl::Duration timeout);
  /// SIGKILL when still running, and reaps it.
  ~Daemon();
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  const std::string& name() const { return spec_.name; }
  pid_t pid() const { return pid_; }
  const std::string& address() const { return address_; }  ///< HOST:PORT
  const std::string& log_path() const { return spec_.log_path; }
  /// One insecure channel to it, made once.
  std::shared_ptr<grpc::Channel> channel();
  /// Drops that channel; its connection closes once no stub holds it any more. A daemon told to
  /// stop while a client's idle connection stays open waits its whole shutdown deadline (5 s)
  /// for that client to go (gRPC's server shutdown waits for every connection).
  void CloseChannel() { channel_.reset(); }

  /// "" while it runs; otherwise how it ended ("exited with status 1", "killed by signal 6
  /// (Aborted)"). Reaps it when it has ended.
  std::string ExitDescription();
  bool Running() { return ExitDescription().empty(); }
  /// The raw waitpid status once it has been reaped (-1 before).
  int wait_status() const { return status_; }

  /// A "VmHWM" / "VmRSS" / ... line of /proc/PID/status in KiB; -1 when it cannot be read.
  std::int64_t StatusKib(const std::string& field) const;
  /// User + system CPU time so far, seconds (/proc/PID/stat); -1 when it cannot be read.
  double CpuSeconds() const;
  /// Where its open descriptors point (readlink of /proc/PID/fd/*).
  std::vector<std::string> OpenFiles() const;

  struct Stop {
    bool exited_in_time = false;  ///< ended by itself within the grace period
    double seconds = 0;           ///< from SIGTERM to its end (or to the SIGKILL)
    std::string how;              ///< ExitDescription() afterwards
    int status = -1;              ///< waitpid status
  };
  /// SIGTERM, waits up to `grace`, then SIGKILL. Also for a daemon that has already ended
  /// (exited_in_time true, seconds 0).
  Stop Terminate(absl::Duration grace);
  void Signal(int sig);

  /// The whole log / its last `lines` lines.
  std::string Log() const;
  std::string LogTail(int lines) const;

 private:
  Daemon() = default;
  static absl::StatusOr<std::unique_ptr<Daemon>> StartOnce(const DaemonSpec& spec,
                                                           absl::Duration timeout);
  bool Reap(bool block);

  DaemonSpec spec_;
  pid_t pid_ = -1;
  bool reaped_ = false;
  int status_ = -1;
  std::string address_;
  std::shared_ptr<grpc::Channel> channel_;
};

/// How a waitpid status ended a process, in words.
std::string DescribeWaitStatus(int status);

/// The `--help` text of a program (cached per path).
const std::string& HelpOf(const std::string& program);
/// True when `--help` of `program` lists `--flag`.
bool HasFlag(const std::string& program, const std::string& flag);

}  // namespace inkcell::attack
