// rpc::Daemon: exit statuses (0 --help, 2 a command line that is wrong, with one line saying
// why, 1 a runtime failure), --help with the daemon's own defaults and the exit statuses,
// --config under the command line, and Serve: "listening on" after on_started, SIGTERM →
// on_shutdown and a clean return, a start that fails → 1.
#include "common/rpc/daemon_main.h"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <fstream>
#include <future>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/flags/reflection.h"
#include "absl/strings/match.h"
#include "gtest/gtest.h"

// This file makes the Daemons, so these are the test daemon's own flags.
ABSL_FLAG(std::string, thing, "x", "a thing");
ABSL_FLAG(int, n, 0, "a number");
ABSL_FLAG(double, ratio, 1.0, "a ratio");

namespace inkcell::rpc {
namespace {

// Before any thread starts (as a daemon's main does first): SIGTERM must reach Serve's sigwait,
// not a thread that would die of it.
const bool kSignalsBlocked = [] {
  BlockShutdownSignals();
  return true;
}();

std::optional<int> Parse(Daemon& d, std::vector<const char*> args) {
  args.insert(args.begin(), "inkcell-testd");
  return d.ParseFlags(static_cast<int>(args.size()), args.data());
}

TEST(DaemonTest, ExitCodesFollowTheStatus) {
  ASSERT_TRUE(kSignalsBlocked);
  EXPECT_EQ(ExitCodeFor(absl::OkStatus()), kExitClean);
  EXPECT_EQ(ExitCodeFor(absl::InvalidArgumentError("--listen: bad")), kExitBadCommandLine);
  EXPECT_EQ(ExitCodeFor(absl::NotFoundError("--tls-cert: no such file")), kExitFailure);
  EXPECT_EQ(ExitCodeFor(absl::PermissionDeniedError("--data-dir: cannot create")), kExitFailure);
  EXPECT_EQ(ExitCodeFor(absl::UnavailableError("cannot listen")), kExitFailure);
}

constexpr char kExample[] = "inkcell-testd --thing y";

TEST(DaemonTest, HelpIsZeroAndNamesTheExitStatuses) {
  absl::FlagSaver saver;
  ServerOptions defaults;
  defaults.listen = "127.0.0.1:7998";
  Daemon d("inkcell-testd", "A test daemon.", kExample, defaults);
  testing::internal::CaptureStdout();
  EXPECT_EQ(Parse(d, {"--help"}), std::optional<int>(0));
  const std::string help = testing::internal::GetCapturedStdout();
  EXPECT_TRUE(absl::StartsWith(help, "usage: inkcell-testd [flags]\n\nA test daemon.\n")) << help;
  EXPECT_TRUE(absl::StrContains(help, "example:\n  inkcell-testd --thing y\n")) << help;
  EXPECT_TRUE(absl::StrContains(help, "--thing STRING\n      a thing (default: \"x\")")) << help;
  // The daemon's default, not the library's.
  EXPECT_TRUE(absl::StrContains(help,
                                "--listen STRING\n      HOST:PORT to serve on; port 0 picks a "
                                "free port (default: \"127.0.0.1:7998\")"))
      << help;
  EXPECT_TRUE(absl::StrContains(help, "--tls-cert STRING")) << help;
  EXPECT_TRUE(absl::StrContains(help, "--shutdown-grace NUMBER")) << help;
  EXPECT_TRUE(absl::StrContains(help, "--config FILE")) << help;
  EXPECT_TRUE(absl::StrContains(help, "exit status:")) << help;
  EXPECT_TRUE(absl::StrContains(help, "2  bad command line")) << help;
}

TEST(DaemonTest, BadCommandLineIsTwoWithOneLineSayingWhy) {
  absl::FlagSaver saver;
  const std::vector<std::pair<std::vector<const char*>, std::string>> cases = {
      {{"--no-such-flag"}, "unknown flag --no-such-flag"},
      {{"--config", "/nonexistent/inkcell.json"}, "--config /nonexistent/inkcell.json: "},
      {{"--n", "many"}, "--n: 'many' is not a valid integer"},
      {{"--workers", "abc"}, "--workers: 'abc' is not a valid integer"},
      {{"--listen"}, "--listen needs a value"},
      {{"--ratio", "nan"}, "--ratio: 'nan' is not a finite number"},
      {{"--shutdown-grace=inf"}, "--shutdown-grace: 'inf' is not a finite number"},
      {{"stray"}, "unexpected argument 'stray'"},
  };
  for (const auto& [args, message] : cases) {
    Daemon d("inkcell-testd", "A test daemon.", kExample);
    testing::internal::CaptureStderr();
    EXPECT_EQ(Parse(d, args), std::optional<int>(2)) << message;
    const std::string err = testing::internal::GetCapturedStderr();
    EXPECT_TRUE(absl::StartsWith(err, "inkcell-testd: " + message)) << err;
    EXPECT_TRUE(absl::EndsWith(err, "\n(see --help)\n")) << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 2) << err;
  }
  {
    // A value the server refuses: an insecure bind that is not loopback.
    Daemon d("inkcell-testd", "A test daemon.", kExample);
    ASSERT_EQ(Parse(d, {"--listen", "0.0.0.0:0"}), std::nullopt);
    auto server = d.CreateServer();
    ASSERT_FALSE(server.ok());
    testing::internal::CaptureStderr();
    EXPECT_EQ(d.Fail(server.status()), 2);
    EXPECT_TRUE(absl::StrContains(testing::internal::GetCapturedStderr(), "(see --help)"));
  }
}

TEST(DaemonTest, DefaultsAreKeptAndFlagsOverrideThem) {
  absl::FlagSaver saver;
  ServerOptions defaults;
  defaults.listen = "127.0.0.1:7999";
  defaults.pool.threads = 3;
  defaults.keepalive_time_ms = 12'345;  // no flag: kept
  Daemon d("inkcell-testd", "A test daemon.", kExample, defaults);
  ASSERT_EQ(Parse(d, {"--workers", "5", "--thing=z"}), std::nullopt);
  EXPECT_EQ(d.server_options().listen, "127.0.0.1:7999");
  EXPECT_EQ(d.server_options().pool.threads, 5);
  EXPECT_EQ(d.server_options().keepalive_time_ms, 12'345);
  EXPECT_EQ(absl::GetFlag(FLAGS_thing), "z");
  EXPECT_TRUE(d.command_line().Given(FLAGS_thing));
  // The next daemon starts from its own defaults again.
  Daemon next("inkcell-testd", "A test daemon.", kExample);
  ASSERT_EQ(Parse(next, {}), std::nullopt);
  EXPECT_EQ(next.server_options().listen, ServerOptions{}.listen);
  EXPECT_EQ(next.server_options().pool.threads, ServerOptions{}.pool.threads);
}

TEST(DaemonTest, ConfigFileWithTheCommandLineOnTop) {
  absl::FlagSaver saver;
  const std::string config = ::testing::TempDir() + "/daemon_main_test.json";
  std::ofstream(config) << R"({"listen": "127.0.0.1:7001", "workers": 3, "queue": 9,
                               "thing": "from-file", "shutdown-grace": 0.5})";
  Daemon d("inkcell-testd", "A test daemon.", kExample);
  ASSERT_EQ(Parse(d, {"--config", config.c_str(), "--workers=5"}), std::nullopt);
  EXPECT_EQ(d.server_options().listen, "127.0.0.1:7001");
  EXPECT_EQ(d.server_options().pool.threads, 5);
  EXPECT_EQ(d.server_options().pool.queue_capacity, 9);
  EXPECT_EQ(d.server_options().shutdown_grace_s, 0.5);
  EXPECT_EQ(absl::GetFlag(FLAGS_thing), "from-file");
  std::ofstream(config) << R"({"listen": "127.0.0.1:7001", "nope": 1})";
  Daemon bad("inkcell-testd", "A test daemon.", kExample);
  testing::internal::CaptureStderr();
  EXPECT_EQ(Parse(bad, {"--config", config.c_str()}), std::optional<int>(2));
  EXPECT_TRUE(absl::StrContains(testing::internal::GetCapturedStderr(), "unknown key 'nope'"));
}

TEST(DaemonTest, ServeSaysListeningAndStopsCleanlyOnSigterm) {
  absl::FlagSaver saver;
  Daemon d("inkcell-testd", "A test daemon.", kExample);
  ASSERT_EQ(Parse(d, {"--listen", "127.0.0.1:0", "--shutdown-deadline", "0.5", "--shutdown-grace",
                      "0.5"}),
            std::nullopt);
  auto server = d.CreateServer();
  ASSERT_TRUE(server.ok()) << server.status();
  std::atomic<bool> started{false}, stopped{false};
  ServeOptions o;
  o.on_started = [&] {
    started = true;
    return absl::OkStatus();
  };
  o.on_shutdown = [&] { stopped = true; };
  o.listening_suffix = " (test)";
  testing::internal::CaptureStdout();
  std::future<int> served = std::async(std::launch::async, [&] { return d.Serve(**server, o); });
  for (int i = 0; i < 5000 && !started; ++i) usleep(1000);
  ASSERT_TRUE(started.load());
  // Blocked everywhere, the signal stays pending until Serve's sigwait takes it, however early.
  ASSERT_EQ(::kill(::getpid(), SIGTERM), 0);
  ASSERT_EQ(served.wait_for(std::chrono::seconds(10)), std::future_status::ready);
  EXPECT_EQ(served.get(), 0);
  const std::string out = testing::internal::GetCapturedStdout();
  EXPECT_TRUE(absl::StartsWith(out, "listening on 127.0.0.1:")) << out;
  EXPECT_TRUE(absl::StrContains(out, " (test)\n")) << out;
  EXPECT_TRUE(stopped.load());
}

TEST(DaemonTest, AStartThatFailsIsOne) {
  absl::FlagSaver saver;
  Daemon d("inkcell-testd", "A test daemon.", kExample);
  ASSERT_EQ(Parse(d, {"--listen", "127.0.0.1:0"}), std::nullopt);
  auto server = d.CreateServer();
  ASSERT_TRUE(server.ok()) << server.status();
  ServeOptions o;
  o.on_started = [] { return absl::FailedPreconditionError("recovery: the store is damaged"); };
  testing::internal::CaptureStderr();
  EXPECT_EQ(d.Serve(**server, o), 1);
  EXPECT_TRUE(absl::StrContains(testing::internal::GetCapturedStderr(), "recovery"));
}

}  // namespace
}  // namespace inkcell::rpc
