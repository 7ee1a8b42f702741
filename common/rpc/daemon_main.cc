#include "common/rpc/daemon_main.h"

#include <signal.h>

#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <thread>

#include "absl/strings/str_cat.h"
#include "common/rpc/flags.h"
#include "common/rpc/log.h"

namespace inkcell::rpc {
namespace {

constexpr char kExitStatusHelp[] =
    "\nexit status:\n"
    "  0  clean: --help, or a shutdown on SIGTERM/SIGINT\n"
    "  1  runtime failure: a file, directory or store that cannot be opened or created, an\n"
    "     address that cannot be bound, a failure while starting\n"
    "  2  bad command line: an unknown flag, a value that does not parse (or a number that is\n"
    "     not finite), a --config file that is missing or does not parse, a refused value\n";

}  // namespace

int ExitCodeFor(const absl::Status& status) {
  if (status.ok()) return kExitClean;
  return status.code() == absl::StatusCode::kInvalidArgument ? kExitBadCommandLine : kExitFailure;
}

Daemon::Daemon(std::string program, std::string description, std::string example,
               ServerOptions defaults, std::source_location where)
    : program_(std::move(program)),
      defaults_(std::move(defaults)),
      options_(defaults_),
      command_line_(program_,
                    absl::StrCat("usage: ", program_, " [flags]\n\n", WrapText(description),
                                 "\nexample:\n  ", example, "\n")) {
  BlockShutdownSignals();
  SetLogService(program_);
  SetServerFlagDefaults(defaults_);
  command_line_.TakeFlagsDefinedIn(where.file_name()).TakeConfigFile();
  TakeServerFlags(command_line_);
}

std::optional<int> Daemon::ParseFlags(int argc, const char* const* argv) {
  if (absl::Status s = command_line_.Parse(argc, argv); !s.ok()) {
    std::cerr << program_ << ": " << s.message() << "\n(see --help)\n";
    return kExitBadCommandLine;
  }
  if (command_line_.help()) {
    std::cout << command_line_.Help() << kExitStatusHelp;
    return kExitClean;
  }
  if (absl::Status s = ApplyLogFlags(); !s.ok()) {
    std::cerr << program_ << ": " << s.message() << "\n(see --help)\n";
    return kExitBadCommandLine;
  }
  options_ = ServerOptionsFromFlags(defaults_);
  return std::nullopt;
}

int Daemon::Fail(const absl::Status& status, absl::string_view what) const {
  const int code = ExitCodeFor(status);
  std::cerr << program_ << ": " << (what.empty() ? "" : absl::StrCat(what, ": "))
            << status.message() << (code == kExitBadCommandLine ? "\n(see --help)\n" : "\n");
  return code;
}

absl::StatusOr<std::unique_ptr<Server>> Daemon::CreateServer(RefusalObserver on_refused) {
  return Server::Create(options_, program_, &metrics_, std::move(on_refused));
}

int Daemon::Serve(Server& server, const ServeOptions& options) {
  if (absl::Status s = server.Start(); !s.ok()) {
    std::cerr << program_ << ": " << s.message() << "\n";
    return kExitFailure;
  }
  if (options.on_started) {
    if (absl::Status s = options.on_started(); !s.ok()) {
      std::cerr << program_ << ": " << s.message() << "\n";
      server.Shutdown();
      return kExitFailure;
    }
  }
  // On the line tests and the simulated cell wait for, after the address they cut at the space.
  const std::string metrics = server.metrics_address().empty()
                                  ? std::string()
                                  : absl::StrCat(" (metrics on ", server.metrics_address(), ")");
  std::printf("listening on %s%s%s\n", server.address().c_str(), metrics.c_str(),
              options.listening_suffix.c_str());
  std::fflush(stdout);

  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  int sig = 0;
  sigwait(&set, &sig);  // blocked in every thread since the constructor
  Log(LogLevel::kInfo, "signal",
      {.detail = absl::StrCat(
           sig == SIGTERM ? "SIGTERM" : "SIGINT", ": stopping within ",
           options_.shutdown_deadline_s + options_.shutdown_grace_s + options.shutdown_slack_s,
           " s")});
  std::thread stopper;
  if (options.on_shutdown) stopper = std::thread(options.on_shutdown);
  server.Shutdown();
  server.Wait();
  if (stopper.joinable()) stopper.join();
  if (server.abandoned()) {
    std::fflush(nullptr);
    std::_Exit(kExitClean);
  }
  return kExitClean;
}

}  // namespace inkcell::rpc
