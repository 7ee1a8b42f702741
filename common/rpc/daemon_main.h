// rpc::Daemon: the main() every inkcell daemon shares. It blocks the shutdown signals before any
// thread starts, parses the command line (common/command_line.h: Abseil flags) into the shared
// server flags (flags.h) and the daemon's own, the ABSL_FLAGs defined in its main.cc (--help
// prints what the daemon is for, an example, every flag with its default, and the exit statuses
// below), builds the rpc::Server (health, reflection, TLS, tokens, pool; server.h), prints
// "listening on HOST:PORT" once serving (tests and the simulated cell wait for that line), waits
// for SIGTERM/SIGINT (with --metrics-listen the line says "listening on HOST:PORT (metrics on
// HOST:PORT)") and shuts down within the server's bound (shutdown_deadline_s +
// shutdown_grace_s, plus the daemon's own slack when it has more to stop).
//
// Exit status, the same for every daemon:
//   0  clean: --help, or a shutdown on SIGTERM/SIGINT (also when stuck work had to be abandoned
//      at the bound; the process then ends at once, see server.h);
//   1  runtime failure: a file, directory or store that cannot be read, created or opened, an
//      address that cannot be bound, a failure while starting;
//   2  bad command line: an unknown flag, a missing or malformed value (a number that does not
//      parse or is not finite), a --config file that is missing or does not parse, or a flag
//      value refused as such (INVALID_ARGUMENT, naming the flag).
//
//   ABSL_FLAG(std::string, file_root, "", "image paths are opened beneath this directory only");
//
//   int main(int argc, char** argv) {
//     inkcell::rpc::ServerOptions defaults;
//     defaults.listen = "127.0.0.1:7004";
//     inkcell::rpc::Daemon daemon("inkcell-inspectd", "The inspection service: ...",
//                                 "inkcell-inspectd --listen 127.0.0.1:7004", defaults);
//     if (std::optional<int> exit = daemon.ParseFlags(argc, argv)) return *exit;  // --help, bad
//     InspectionServiceOptions options;
//     options.file_root = absl::GetFlag(FLAGS_file_root);
//     if (absl::Status s = PrepareFileRoot(options); !s.ok()) return daemon.Fail(s);
//     auto server = daemon.CreateServer();
//     if (!server.ok()) return daemon.Fail(server.status());
//     (*server)->AddService(MakeInspectionService(options, &(*server)->pool()), ...);
//     return daemon.Serve(**server);  // 0 after SIGTERM, 1 when it cannot start
//   }
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <source_location>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/command_line.h"
#include "common/metrics/registry.h"
#include "common/rpc/server.h"
#include "common/rpc/server_options.h"

namespace inkcell::rpc {

inline constexpr int kExitClean = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitBadCommandLine = 2;

/// 0 for OK, 2 for INVALID_ARGUMENT (the command line is wrong), 1 for every other error.
int ExitCodeFor(const absl::Status& status);

/// What Serve does beyond the shared skeleton.
struct ServeOptions {
  /// After the server started and before "listening on" is printed (recovery, watchers). An
  /// error is said, the server shut down, and Serve returns 1.
  std::function<absl::Status()> on_started = {};
  /// Text after "listening on HOST:PORT" on the same line (" (bus: eth1)").
  std::string listening_suffix = {};
  /// On SIGTERM/SIGINT: runs on a thread of its own while the server shuts down (end streams,
  /// stop background work), so the bound is the longer of the two, not their sum.
  std::function<void()> on_shutdown = {};
  /// How long on_shutdown may take beyond the server's bound (s); said in the signal's log line.
  double shutdown_slack_s = 0;
};

class Daemon {
 public:
  /// Blocks SIGTERM/SIGINT in this thread and every thread started after it (make the Daemon
  /// before any thread starts) and names the log's service `program`. The command line takes
  /// the shared server flags, set to `defaults`, `--config FILE`, and the daemon's own flags:
  /// every ABSL_FLAG defined in the file that makes the Daemon (`where`, its main.cc).
  /// `description` says what the daemon is for and `example` shows a command line; --help
  /// prints both.
  Daemon(std::string program, std::string description, std::string example,
         ServerOptions defaults = {}, std::source_location where = std::source_location::current());
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  /// The command line (ParseFlags parses it; Given() says which flags were set).
  CommandLine& command_line() { return command_line_; }
  /// The shared server options, as parsed.
  const ServerOptions& server_options() const { return options_; }
  const std::string& program() const { return program_; }

  /// Parses argv[1..] (and --config). nullopt: carry on, the flags hold their values. Otherwise
  /// the exit status main() returns now: 0 after printing --help, 2 after saying what is wrong
  /// with the command line.
  std::optional<int> ParseFlags(int argc, const char* const* argv);

  /// Says "PROGRAM: [what: ]message" on stderr ("(see --help)" too when the command line is
  /// wrong) and returns ExitCodeFor(status).
  int Fail(const absl::Status& status, absl::string_view what = "") const;

  /// The daemon's metrics registry: what it registers before its server exists (a store) goes
  /// here too; CreateServer's server adds its own and serves it all on --metrics-listen.
  metrics::Registry& metrics() { return metrics_; }

  /// rpc::Server::Create with the parsed options and metrics() (INVALID_ARGUMENT for refused
  /// flag values); `on_refused` sees the calls the token check refuses (server.h).
  absl::StatusOr<std::unique_ptr<Server>> CreateServer(RefusalObserver on_refused = {});

  /// Starts `server`, runs options.on_started, prints "listening on ADDRESS<suffix>", waits for
  /// SIGTERM/SIGINT, then shuts down (options.on_shutdown alongside). Returns 0 after the
  /// shutdown, 1 when the server cannot start or on_started fails. When stuck work had to be
  /// abandoned, ends the process at once with 0 instead (std::_Exit after flushing stdio): the
  /// abandoned threads must not see destructors run.
  int Serve(Server& server, const ServeOptions& options = {});

 private:
  std::string program_;
  ServerOptions defaults_, options_;
  CommandLine command_line_;
  metrics::Registry metrics_;
};

}  // namespace inkcell::rpc
