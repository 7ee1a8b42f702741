// Unit tests of the rpc bootstrap pieces that need no server: pool, options, tokens and
// roles, status conversion, log lines (the flags: daemon_main_test). (Servers over real gRPC:
// tests/service_test.)
#include <atomic>
#include <cstdio>
#include <fstream>
#include <future>
#include <stdexcept>
#include <thread>

#include "absl/strings/str_cat.h"
#include "common/rpc/auth.h"
#include "common/rpc/log.h"
#include "common/rpc/server_options.h"
#include "common/rpc/status.h"
#include "common/rpc/stream_limits.h"
#include "common/rpc/worker_pool.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"

namespace inkcell::rpc {
namespace {

TEST(WorkerPoolTest, RejectsWhenThreadsAndQueueAreFull) {
  auto pool = WorkerPool::Create({.threads = 2, .queue_capacity = 1});
  ASSERT_TRUE(pool.ok()) << pool.status();
  std::promise<void> release;
  std::shared_future<void> gate = release.get_future().share();
  std::atomic<int> ran{0};
  auto blocker = [&] {
    gate.wait();
    ++ran;
  };
  ASSERT_TRUE((*pool)->Submit(blocker).ok());
  ASSERT_TRUE((*pool)->Submit(blocker).ok());
  ASSERT_TRUE((*pool)->Submit(blocker).ok());  // queued
  const absl::Status full = (*pool)->Submit(blocker);
  EXPECT_EQ(full.code(), absl::StatusCode::kResourceExhausted) << full;
  release.set_value();
  (*pool)->Shutdown();  // runs the queued one too
  EXPECT_EQ(ran.load(), 3);
  EXPECT_EQ((*pool)->Submit([] {}).code(), absl::StatusCode::kUnavailable);
}

TEST(WorkerPoolTest, ThrowingTaskEndsItsCallWithInternalAndThePoolLivesOn) {
  auto pool = WorkerPool::Create({.threads = 1, .queue_capacity = 4});
  ASSERT_TRUE(pool.ok()) << pool.status();
  std::promise<absl::Status> failed;
  ASSERT_TRUE((*pool)
                  ->Submit([] { throw std::runtime_error("filesystem error: /secret/path"); },
                           [&failed](const absl::Status& s) { failed.set_value(s); })
                  .ok());
  const absl::Status s = failed.get_future().get();
  EXPECT_EQ(s.code(), absl::StatusCode::kInternal) << s;
  EXPECT_EQ(s.message().find("/secret/path"), std::string::npos) << s;  // only in the log
  // Non-std exceptions too, and without a handler; the same worker goes on with the next task.
  ASSERT_TRUE((*pool)->Submit([] { throw 42; }).ok());
  std::promise<void> ran;
  ASSERT_TRUE((*pool)->Submit([&ran] { ran.set_value(); }).ok());
  ran.get_future().get();
  EXPECT_EQ((*pool)->exceptions(), 2u);
  EXPECT_EQ((*pool)->Shutdown(), 0u);
}

// A fake clock the test advances by hand.
struct FakeClock {
  std::shared_ptr<std::atomic<std::int64_t>> ns = std::make_shared<std::atomic<std::int64_t>>(0);
  std::function<std::chrono::steady_clock::time_point()> fn() const {
    return
        [ns = ns] { return std::chrono::steady_clock::time_point(std::chrono::nanoseconds(*ns)); };
  }
  void Advance(double s) { *ns += static_cast<std::int64_t>(s * 1e9); }
};

TEST(WorkerPoolTest, StuckOnlyWhileEveryWorkerRunsATaskOlderThanTheBound) {
  FakeClock clock;
  auto pool = WorkerPool::Create(
      {.threads = 2, .queue_capacity = 2, .stuck_after_s = 10, .clock = clock.fn()});
  ASSERT_TRUE(pool.ok()) << pool.status();
  std::promise<void> release;
  std::shared_future<void> gate = release.get_future().share();
  std::atomic<int> started{0};
  auto blocker = [&] {
    ++started;
    gate.wait();
  };
  ASSERT_TRUE((*pool)->Submit(blocker).ok());
  while (started.load() < 1) std::this_thread::yield();
  clock.Advance(11);
  EXPECT_FALSE((*pool)->stuck());  // one worker is still free
  ASSERT_TRUE((*pool)->Submit(blocker).ok());
  while (started.load() < 2) std::this_thread::yield();
  EXPECT_FALSE((*pool)->stuck());  // the second task is young
  clock.Advance(11);
  EXPECT_TRUE((*pool)->stuck());
  release.set_value();
  while ((*pool)->running() > 0) std::this_thread::yield();
  EXPECT_FALSE((*pool)->stuck());
}

TEST(WorkerPoolTest, ShutdownAbandonsAWorkerThatNeverReturns) {
  auto pool = WorkerPool::Create({.threads = 1, .queue_capacity = 1});
  ASSERT_TRUE(pool.ok()) << pool.status();
  auto release = std::make_shared<std::promise<void>>();
  std::shared_future<void> gate = release->get_future().share();
  std::atomic<bool> started{false};
  ASSERT_TRUE((*pool)
                  ->Submit([gate, &started] {
                    started = true;
                    gate.wait();
                  })
                  .ok());
  ASSERT_TRUE((*pool)->Submit([] {}).ok());  // queued behind it: dropped at shutdown
  while (!started.load()) std::this_thread::yield();
  EXPECT_EQ((*pool)->Shutdown(/*wait_s=*/0.05), 1u);  // returns although the task is blocked
  pool->reset();                                      // and the pool can go
  release->set_value();                               // the abandoned worker ends on its own later
}

TEST(WorkerPoolTest, ValidatesOptions) {
  EXPECT_FALSE(WorkerPool::Create({.threads = 0}).ok());
  EXPECT_FALSE(WorkerPool::Create({.threads = 1, .queue_capacity = -1}).ok());
  EXPECT_FALSE(WorkerPool::Create({.threads = 1, .stuck_after_s = 0}).ok());
}

TEST(ServerOptionsTest, InsecureOnlyOnLoopback) {
  ServerOptions o;
  EXPECT_TRUE(o.Validate().ok());
  for (const char* a : {"127.0.0.1:0", "localhost:7001", "[::1]:0", "127.3.2.1:9"}) {
    o.listen = a;
    EXPECT_TRUE(o.Validate().ok()) << a;
  }
  for (const char* a : {"0.0.0.0:7001", "[::]:7001", "10.0.0.5:7001", "cell-3:7001"}) {
    o.listen = a;
    const absl::Status s = o.Validate();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << a;
    EXPECT_NE(s.message().find("loopback"), std::string::npos) << s;
  }
  o.listen = "0.0.0.0:7001";
  o.tls_cert = "c.pem";
  o.tls_key = "k.pem";
  EXPECT_TRUE(o.Validate().ok());
  o = ServerOptions();
  o.tokens_file = "t.txt";
  EXPECT_NE(o.Validate().message().find("--tokens needs"), std::string::npos);
  o = ServerOptions();
  o.listen = "127.0.0.1";
  EXPECT_NE(o.Validate().message().find("--listen"), std::string::npos);
}

TEST(AuthTest, TokensAndRolesDenyByDefault) {
  absl::StatusOr<TokenTable> t = TokenTable::Parse(
      "# comment\nmes mes-token-0123456789-0123456789ab line-3\n\n"
      "operator op-token-0123456789-0123456789abcd\n");
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_EQ(t->size(), 2u);
  const MethodRoles roles = {{"/x.S/Op", {Role::kOperator}}};
  EXPECT_TRUE(Authorize(*t, roles, "/x.S/Op", "Bearer op-token-0123456789-0123456789abcd").ok());
  EXPECT_EQ(Authorize(*t, roles, "/x.S/Op", "Bearer mes-token-0123456789-0123456789ab").code(),
            absl::StatusCode::kPermissionDenied);
  EXPECT_EQ(Authorize(*t, roles, "/x.S/Other", "Bearer op-token-0123456789-0123456789abcd").code(),
            absl::StatusCode::kPermissionDenied);  // not in the table: nobody
  EXPECT_EQ(Authorize(*t, roles, "/x.S/Op", "").code(), absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(Authorize(*t, roles, "/x.S/Op", "Bearer wrong-token-0123456789-0123456789").code(),
            absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(Authorize(*t, roles, "/x.S/Op", "Basic abc").code(),
            absl::StatusCode::kUnauthenticated);
  EXPECT_TRUE(Authorize(*t, roles, "/grpc.health.v1.Health/Check", "").ok());

  EXPECT_NE(TokenTable::Parse("boss tok-0123456789abcdef-0123456789abcdef")
                .status()
                .message()
                .find("line 1"),
            std::string::npos);
  EXPECT_FALSE(TokenTable::Parse("mes short").ok());
  // Every role's name parses back to it; an unknown one is refused naming the known ones.
  for (Role r : {Role::kMes, Role::kOperator, Role::kAdmin, Role::kPlant}) {
    absl::StatusOr<Role> back = ParseRole(RoleName(r));
    ASSERT_TRUE(back.ok()) << RoleName(r);
    EXPECT_EQ(*back, r);
  }
  EXPECT_EQ(RoleName(Role::kPlant), std::string("plant"));
  EXPECT_NE(ParseRole("Plant").status().message().find("mes, operator, admin, plant"),
            std::string::npos);
  EXPECT_FALSE(TokenTable::Parse("mes a-token-0123456789-0123456789\n"
                                 "admin a-token-0123456789-0123456789")
                   .ok());
}

TEST(AuthTest, HashInsideATokenIsRefusedNotACommentThatCutsIt) {
  // Before: "#" anywhere started a comment, so this line registered the 16-character prefix
  // "0123456789abcdef" as an admin token.
  const absl::StatusOr<TokenTable> cut =
      TokenTable::Parse("admin 0123456789abcdef#0123456789abcdef0123456789\n");
  ASSERT_FALSE(cut.ok());
  EXPECT_EQ(cut.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(cut.status().message().find("'#'"), std::string::npos) << cut.status();
  EXPECT_EQ(cut.status().message().find("0123456789abcdef"), std::string::npos);  // no echo
  // A trailing comment is refused loudly too; a comment line (indented or not) is fine.
  EXPECT_FALSE(TokenTable::Parse("mes 0123456789abcdef0123456789abcdef name # c").ok());
  const absl::StatusOr<TokenTable> ok =
      TokenTable::Parse("  # role token\n\t# more\nmes 0123456789abcdef0123456789abcdef n\n");
  ASSERT_TRUE(ok.ok()) << ok.status();
  EXPECT_EQ(ok->size(), 1u);
}

TEST(AuthTest, TokensShorterThanTheMinimumAreRefused) {
  const std::string short_token(kMinTokenLength - 1, 'a');
  const absl::StatusOr<TokenTable> t = TokenTable::Parse("admin " + short_token);
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.status().message().find("use 32"), std::string::npos) << t.status();
  EXPECT_TRUE(TokenTable::Parse("admin " + std::string(kMinTokenLength, 'a')).ok());
}

TEST(AuthTest, ExpiredTokensAreRefusedAndAReplacedTableTakesEffectWhole) {
  absl::StatusOr<TokenTable> t = TokenTable::Parse(
      "operator old-token-0123456789-0123456789abcd shift-a expires=2027-01-01T06:00:00Z\n"
      "operator new-token-0123456789-0123456789abcd expires=2027-01-02T06:00:00Z\n"
      "admin forever-token-0123456789-0123456789ab\n");
  ASSERT_TRUE(t.ok()) << t.status();
  const MethodRoles roles = {{"/x.S/Op", {Role::kOperator, Role::kAdmin}}};
  const absl::Time before =
      absl::FromCivil(absl::CivilSecond(2027, 1, 1, 5, 59, 59), absl::UTCTimeZone());
  const absl::Time at = before + absl::Seconds(1);
  EXPECT_TRUE(
      Authorize(*t, roles, "/x.S/Op", "Bearer old-token-0123456789-0123456789abcd", before).ok());
  const absl::Status expired =
      Authorize(*t, roles, "/x.S/Op", "Bearer old-token-0123456789-0123456789abcd", at);
  EXPECT_EQ(expired.code(), absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(expired.message(), "token shift-a expired at 2027-01-01T06:00:00+00:00");
  EXPECT_TRUE(
      Authorize(*t, roles, "/x.S/Op", "Bearer new-token-0123456789-0123456789abcd", at).ok());
  EXPECT_TRUE(Authorize(*t, roles, "/x.S/Op", "Bearer forever-token-0123456789-0123456789ab",
                        absl::FromUnixSeconds(std::int64_t{1} << 40))
                  .ok());
  // The name column is optional before expires=; a malformed time or a fourth column is refused.
  EXPECT_EQ(t->Find("new-token-0123456789-0123456789abcd")->name, "operator-2");
  EXPECT_NE(TokenTable::Parse("mes a-token-0123456789-0123456789ab n expires=tomorrow")
                .status()
                .message()
                .find("RFC 3339"),
            std::string::npos);
  EXPECT_FALSE(TokenTable::Parse("mes a-token-0123456789-0123456789ab n extra").ok());

  // Replace: the old tokens are gone at once, the new ones work.
  absl::StatusOr<TokenTable> next = TokenTable::Parse("mes next-token-0123456789-0123456789ab\n");
  ASSERT_TRUE(next.ok());
  t->Replace(*std::move(next));
  EXPECT_EQ(t->size(), 1u);
  EXPECT_EQ(
      Authorize(*t, roles, "/x.S/Op", "Bearer new-token-0123456789-0123456789abcd", before).code(),
      absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(t->Find("next-token-0123456789-0123456789ab")->role, Role::kMes);
}

TEST(AuthThrottleTest, RepeatedFailuresLockThePeerOutWithGrowingPenalty) {
  auto now = std::make_shared<std::chrono::steady_clock::time_point>();
  AuthThrottleOptions o;
  o.clock = [now] { return *now; };
  AuthThrottle throttle(o);
  for (int i = 0; i < o.free_failures; ++i) {
    ASSERT_TRUE(throttle.Check("peer-a").ok()) << i;
    throttle.Record("peer-a", false);
  }
  // Still allowed to try once more; that failure locks it out for 1 s.
  ASSERT_TRUE(throttle.Check("peer-a").ok());
  throttle.Record("peer-a", false);
  const absl::Status locked = throttle.Check("peer-a");
  EXPECT_EQ(locked.code(), absl::StatusCode::kUnauthenticated);
  EXPECT_NE(locked.message().find("retry in 1 s"), std::string::npos) << locked;
  EXPECT_TRUE(throttle.Check("peer-b").ok());  // another peer is not affected
  *now += std::chrono::milliseconds(1100);
  ASSERT_TRUE(throttle.Check("peer-a").ok());
  throttle.Record("peer-a", false);  // the next failure doubles it
  EXPECT_NE(throttle.Check("peer-a").message().find("retry in 2 s"), std::string::npos);
  *now += std::chrono::seconds(3);
  ASSERT_TRUE(throttle.Check("peer-a").ok());
  throttle.Record("peer-a", true);  // a success clears it
  throttle.Record("peer-a", false);
  EXPECT_TRUE(throttle.Check("peer-a").ok());
}

TEST(AuthThrottleTest, GlobalBudgetLocksOutOnlyPeersNotYetKnownGood) {
  auto now = std::make_shared<std::chrono::steady_clock::time_point>();
  AuthThrottleOptions o;
  o.clock = [now] { return *now; };
  o.global_burst = 5;
  o.global_per_s = 1;
  AuthThrottle throttle(o);
  throttle.Record("good", true);
  for (int i = 0; i < 5; ++i) throttle.Record(absl::StrCat("guesser-", i), false);
  EXPECT_EQ(throttle.Check("new-peer").code(), absl::StatusCode::kUnauthenticated);
  EXPECT_TRUE(throttle.Check("good").ok());
  *now += std::chrono::seconds(2);  // the budget refills
  EXPECT_TRUE(throttle.Check("new-peer").ok());
}

TEST(StreamLimiterTest, RefusesBeyondTheCapAndFreesOnRelease) {
  StreamLimiter limiter("UploadScan", 2, "--max-upload-streams");
  absl::StatusOr<StreamSlot> a = limiter.Acquire();
  absl::StatusOr<StreamSlot> b = limiter.Acquire();
  ASSERT_TRUE(a.ok() && b.ok());
  const absl::StatusOr<StreamSlot> c = limiter.Acquire();
  EXPECT_EQ(c.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(c.status().message().find("--max-upload-streams"), std::string::npos);
  StreamSlot moved = *std::move(a);
  EXPECT_EQ(limiter.open(), 2);
  { StreamSlot gone = std::move(moved); }
  EXPECT_EQ(limiter.open(), 1);
  EXPECT_TRUE(limiter.Acquire().ok());  // and released again at once
  EXPECT_EQ(limiter.open(), 1);
}

TEST(IdleWatcherTest, CallsOnIdleOnceForAStreamNobodyTouches) {
  IdleWatcher watcher(0.05);
  std::atomic<int> fired{0};
  std::unique_ptr<IdleWatcher::Handle> h = watcher.Watch([&fired] { ++fired; });
  for (int i = 0; i < 3000 && !h->expired(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_TRUE(h->expired());
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(fired.load(), 1);
  h.reset();  // after this, on_idle never runs for it
}

TEST(StatusTest, CodesAndMessagesRoundTrip) {
  for (int c = 0; c <= 16; ++c) {
    const absl::Status s(static_cast<absl::StatusCode>(c), c == 0 ? "" : "why");
    const grpc::Status g = ToGrpcStatus(s);
    EXPECT_EQ(static_cast<int>(g.error_code()), c);
    EXPECT_EQ(FromGrpcStatus(g), s);
  }
}

TEST(LogTest, OneJsonObjectPerLine) {
  std::vector<std::string> lines;
  SetLogFormat(LogFormat::kJson);
  SetLogSink([&lines](absl::string_view l) { lines.emplace_back(l); });
  SetLogService("inkcell-test");
  Log(LogLevel::kInfo, "done",
      {.method = "ProcessScan", .ball_id = "b-1", .code = "OK", .ms = 1.5});
  Log(LogLevel::kDebug, "dropped");
  SetLogSink(nullptr);
  ASSERT_EQ(lines.size(), 1u);
  ASSERT_EQ(lines[0].back(), '\n');
  const nlohmann::json j = nlohmann::json::parse(lines[0]);
  EXPECT_EQ(j["service"], "inkcell-test");
  EXPECT_EQ(j["method"], "ProcessScan");
  EXPECT_EQ(j["ball_id"], "b-1");
  EXPECT_EQ(j["code"], "OK");
  EXPECT_EQ(j["ms"], 1.5);
  EXPECT_EQ(j["level"], "info");
  EXPECT_FALSE(j.contains("job_id"));
  EXPECT_EQ(j["time"].get<std::string>().size(), 24u);  // 2024-05-01T10:00:00.123Z
  SetLogFormat(LogFormat::kText);
}

TEST(LogTest, TextLinesNameTheBallFirstAndStayOneLine) {
  std::vector<std::string> lines;
  SetLogSink([&lines](absl::string_view l) { lines.emplace_back(l); });
  SetLogService("inkcell-test");
  Log(LogLevel::kWarning, "call failed",
      {.method = "ProcessScan",
       .job_id = "J-1",
       .ball_id = "b-1",
       .code = "NOT_FOUND",
       .ms = 1.25,
       .detail = "no such scan\nsecond line"});
  Log(LogLevel::kInfo, "listening", {.detail = "127.0.0.1:7001"});
  SetLogSink(nullptr);
  ASSERT_EQ(lines.size(), 2u);
  // After the 24-character time and the level: the ball, the job, what, why, then the rest.
  ASSERT_GT(lines[0].size(), 31u);
  EXPECT_EQ(lines[0].substr(24),
            " warning ball b-1, job J-1: call failed: no such scan?second line "
            "[inkcell-test ProcessScan NOT_FOUND 1.3 ms]\n");
  EXPECT_EQ(lines[1].substr(24), " info  listening: 127.0.0.1:7001 [inkcell-test]\n");
  EXPECT_EQ(ParseLogFormat("json").value(), LogFormat::kJson);
  EXPECT_EQ(ParseLogFormat("xml").status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace inkcell::rpc
