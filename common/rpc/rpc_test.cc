// Unit tests of the rpc bootstrap pieces that need no server: pool, flags, options, tokens and
// roles, status conversion, log lines. (Servers over real gRPC: tests/service_test.)
#include <atomic>
#include <cstdio>
#include <fstream>
#include <future>

#include "common/rpc/auth.h"
#include "common/rpc/flags.h"
#include "common/rpc/log.h"
#include "common/rpc/server_options.h"
#include "common/rpc/status.h"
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

TEST(WorkerPoolTest, ValidatesOptions) {
  EXPECT_FALSE(WorkerPool::Create({.threads = 0}).ok());
  EXPECT_FALSE(WorkerPool::Create({.threads = 1, .queue_capacity = -1}).ok());
}

TEST(FlagSetTest, ParsesFormsAndConfigFileWithCommandLineOverride) {
  const std::string config = ::testing::TempDir() + "/rpc_test_config.json";
  std::ofstream(config) << R"({"listen": "127.0.0.1:7001", "workers": 3, "data-dir": "/a"})";
  ServerOptions o;
  std::string data_dir;
  FlagSet flags("prog", "desc");
  AddServerFlags(&flags, &o);
  flags.AddString("data-dir", &data_dir, "dir");
  const char* argv[] = {"prog", "--config", config.c_str(), "--workers=5", "--queue", "7"};
  ASSERT_TRUE(flags.Parse(6, argv).ok());
  EXPECT_EQ(o.listen, "127.0.0.1:7001");
  EXPECT_EQ(o.pool.threads, 5);
  EXPECT_EQ(o.pool.queue_capacity, 7);
  EXPECT_EQ(data_dir, "/a");
  EXPECT_NE(flags.Help().find("--tls-ca"), std::string::npos);

  FlagSet bad("prog", "");
  int n = 0;
  bad.AddInt("n", &n, "");
  const char* unknown[] = {"prog", "--nope"};
  EXPECT_EQ(bad.Parse(2, unknown).message(), "unknown flag --nope");
  const char* notint[] = {"prog", "--n", "x"};
  EXPECT_EQ(bad.Parse(3, notint).code(), absl::StatusCode::kInvalidArgument);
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
      "# comment\nmes mes-token-0123456789 line-3\n\noperator op-token-0123456789\n");
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_EQ(t->size(), 2u);
  const MethodRoles roles = {{"/x.S/Op", {Role::kOperator}}};
  EXPECT_TRUE(Authorize(*t, roles, "/x.S/Op", "Bearer op-token-0123456789").ok());
  EXPECT_EQ(Authorize(*t, roles, "/x.S/Op", "Bearer mes-token-0123456789").code(),
            absl::StatusCode::kPermissionDenied);
  EXPECT_EQ(Authorize(*t, roles, "/x.S/Other", "Bearer op-token-0123456789").code(),
            absl::StatusCode::kPermissionDenied);  // not in the table: nobody
  EXPECT_EQ(Authorize(*t, roles, "/x.S/Op", "").code(), absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(Authorize(*t, roles, "/x.S/Op", "Bearer wrong-token-0123456789").code(),
            absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(Authorize(*t, roles, "/x.S/Op", "Basic abc").code(),
            absl::StatusCode::kUnauthenticated);
  EXPECT_TRUE(Authorize(*t, roles, "/grpc.health.v1.Health/Check", "").ok());

  EXPECT_NE(TokenTable::Parse("boss tok-0123456789abcdef").status().message().find("line 1"),
            std::string::npos);
  EXPECT_FALSE(TokenTable::Parse("mes short").ok());
  EXPECT_FALSE(TokenTable::Parse("mes a-token-0123456789\nadmin a-token-0123456789").ok());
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
}

}  // namespace
}  // namespace inkcell::rpc
