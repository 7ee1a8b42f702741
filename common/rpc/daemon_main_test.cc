// rpc::Daemon: exit statuses (0 --help, 2 a command line that is wrong, 1 a runtime failure),
// --help naming them, and Serve: "listening on" after on_started, SIGTERM → on_shutdown and a
// clean return, a start that fails → 1.
#include "common/rpc/daemon_main.h"

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <future>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "gtest/gtest.h"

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

TEST(DaemonTest, HelpIsZeroAndNamesTheExitStatuses) {
  Daemon d("inkcell-testd", "A test daemon.");
  std::string value = "x";
  d.flags().AddString("thing", &value, "a thing");
  testing::internal::CaptureStdout();
  EXPECT_EQ(Parse(d, {"--help"}), std::optional<int>(0));
  const std::string help = testing::internal::GetCapturedStdout();
  EXPECT_TRUE(absl::StrContains(help, "--thing")) << help;
  EXPECT_TRUE(absl::StrContains(help, "--listen")) << help;
  EXPECT_TRUE(absl::StrContains(help, "exit status:")) << help;
  EXPECT_TRUE(absl::StrContains(help, "2  bad command line")) << help;
}

TEST(DaemonTest, BadCommandLineIsTwo) {
  {
    Daemon d("inkcell-testd", "A test daemon.");
    EXPECT_EQ(Parse(d, {"--no-such-flag"}), std::optional<int>(2));
  }
  {
    Daemon d("inkcell-testd", "A test daemon.");
    EXPECT_EQ(Parse(d, {"--config", "/nonexistent/inkcell.json"}), std::optional<int>(2));
  }
  {
    Daemon d("inkcell-testd", "A test daemon.");
    int n = 0;
    d.flags().AddInt("n", &n, "a number");
    EXPECT_EQ(Parse(d, {"--n", "many"}), std::optional<int>(2));
  }
  {
    // A value the server refuses: an insecure bind that is not loopback.
    Daemon d("inkcell-testd", "A test daemon.");
    ASSERT_EQ(Parse(d, {"--listen", "0.0.0.0:0"}), std::nullopt);
    auto server = d.CreateServer();
    ASSERT_FALSE(server.ok());
    testing::internal::CaptureStderr();
    EXPECT_EQ(d.Fail(server.status()), 2);
    EXPECT_TRUE(absl::StrContains(testing::internal::GetCapturedStderr(), "(see --help)"));
  }
}

TEST(DaemonTest, DefaultsAreKeptAndFlagsOverrideThem) {
  ServerOptions defaults;
  defaults.listen = "127.0.0.1:7999";
  defaults.pool.threads = 3;
  Daemon d("inkcell-testd", "A test daemon.", defaults);
  ASSERT_EQ(Parse(d, {"--workers", "5"}), std::nullopt);
  EXPECT_EQ(d.server_options().listen, "127.0.0.1:7999");
  EXPECT_EQ(d.server_options().pool.threads, 5);
}

TEST(DaemonTest, ServeSaysListeningAndStopsCleanlyOnSigterm) {
  Daemon d("inkcell-testd", "A test daemon.");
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
  Daemon d("inkcell-testd", "A test daemon.");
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
