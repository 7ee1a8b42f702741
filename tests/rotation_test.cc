// Rotation without a restart, over real gRPC with TLS and tokens on loopback: while clients call
// without pause, the server's certificate and key are replaced (a new connection is served the
// new certificate) and the tokens file is rewritten (a removed token is refused from then on, a
// new one works), and a token with an expiry time stops working when it passes. No call made
// with a token that is valid at that moment fails. Also: health NOT_SERVING while a watched
// directory is below --min-free-bytes (a small tmpfs the test fills), SERVING again after.
#include <atomic>
#include <chrono>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "common/file_util.h"
#include "common/rpc/client.h"
#include "common/rpc/server.h"
#include "common/rpc/status.h"
#include "common/tmpfs_test_util.h"
#include "grpcpp/grpcpp.h"
#include "grpcpp/security/credentials.h"
#include "gtest/gtest.h"
#include "inkcell/v1/scan.grpc.pb.h"
#include "tests/service_test_util.h"

namespace inkcell::rpc {
namespace {

// ProcessScan answers OK at once: a call that passes the token check succeeds.
class OkScanService final : public v1::ScanService::CallbackService {
  grpc::ServerUnaryReactor* ProcessScan(grpc::CallbackServerContext* ctx,
                                        const v1::ProcessScanRequest*,
                                        v1::ProcessScanResponse* resp) override {
    resp->set_scan_result_id("sr-ok");
    grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
    reactor->Finish(grpc::Status::OK);
    return reactor;
  }
};

const char kOld[] = "old-token-0123456789-0123456789abcdef";
const char kNew[] = "new-token-0123456789-0123456789abcdef";
const char kShort[] = "exp-token-0123456789-0123456789abcdef";

// A channel of its own (no shared subchannel), so it makes its own TLS handshake.
std::shared_ptr<grpc::Channel> TlsChannel(int port, const std::string& ca_pem,
                                          const std::string& token) {
  grpc::SslCredentialsOptions ssl;
  ssl.pem_root_certs = ca_pem;
  auto creds = grpc::CompositeChannelCredentials(grpc::SslCredentials(ssl),
                                                 grpc::AccessTokenCredentials(token));
  grpc::ChannelArguments args;
  args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  return grpc::CreateCustomChannel(absl::StrCat("localhost:", port), creds, args);
}

// One call; its code, and the server certificate the connection was served.
grpc::StatusCode Call(const std::shared_ptr<grpc::Channel>& ch, std::string* server_pem = nullptr) {
  auto stub = v1::ScanService::NewStub(ch);
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  v1::ProcessScanRequest req;
  v1::ProcessScanResponse resp;
  const grpc::Status s = stub->ProcessScan(&ctx, req, &resp);
  if (server_pem != nullptr && ctx.auth_context() != nullptr) {
    for (const grpc::string_ref& c : ctx.auth_context()->FindPropertyValues("x509_pem_cert")) {
      *server_pem = std::string(c.data(), c.size());
    }
  }
  return s.error_code();
}

std::string Rfc3339(absl::Time t) {
  return absl::FormatTime("%Y-%m-%dT%H:%M:%SZ", t, absl::UTCTimeZone());
}

// Makes a second server certificate and key beside the first (same CA, another key).
bool MakeSecondServerCert(const testing::TestPki& pki) {
  const std::string script = absl::StrCat(
      "set -e; cd ", pki.dir, "; exec >> openssl.log 2>&1;",
      "openssl req -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -keyout server2.key ",
      "-out server2.csr -subj /CN=localhost-rotated;",
      "openssl x509 -req -in server2.csr -CA ca.pem -CAkey ca.key -CAcreateserial -days 2 ",
      "-extfile server.ext -out server2.pem;");
  return std::system(script.c_str()) == 0;
}

TEST(RotationTest, CertificatesAndTokensRotateWhileCallsRunAndExpiredTokensAreRefused) {
  const testing::TestPki pki = testing::MakeTestPki();
  if (pki.dir.empty()) GTEST_SKIP() << "openssl is not available";
  ASSERT_TRUE(MakeSecondServerCert(pki)) << "see " << pki.dir << "/openssl.log";
  namespace fs = std::filesystem;
  // The server reads its own copies, replaced by rename as a deployment would.
  const std::string dir = pki.dir + "/live";
  fs::create_directories(dir);
  fs::copy_file(pki.server_cert, dir + "/server.pem");
  fs::copy_file(pki.server_key, dir + "/server.key");
  // On a whole second: the tokens file's RFC 3339 time has whole seconds, and an expiry cut
  // down to them would end the token up to 1 s before the test expects.
  const absl::Time short_expiry =
      absl::FromUnixSeconds(absl::ToUnixSeconds(absl::Now() + absl::Seconds(3)) + 1);
  ASSERT_TRUE(WriteFileAtomic(
                  dir + "/tokens.txt",
                  absl::StrCat("operator ", kOld, " old\n", "operator ", kNew, " new\n",
                               "operator ", kShort, " short expires=", Rfc3339(short_expiry), "\n"))
                  .ok());
  ServerOptions o;
  o.listen = "127.0.0.1:0";
  o.tls_cert = dir + "/server.pem";
  o.tls_key = dir + "/server.key";
  o.tokens_file = dir + "/tokens.txt";
  o.pool = {.threads = 2, .queue_capacity = 8, .stuck_after_s = 1};
  o.shutdown_deadline_s = 1;
  o.shutdown_grace_s = 1;
  absl::StatusOr<std::unique_ptr<Server>> server = Server::Create(o, "inkcell-rotation-test");
  ASSERT_TRUE(server.ok()) << server.status();
  (*server)->AddService(std::make_unique<OkScanService>(), "inkcell.v1.ScanService",
                        {{"/inkcell.v1.ScanService/ProcessScan", {Role::kOperator}}});
  ASSERT_TRUE((*server)->Start().ok());
  const int port = (*server)->port();
  const std::string ca = ReadFileToString(pki.ca).value();
  const std::string cert1 = ReadFileToString(pki.server_cert).value();
  const std::string cert2 = ReadFileToString(pki.dir + "/server2.pem").value();

  std::string served;
  ASSERT_EQ(Call(TlsChannel(port, ca, kOld), &served), grpc::StatusCode::OK);
  EXPECT_EQ(served, cert1);

  // Callers with the token that stays valid: one on a long-lived channel, one on a new channel
  // (a new handshake) per call. None of their calls may fail, whatever is rotated meanwhile.
  std::atomic<bool> stop{false};
  std::atomic<int> calls{0}, failures{0};
  std::vector<std::thread> callers;
  callers.emplace_back([&] {
    auto ch = TlsChannel(port, ca, kNew);
    while (!stop) {
      if (Call(ch) != grpc::StatusCode::OK) ++failures;
      ++calls;
    }
  });
  callers.emplace_back([&] {
    while (!stop) {
      if (Call(TlsChannel(port, ca, kNew)) != grpc::StatusCode::OK) ++failures;
      ++calls;
    }
  });

  // Rotate the certificate: key and certificate renamed into place, then wait until a new
  // connection is served the new certificate (the provider re-reads every second).
  fs::copy_file(pki.dir + "/server2.key", dir + "/server.key.new");
  fs::copy_file(pki.dir + "/server2.pem", dir + "/server.pem.new");
  fs::rename(dir + "/server.key.new", dir + "/server.key");
  fs::rename(dir + "/server.pem.new", dir + "/server.pem");
  const auto limit = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (served != cert2 && std::chrono::steady_clock::now() < limit) {
    ASSERT_EQ(Call(TlsChannel(port, ca, kOld), &served), grpc::StatusCode::OK);
  }
  EXPECT_EQ(served, cert2) << "the rotated certificate was never served";

  // Rotate the tokens: the old one is dropped; wait until the server refuses it.
  ASSERT_TRUE(WriteFileAtomic(dir + "/tokens.txt",
                              absl::StrCat("operator ", kNew, " new\n", "operator ", kShort,
                                           " short expires=", Rfc3339(short_expiry), "\n"))
                  .ok());
  auto old_ch = TlsChannel(port, ca, kOld);
  grpc::StatusCode old_code = grpc::StatusCode::OK;
  while (old_code == grpc::StatusCode::OK && std::chrono::steady_clock::now() < limit) {
    old_code = Call(old_ch);
  }
  EXPECT_EQ(old_code, grpc::StatusCode::UNAUTHENTICATED);
  // From then on it stays refused, on old and new connections alike.
  EXPECT_EQ(Call(old_ch), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(Call(TlsChannel(port, ca, kOld)), grpc::StatusCode::UNAUTHENTICATED);

  // The short-lived token works until its time and never after.
  auto short_ch = TlsChannel(port, ca, kShort);
  while (absl::Now() < short_expiry - absl::Milliseconds(500)) {
    EXPECT_EQ(Call(short_ch), grpc::StatusCode::OK);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  while (absl::Now() < short_expiry) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(Call(short_ch), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(Call(TlsChannel(port, ca, kShort)), grpc::StatusCode::UNAUTHENTICATED);

  // A tokens file that does not parse is refused: the tokens in force stay.
  ASSERT_TRUE(WriteFileAtomic(dir + "/tokens.txt", "boss not-a-role\n").ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // > one reload period
  EXPECT_EQ(Call(TlsChannel(port, ca, kNew)), grpc::StatusCode::OK);

  stop = true;
  for (std::thread& t : callers) t.join();
  EXPECT_GT(calls.load(), 10);
  EXPECT_EQ(failures.load(), 0) << "of " << calls.load() << " calls with a valid token";
  (*server)->Shutdown();
}

bool HealthIs(const std::shared_ptr<grpc::Channel>& ch, const std::string& service, bool want) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (std::chrono::steady_clock::now() < end) {
    absl::StatusOr<bool> up = CheckHealth(ch, service, 5);
    if (up.ok() && *up == want) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

TEST(RotationTest, HealthIsNotServingBelowTheFreeSpaceFloorAndServingAgainAbove) {
  test::SmallTmpfs tmp(8 << 20);
  if (!tmp.mounted()) GTEST_SKIP() << tmp.why_not();
  ServerOptions o;
  o.listen = "127.0.0.1:0";
  o.min_free_bytes = 2 << 20;
  o.pool = {.threads = 1, .queue_capacity = 2, .stuck_after_s = 0.2};
  o.shutdown_deadline_s = 0.5;
  o.shutdown_grace_s = 0.5;
  absl::StatusOr<std::unique_ptr<Server>> server = Server::Create(o, "inkcell-disk-test");
  ASSERT_TRUE(server.ok()) << server.status();
  (*server)->AddService(std::make_unique<OkScanService>(), "inkcell.v1.ScanService", {});
  (*server)->WatchFreeSpace(tmp.path());
  ASSERT_TRUE((*server)->Start().ok());
  auto ch = grpc::CreateChannel(absl::StrCat("127.0.0.1:", (*server)->port()),
                                grpc::InsecureChannelCredentials());
  EXPECT_TRUE(HealthIs(ch, "", true));
  tmp.Fill(1 << 20);
  EXPECT_TRUE(HealthIs(ch, "", false));
  EXPECT_TRUE(HealthIs(ch, "inkcell.v1.ScanService", false));
  const std::string why = (*server)->low_disk();
  EXPECT_NE(why.find(tmp.path()), std::string::npos) << why;
  EXPECT_NE(why.find("below the floor of 2097152"), std::string::npos) << why;
  tmp.Unfill();
  EXPECT_TRUE(HealthIs(ch, "", true));
  EXPECT_TRUE(HealthIs(ch, "inkcell.v1.ScanService", true));
  EXPECT_EQ((*server)->low_disk(), "");
  (*server)->Shutdown();
}

}  // namespace
}  // namespace inkcell::rpc
