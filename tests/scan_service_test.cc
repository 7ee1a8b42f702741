// inkcell.v1.ScanService over real gRPC on loopback (port 0): the happy path against the
// simulator's truth, every error code the API documents, the bootstrap (health, reflection,
// limits, pool, deadlines, shutdown, TLS, tokens) and the real inkcell-scand binary.
#include "services/scan/server/scan_service.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <future>
#include <thread>

#include "absl/strings/str_cat.h"
#include "common/cloud_io.h"
#include "common/file_util.h"
#include "common/rpc/call_metadata.h"
#include "common/rpc/client.h"
#include "common/sha256.h"
#include "grpcpp/create_channel.h"
#include "grpcpp/security/credentials.h"
#include "grpcpp/support/channel_arguments.h"
#include "gtest/gtest.h"
#include "tests/service_test_util.h"

namespace inkcell::testing {
namespace {

double Metric(const google::protobuf::RepeatedPtrField<v1::Metric>& metrics,
              const std::string& name) {
  for (const auto& m : metrics) {
    if (m.name() == name) return m.value();
  }
  return -1;
}

// One server for the tests that need no special configuration.
class ScanServiceTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(MakeTempDir("scan-service"));
    server_ = StartServer(TestServerOptions(), *dir_, /*with_planning=*/false).release();
  }
  static void TearDownTestSuite() {
    delete server_;
    server_ = nullptr;
  }
  void SetUp() override {
    ASSERT_NE(server_, nullptr);
    channel_ = LoopbackChannel(server_->port());
    stub_ = v1::ScanService::NewStub(channel_);
  }

  grpc::Status Process(const v1::ProcessScanRequest& req, v1::ProcessScanResponse* resp,
                       int timeout_ms = 60'000) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(timeout_ms));
    return stub_->ProcessScan(&ctx, req, resp);
  }

  static std::string* dir_;
  static rpc::Server* server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::ScanService::Stub> stub_;
};
std::string* ScanServiceTest::dir_ = nullptr;
rpc::Server* ScanServiceTest::server_ = nullptr;

TEST_F(ScanServiceTest, ChunkedUploadThenProcessMatchesTheSimulatorTruth) {
  const sim::SimulatedScan& scan = SmallScan();
  const std::string bytes = XyzBytes(scan.cloud);
  v1::UploadScanResponse up;
  const grpc::Status s = Upload(stub_.get(), HeaderFor("happy", bytes), bytes, 256 << 10, &up);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(up.scan_id(), "happy");
  EXPECT_EQ(up.points(), scan.cloud.size());
  EXPECT_EQ(up.bytes(), bytes.size());

  v1::ProcessScanRequest req;
  req.set_scan_id("happy");
  req.set_ball_id("ball-happy");
  v1::ProcessScanResponse r;
  const grpc::Status ps = Process(req, &r);
  ASSERT_TRUE(ps.ok()) << ps.error_message();
  const Eigen::Vector3d c(r.sphere().center_mm().x(), r.sphere().center_mm().y(),
                          r.sphere().center_mm().z());
  EXPECT_LE((c - scan.truth.center_mm).norm(), 0.1);
  EXPECT_NEAR(r.sphere().radius_mm(), scan.truth.radius_mm, 0.15);
  EXPECT_EQ(r.units_used(), v1::UNITS_MILLIMETRES);
  EXPECT_EQ(r.input_points(), scan.cloud.size());
  EXPECT_GT(r.cleaned_points(), 1000u);
  EXPECT_GT(r.groove_points(), 1000u);
  ASSERT_EQ(r.t_s_b().m_size(), 16);
  // The ball frame's X (polar) axis matches the truth's up to sign.
  const Eigen::Vector3d x(r.t_s_b().m(0), r.t_s_b().m(4), r.t_s_b().m(8));
  EXPECT_GT(std::abs(x.dot(scan.truth.T_S_B.linear().col(0))), std::cos(0.5 * M_PI / 180));
  EXPECT_EQ(Metric(r.metrics(), "reused"), 0);
  EXPECT_GT(Metric(r.metrics(), "total_ms"), 0);
  absl::StatusOr<PointCloud> groove = ReadPointCloud(r.groove_cloud_path(), {});
  ASSERT_TRUE(groove.ok()) << groove.status();
  EXPECT_EQ(groove->size(), r.groove_points());
  EXPECT_TRUE(std::filesystem::exists(std::filesystem::path(r.groove_cloud_path()).parent_path() /
                                      "scan.json"));

  // Idempotent: the repeat names the same result and is served from the store.
  v1::ProcessScanResponse again;
  ASSERT_TRUE(Process(req, &again).ok());
  EXPECT_EQ(again.scan_result_id(), r.scan_result_id());
  EXPECT_EQ(again.sphere().radius_mm(), r.sphere().radius_mm());
  EXPECT_EQ(Metric(again.metrics(), "reused"), 1);

  // The same points as a file on the server: same ball.
  const std::string ply = *dir_ + "/happy.ply";
  ASSERT_TRUE(WritePly(ply, scan.cloud, {}).ok());
  v1::ProcessScanRequest from_file;
  from_file.set_file_path(ply);
  from_file.set_units(v1::UNITS_AUTO);
  v1::ProcessScanResponse f;
  ASSERT_TRUE(Process(from_file, &f).ok());
  EXPECT_NE(f.scan_result_id(), r.scan_result_id());  // other input bytes, other units
  EXPECT_NEAR(f.sphere().radius_mm(), r.sphere().radius_mm(), 1e-9);
  EXPECT_EQ(f.units_used(), v1::UNITS_MILLIMETRES);

  // The same PLY uploaded whole (CLOUD_LAYOUT_FILE): the same input bytes, so the same result.
  absl::StatusOr<std::string> ply_bytes = ReadFileToString(ply);
  ASSERT_TRUE(ply_bytes.ok());
  v1::ScanHeader fh = HeaderFor("happy-ply", *ply_bytes);
  fh.set_layout(v1::CLOUD_LAYOUT_FILE);
  fh.set_point_count(0);
  fh.set_units(v1::UNITS_AUTO);
  ASSERT_TRUE(Upload(stub_.get(), fh, *ply_bytes, 1 << 20).ok());
  v1::ProcessScanRequest by_file_upload;
  by_file_upload.set_scan_id("happy-ply");
  v1::ProcessScanResponse fu;
  ASSERT_TRUE(Process(by_file_upload, &fu).ok());
  EXPECT_EQ(fu.scan_result_id(), f.scan_result_id());
  EXPECT_EQ(Metric(fu.metrics(), "reused"), 1);

  // Re-uploading the same bytes under the same id is fine; other bytes are not.
  EXPECT_TRUE(Upload(stub_.get(), HeaderFor("happy", bytes), bytes, 1 << 20).ok());
  std::string other = bytes;
  other[0] ^= 1;
  const grpc::Status clash = Upload(stub_.get(), HeaderFor("happy", other), other, 1 << 20);
  EXPECT_EQ(clash.error_code(), grpc::StatusCode::ALREADY_EXISTS) << clash.error_message();
}

TEST_F(ScanServiceTest, TwelveMegabyteChunkedUploadSucceeds) {
  std::string bytes(12'000'000, '\0');  // 1 M points
  for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<char>(i * 131 % 251);
  v1::UploadScanResponse up;
  const grpc::Status s = Upload(stub_.get(), HeaderFor("twelve-mb", bytes), bytes, 1 << 20, &up);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(up.points(), 1'000'000u);
  EXPECT_EQ(up.bytes(), 12'000'000u);
}

TEST_F(ScanServiceTest, UploadErrorsNameTheField) {
  const std::string bytes = XyzBytes(SmallScan().cloud).substr(0, 1200 * 12);
  const v1::ScanHeader good = HeaderFor("errors", bytes);
  auto expect = [&](const v1::ScanHeader& h, const std::string& data, std::size_t chunk,
                    grpc::StatusCode code, const std::string& needle, bool send_header = true) {
    const grpc::Status s = Upload(stub_.get(), h, data, chunk, nullptr, send_header);
    EXPECT_EQ(s.error_code(), code) << needle << ": " << s.error_message();
    EXPECT_NE(s.error_message().find(needle), std::string::npos) << s.error_message();
  };
  // Header-less: a chunk first, and an empty stream.
  expect(good, bytes, 4096, grpc::StatusCode::INVALID_ARGUMENT, "first UploadScanRequest must be",
         /*send_header=*/false);
  expect(good, "", 0, grpc::StatusCode::INVALID_ARGUMENT, "without a ScanHeader",
         /*send_header=*/false);
  // Checksum mismatch.
  v1::ScanHeader h = good;
  h.set_sha256_hex(Sha256Hex("something else"));
  expect(h, bytes, 4096, grpc::StatusCode::INVALID_ARGUMENT,
         "header.sha256_hex: checksum mismatch");
  h.set_sha256_hex("not-hex");
  expect(h, bytes, 4096, grpc::StatusCode::INVALID_ARGUMENT, "header.sha256_hex");
  // Count mismatch: total_bytes ≠ point_count × 12, and a stream shorter / longer than declared.
  h = good;
  h.set_point_count(1201);
  expect(h, bytes, 4096, grpc::StatusCode::INVALID_ARGUMENT, "header.total_bytes: 14400 but");
  expect(good, bytes.substr(0, 12000), 4096, grpc::StatusCode::INVALID_ARGUMENT,
         "header.total_bytes: 14400 declared but the stream ended after 12000");
  expect(good, bytes + std::string(12, 'x'), 4096, grpc::StatusCode::INVALID_ARGUMENT,
         "passes header.total_bytes");
  // Units and layout must be said.
  h = good;
  h.set_units(v1::UNITS_UNSPECIFIED);
  expect(h, bytes, 4096, grpc::StatusCode::INVALID_ARGUMENT,
         "header.units: UNITS_UNSPECIFIED; say UNITS_MILLIMETRES, UNITS_METRES or UNITS_AUTO");
  h = good;
  h.set_layout(v1::CLOUD_LAYOUT_UNSPECIFIED);
  expect(h, bytes, 4096, grpc::StatusCode::INVALID_ARGUMENT, "header.layout");
  h = good;
  h.set_scan_id("");
  expect(h, bytes, 4096, grpc::StatusCode::INVALID_ARGUMENT, "header.scan_id");
  // More points than the server accepts (default 20 M): refused before any byte is stored.
  h = good;
  h.set_point_count(30'000'000);
  h.set_total_bytes(360'000'000);
  expect(h, "", 0, grpc::StatusCode::RESOURCE_EXHAUSTED, "exceed this server's limit");
  // A chunk over 1 MiB but under the 2 MiB message limit.
  const std::string big(1'500'000, 'a');
  h = HeaderFor("big-chunk", big.substr(0, 1'499'988));
  expect(h, big.substr(0, 1'499'988), 1'499'988, grpc::StatusCode::INVALID_ARGUMENT,
         "chunks are at most");
  // Nothing half-written is left behind in the uploads directory.
  for (const auto& e : std::filesystem::directory_iterator(*dir_ + "/uploads")) {
    EXPECT_EQ(e.path().filename().string().rfind(".tmp-", 0), std::string::npos) << e.path();
  }
}

TEST_F(ScanServiceTest, SingleFiveMegabyteMessageIsResourceExhausted) {
  const std::string bytes(5'000'004, 'z');
  const grpc::Status s = Upload(stub_.get(), HeaderFor("five-mb", bytes), bytes, bytes.size());
  EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
}

TEST_F(ScanServiceTest, ProcessErrors) {
  auto expect = [&](const v1::ProcessScanRequest& req, grpc::StatusCode code,
                    const std::string& needle) {
    v1::ProcessScanResponse r;
    const grpc::Status s = Process(req, &r);
    EXPECT_EQ(s.error_code(), code) << needle << ": " << s.error_message();
    EXPECT_NE(s.error_message().find(needle), std::string::npos) << s.error_message();
  };
  v1::ProcessScanRequest req;
  expect(req, grpc::StatusCode::INVALID_ARGUMENT, "source:");
  req.set_scan_id("never-uploaded");
  expect(req, grpc::StatusCode::NOT_FOUND, "scan_id: 'never-uploaded' has not been uploaded");
  req.set_file_path(*dir_ + "/no-such.ply");
  expect(req, grpc::StatusCode::INVALID_ARGUMENT,
         "units: UNITS_UNSPECIFIED; say UNITS_MILLIMETRES, UNITS_METRES or UNITS_AUTO");
  req.set_units(v1::UNITS_MILLIMETRES);
  expect(req, grpc::StatusCode::NOT_FOUND, "file_path:");
  const std::string junk = *dir_ + "/junk.xyz";
  std::ofstream(junk) << "this is not a point cloud\n";
  req.set_file_path(junk);
  expect(req, grpc::StatusCode::INVALID_ARGUMENT, "file_path:");
  req.set_recipe("size9");
  expect(req, grpc::StatusCode::INVALID_ARGUMENT, "recipe: 'size9'");

  // A bad cloud: one NaN coordinate in an upload → INVALID_ARGUMENT naming the point.
  PointCloud cloud = SmallScan().cloud;
  cloud.points.resize(5000);
  cloud.points[17].y() = std::numeric_limits<float>::quiet_NaN();
  const std::string bytes = XyzBytes(cloud);
  ASSERT_TRUE(Upload(stub_.get(), HeaderFor("nan-cloud", bytes), bytes, 1 << 20).ok());
  v1::ProcessScanRequest nan;
  nan.set_scan_id("nan-cloud");
  v1::ProcessScanResponse r;
  const grpc::Status s = Process(nan, &r);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
  EXPECT_NE(s.error_message().find("17"), std::string::npos) << s.error_message();
  // Units of an upload are the header's; a contradicting request is refused.
  nan.set_units(v1::UNITS_METRES);
  EXPECT_EQ(Process(nan, &r).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

TEST_F(ScanServiceTest, TinyDeadlineIsDeadlineExceeded) {
  // Work that certainly outlasts the deadline: a whole scan stage on 100 k points (tens of ms),
  // of a cloud no other test has processed (one point moved), in the right units. (With wrong
  // units the stage refused within the 5 ms on a fast run: FAILED_PRECONDITION, a flaky test.)
  PointCloud cloud = SmallScan().cloud;
  cloud.points[0].x() += 0.001f;
  const std::string ply = *dir_ + "/deadline.ply";
  ASSERT_TRUE(WritePly(ply, cloud, {}).ok());
  v1::ProcessScanRequest req;
  req.set_file_path(ply);
  req.set_units(v1::UNITS_MILLIMETRES);
  v1::ProcessScanResponse r;
  const auto t0 = std::chrono::steady_clock::now();
  const grpc::Status s = Process(req, &r, /*timeout_ms=*/5);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << s.error_message();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(1));
}

TEST_F(ScanServiceTest, HealthAndReflection) {
  for (const char* service : {"", "inkcell.v1.ScanService"}) {
    absl::StatusOr<bool> up = rpc::CheckHealth(channel_, service, 5);
    ASSERT_TRUE(up.ok()) << up.status();
    EXPECT_TRUE(*up) << "'" << service << "'";
  }
  EXPECT_EQ(rpc::CheckHealth(channel_, "inkcell.v1.NoSuchService", 5).status().code(),
            absl::StatusCode::kNotFound);
  // A dependency goes down: the service and "" go NOT_SERVING, and back.
  server_->SetServing("inkcell.v1.ScanService", false);
  EXPECT_FALSE(*rpc::CheckHealth(channel_, "inkcell.v1.ScanService", 5));
  EXPECT_FALSE(*rpc::CheckHealth(channel_, "", 5));
  server_->SetServing("inkcell.v1.ScanService", true);
  EXPECT_TRUE(*rpc::CheckHealth(channel_, "", 5));

  std::string listing;
  const grpc::Status s = ListServicesViaReflection(channel_, &listing);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_NE(listing.find("inkcell.v1.ScanService"), std::string::npos);
  EXPECT_NE(listing.find("grpc.health.v1.Health"), std::string::npos);
}

TEST(ScanServerBootstrapTest, FullPoolIsResourceExhausted) {
  rpc::ServerOptions o = TestServerOptions();
  o.pool = {.threads = 1, .queue_capacity = 0};
  std::unique_ptr<rpc::Server> server = StartServer(o, MakeTempDir("pool"), false);
  ASSERT_NE(server, nullptr);
  std::promise<void> release;
  std::shared_future<void> gate = release.get_future().share();
  ASSERT_TRUE(server->pool().Submit([gate] { gate.wait(); }).ok());  // the only worker is busy
  auto stub = v1::ScanService::NewStub(LoopbackChannel(server->port()));
  grpc::ClientContext ctx;
  v1::ProcessScanRequest req;
  req.set_scan_id("anything");
  v1::ProcessScanResponse r;
  const grpc::Status s = stub->ProcessScan(&ctx, req, &r);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
  release.set_value();
  // Once the worker is free again the same call gets through to the service (NOT_FOUND: no
  // upload). Freed means the blocking task has returned, not just been released.
  for (int i = 0; i < 5000 && server->pool().running() + server->pool().queued() > 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  grpc::ClientContext ctx2;
  EXPECT_EQ(stub->ProcessScan(&ctx2, req, &r).error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST(ScanServerBootstrapTest, ShutdownLetsTheRunningCallFinish) {
  const std::string dir = MakeTempDir("shutdown");
  std::unique_ptr<rpc::Server> server = StartServer(TestServerOptions(), dir, false);
  ASSERT_NE(server, nullptr);
  const std::string ply = dir + "/ball.ply";
  ASSERT_TRUE(WritePly(ply, SmallScan().cloud, {}).ok());
  auto stub = v1::ScanService::NewStub(LoopbackChannel(server->port()));
  v1::ProcessScanRequest req;
  req.set_file_path(ply);
  req.set_units(v1::UNITS_MILLIMETRES);
  std::future<grpc::Status> call = std::async(std::launch::async, [&] {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    v1::ProcessScanResponse r;
    return stub->ProcessScan(&ctx, req, &r);
  });
  // Wait until the scan stage runs on the worker, then shut down under it.
  for (int i = 0; i < 2000 && server->pool().running() == 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ASSERT_EQ(server->pool().running(), 1u);
  server->Shutdown();
  const grpc::Status s = call.get();
  EXPECT_TRUE(s.ok()) << s.error_message();
  // After shutdown nothing answers.
  EXPECT_FALSE(rpc::CheckHealth(LoopbackChannel(server->port()), "", 1).ok());
}

TEST(ScanServerBootstrapTest, InsecureNonLoopbackBindIsRefused) {
  rpc::ServerOptions o = TestServerOptions();
  o.listen = "0.0.0.0:0";
  auto server = rpc::Server::Create(o, "test");
  ASSERT_FALSE(server.ok());
  EXPECT_EQ(server.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(server.status().message().find("only allowed on a loopback address"),
            std::string::npos);
  // The daemon says so and exits 2 without binding.
  const std::string cmd = absl::StrCat(INKCELL_SCAND, " --listen 0.0.0.0:0 --data-dir ",
                                       MakeTempDir("refuse"), " 2>&1");
  FILE* p = ::popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string out;
  char buf[512];
  while (std::fgets(buf, sizeof buf, p)) out += buf;
  const int rc = ::pclose(p);
  EXPECT_EQ(WEXITSTATUS(rc), 2) << out;
  EXPECT_NE(out.find("loopback"), std::string::npos) << out;
}

TEST(ScanServerSecurityTest, MutualTlsTokensAndRoles) {
  const TestPki pki = MakeTestPki();
  if (pki.ca.empty()) GTEST_SKIP() << "openssl CLI not available";
  const std::string dir = MakeTempDir("tls");
  const std::string tokens = dir + "/tokens.txt";
  std::ofstream(tokens) << "# role token name\n"
                           "operator operator-token-0123456789abcdefgh shift-lead\n"
                           "mes      mes-token-0123456789abcdef0123456 line-3\n";
  rpc::ServerOptions o = TestServerOptions();
  o.tls_cert = pki.server_cert;
  o.tls_key = pki.server_key;
  o.tls_ca = pki.ca;
  o.tokens_file = tokens;
  std::unique_ptr<rpc::Server> server = StartServer(o, dir, false);
  ASSERT_NE(server, nullptr);

  auto channel = [&](const std::string& token, const std::string& cert, const std::string& key) {
    rpc::ChannelOptions co;
    co.target = absl::StrCat("127.0.0.1:", server->port());
    co.tls_ca = pki.ca;
    co.tls_cert = cert;
    co.tls_key = key;
    co.token = token;
    absl::StatusOr<std::shared_ptr<grpc::Channel>> ch = rpc::MakeChannel(co);
    EXPECT_TRUE(ch.ok()) << ch.status();
    return *ch;
  };
  auto process = [](const std::shared_ptr<grpc::Channel>& ch) {
    auto stub = v1::ScanService::NewStub(ch);
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    v1::ProcessScanRequest req;
    req.set_scan_id("not-uploaded");
    v1::ProcessScanResponse resp;
    return stub->ProcessScan(&ctx, req, &resp);
  };
  // The operator passes authentication and authorisation and reaches the service (NOT_FOUND).
  grpc::Status s =
      process(channel("operator-token-0123456789abcdefgh", pki.client_cert, pki.client_key));
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND) << s.error_message();
  // MES may not call the stage services directly.
  s = process(channel("mes-token-0123456789abcdef0123456", pki.client_cert, pki.client_key));
  EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED) << s.error_message();
  EXPECT_NE(s.error_message().find("role 'mes'"), std::string::npos) << s.error_message();
  // No token, an unknown token.
  s = process(channel("", pki.client_cert, pki.client_key));
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED) << s.error_message();
  s = process(channel("guessed-token-0123456789abcdefghi", pki.client_cert, pki.client_key));
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED) << s.error_message();
  // Health needs no token (orchestrator probes), but still the client certificate.
  absl::StatusOr<bool> up =
      rpc::CheckHealth(channel("", pki.client_cert, pki.client_key), "inkcell.v1.ScanService", 5);
  ASSERT_TRUE(up.ok()) << up.status();
  EXPECT_TRUE(*up);
  // Back-off: this client certificate has failed twice (no token, a guess); two more guesses
  // lock it out, and then even the right token is refused unchecked for a while.
  for (int i = 0; i < 2; ++i) {
    s = process(channel(absl::StrCat("guess-", i, "-0123456789abcdef0123456789"), pki.client_cert,
                        pki.client_key));
    EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED) << s.error_message();
  }
  s = process(channel("operator-token-0123456789abcdefgh", pki.client_cert, pki.client_key));
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED) << s.error_message();
  EXPECT_NE(s.error_message().find("too many failed authentications"), std::string::npos)
      << s.error_message();
  // Every refusal of the token check is counted per method and code: MES once, then five
  // UNAUTHENTICATED (no token, a guess, two more guesses, the locked-out operator).
  const std::string text = server->metrics().Render();
  const std::string labels =
      "inkcell_grpc_server_refused_total{grpc_service=\"inkcell.v1.ScanService\","
      "grpc_method=\"ProcessScan\",grpc_code=";
  EXPECT_NE(text.find(labels + "\"PERMISSION_DENIED\"} 1\n"), std::string::npos) << text;
  EXPECT_NE(text.find(labels + "\"UNAUTHENTICATED\"} 5\n"), std::string::npos) << text;
  // Mutual TLS: no client certificate, or one from another CA, fails the handshake.
  EXPECT_EQ(process(channel("operator-token-0123456789abcdefgh", "", "")).error_code(),
            grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(process(channel("operator-token-0123456789abcdefgh", pki.foreign_cert, pki.foreign_key))
                .error_code(),
            grpc::StatusCode::UNAVAILABLE);
  // An insecure client cannot talk to the TLS port at all.
  EXPECT_FALSE(rpc::CheckHealth(LoopbackChannel(server->port()), "", 2).ok());
}

TEST(ScanServerSecurityTest, TokenLockoutIsPerConnectionWithoutClientCertificates) {
  const TestPki pki = MakeTestPki();
  if (pki.ca.empty()) GTEST_SKIP() << "openssl CLI not available";
  const std::string dir = MakeTempDir("tls-lockout");
  const std::string tokens = dir + "/tokens.txt";
  std::ofstream(tokens) << "operator operator-token-0123456789abcdefgh\n";
  rpc::ServerOptions o = TestServerOptions();
  o.tls_cert = pki.server_cert;
  o.tls_key = pki.server_key;
  o.tokens_file = tokens;  // TLS without client certificates: the peer is the connection
  std::unique_ptr<rpc::Server> server = StartServer(o, dir, false);
  ASSERT_NE(server, nullptr);
  absl::StatusOr<std::string> ca = ReadFileToString(pki.ca);
  ASSERT_TRUE(ca.ok()) << ca.status();
  // Each channel with a subchannel pool of its own, so each has its own connection.
  auto channel = [&] {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = *ca;
    grpc::ChannelArguments args;
    args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
    args.SetSslTargetNameOverride("localhost");
    return grpc::CreateCustomChannel(absl::StrCat("127.0.0.1:", server->port()),
                                     grpc::SslCredentials(ssl), args);
  };
  auto process = [](const std::shared_ptr<grpc::Channel>& ch, const std::string& token) {
    auto stub = v1::ScanService::NewStub(ch);
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    ctx.set_credentials(grpc::AccessTokenCredentials(token));
    v1::ProcessScanRequest req;
    req.set_scan_id("not-uploaded");
    v1::ProcessScanResponse resp;
    return stub->ProcessScan(&ctx, req, &resp);
  };
  std::shared_ptr<grpc::Channel> guesser = channel();
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(
        process(guesser, absl::StrCat("guess-", i, "-0123456789abcdef0123456789")).error_code(),
        grpc::StatusCode::UNAUTHENTICATED);
  }
  const grpc::Status locked = process(guesser, "operator-token-0123456789abcdefgh");
  EXPECT_EQ(locked.error_code(), grpc::StatusCode::UNAUTHENTICATED) << locked.error_message();
  EXPECT_NE(locked.error_message().find("too many failed authentications"), std::string::npos)
      << locked.error_message();
  // Another connection is not locked out by this one's failures.
  const grpc::Status other = process(channel(), "operator-token-0123456789abcdefgh");
  EXPECT_EQ(other.error_code(), grpc::StatusCode::NOT_FOUND) << other.error_message();
}

// A scan service with its own upload bounds, on a fresh server and data dir.
struct UploadBoundsServer {
  std::string dir;
  std::unique_ptr<rpc::Server> server;
  std::unique_ptr<v1::ScanService::Stub> stub;
};
UploadBoundsServer StartUploadBoundsServer(const std::string& name,
                                           const scan_server::ScanUploadOptions& uploads) {
  UploadBoundsServer u;
  u.dir = MakeTempDir(name);
  auto server = rpc::Server::Create(TestServerOptions(), "test");
  EXPECT_TRUE(server.ok()) << server.status();
  if (!server.ok()) return u;
  u.server = *std::move(server);
  scan_server::ScanStoreOptions so;
  so.data_dir = u.dir;
  so.file_root = u.dir;
  auto scan = scan_server::MakeScanService(so, &u.server->pool(), uploads);
  EXPECT_TRUE(scan.ok()) << scan.status();
  if (!scan.ok()) return u;
  u.server->AddService(*std::move(scan), scan_server::kScanServiceName,
                       scan_server::ScanServiceRoles());
  EXPECT_TRUE(u.server->Start().ok());
  u.stub = v1::ScanService::NewStub(LoopbackChannel(u.server->port()));
  return u;
}

int TemporaryUploads(const std::string& dir) {
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir + "/uploads")) {
    n += e.path().filename().string().rfind(".tmp-", 0) == 0;
  }
  return n;
}

// An upload stream left open: header sent, nothing more.
struct OpenUpload {
  grpc::ClientContext ctx;
  v1::UploadScanResponse resp;
  std::unique_ptr<grpc::ClientWriter<v1::UploadScanRequest>> writer;
  bool admitted = false;  // the server sent "inkcell-stream: admitted"
};
std::unique_ptr<OpenUpload> StartUpload(v1::ScanService::Stub* stub, const std::string& scan_id) {
  auto u = std::make_unique<OpenUpload>();
  u->ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
  u->writer = stub->UploadScan(&u->ctx, &u->resp);
  v1::UploadScanRequest req;
  *req.mutable_header() = HeaderFor(scan_id, std::string(1200, 'p'));
  // A refused stream may already be finished here, so the write's result is not checked.
  u->writer->Write(req);
  u->writer->WaitForInitialMetadata();
  const auto& md = u->ctx.GetServerInitialMetadata();
  const auto it = md.find(rpc::kStreamAdmittedMetadata);
  u->admitted = it != md.end() && it->second == "admitted";
  return u;
}

TEST(ScanUploadBoundsTest, StreamsBeyondTheCapAreResourceExhausted) {
  scan_server::ScanUploadOptions uploads;
  uploads.max_streams = 2;
  UploadBoundsServer u = StartUploadBoundsServer("upload-cap", uploads);
  ASSERT_NE(u.stub, nullptr);
  // Each waits until the server has admitted it (streams opened together may reach the server's
  // cap check in any order; before, the second could be the one refused and the test flaked).
  std::unique_ptr<OpenUpload> a = StartUpload(u.stub.get(), "cap-a");
  ASSERT_TRUE(a->admitted);
  std::unique_ptr<OpenUpload> b = StartUpload(u.stub.get(), "cap-b");
  ASSERT_TRUE(b->admitted);
  // Both hold their slots: a third is refused at once, and is told so without admission.
  std::unique_ptr<OpenUpload> third = StartUpload(u.stub.get(), "cap-third");
  EXPECT_FALSE(third->admitted);
  const grpc::Status refused = third->writer->Finish();
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << refused.error_message();
  EXPECT_NE(refused.error_message().find("--max-upload-streams"), std::string::npos)
      << refused.error_message();
  // One ends: a whole upload gets through again (once the server has released its slot).
  a->ctx.TryCancel();
  EXPECT_EQ(a->writer->Finish().error_code(), grpc::StatusCode::CANCELLED);
  const std::string bytes = XyzBytes(SmallScan().cloud).substr(0, 1200 * 12);
  grpc::Status s;
  for (int i = 0; i < 500; ++i) {
    s = Upload(u.stub.get(), HeaderFor("cap-c", bytes), bytes, 4096);
    if (s.error_code() != grpc::StatusCode::RESOURCE_EXHAUSTED) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_TRUE(s.ok()) << s.error_message();
  b->ctx.TryCancel();
  b->writer->Finish();
}

TEST(ScanUploadBoundsTest, IdleStreamIsCancelledAndItsTemporaryFileRemoved) {
  scan_server::ScanUploadOptions uploads;
  uploads.idle_timeout_s = 0.3;
  UploadBoundsServer u = StartUploadBoundsServer("upload-idle", uploads);
  ASSERT_NE(u.stub, nullptr);
  std::unique_ptr<OpenUpload> idle = StartUpload(u.stub.get(), "idle-a");
  // The client sends nothing more and waits for the server (up to its own 120 s deadline,
  // which it never reaches: before, the stream stayed open and held its file until then).
  const grpc::Status s = idle->writer->Finish();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::CANCELLED) << s.error_message();
  for (int i = 0; i < 500 && TemporaryUploads(u.dir) > 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(TemporaryUploads(u.dir), 0);
  // A stream that keeps sending is not idle, however long it lasts in total.
  const std::string bytes = XyzBytes(SmallScan().cloud).substr(0, 1200 * 12);
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  v1::UploadScanResponse r;
  auto w = u.stub->UploadScan(&ctx, &r);
  v1::UploadScanRequest req;
  *req.mutable_header() = HeaderFor("busy-a", bytes);
  ASSERT_TRUE(w->Write(req));
  for (std::size_t off = 0; off < bytes.size(); off += 1200) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));  // 12 chunks: ≈ 2 × the timeout
    req.set_chunk(bytes.substr(off, 1200));
    ASSERT_TRUE(w->Write(req));
  }
  w->WritesDone();
  const grpc::Status busy = w->Finish();
  EXPECT_TRUE(busy.ok()) << busy.error_message();
}

TEST(ScanUploadBoundsTest, DeclaredSizeAboveTheLimitIsRefusedBeforeAnyFile) {
  UploadBoundsServer u = StartUploadBoundsServer("upload-size", {});
  ASSERT_NE(u.stub, nullptr);
  v1::ScanHeader h = HeaderFor("one-gib", "x");
  h.set_layout(v1::CLOUD_LAYOUT_FILE);
  h.set_total_bytes(std::uint64_t{1} << 30);  // allowed before (the 1 GiB file limit)
  const grpc::Status s = Upload(u.stub.get(), h, "", 0);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
  EXPECT_NE(s.error_message().find("header.total_bytes"), std::string::npos) << s.error_message();
  EXPECT_NE(s.error_message().find("--max-upload-bytes"), std::string::npos) << s.error_message();
  EXPECT_EQ(TemporaryUploads(u.dir), 0);
}

// Spawns the real binary, reads the port it prints, calls it, sends SIGTERM.
TEST(ScanServerBootstrapTest, DaemonShutsDownGracefullyOnSigterm) {
  int out[2];
  ASSERT_EQ(::pipe(out), 0);
  const std::string data = MakeTempDir("daemon");
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::dup2(out[1], STDOUT_FILENO);
    ::close(out[0]);
    const int devnull = ::open("/dev/null", O_WRONLY);
    ::dup2(devnull, STDERR_FILENO);
    ::execl(INKCELL_SCAND, INKCELL_SCAND, "--listen", "127.0.0.1:0", "--data-dir", data.c_str(),
            "--shutdown-deadline", "3", static_cast<char*>(nullptr));
    ::_exit(127);
  }
  ::close(out[1]);
  std::string line;
  pollfd pfd{out[0], POLLIN, 0};
  while (line.find('\n') == std::string::npos && ::poll(&pfd, 1, 10'000) > 0) {
    char buf[256];
    const ssize_t n = ::read(out[0], buf, sizeof buf);
    if (n <= 0) break;
    line.append(buf, static_cast<std::size_t>(n));
  }
  ::close(out[0]);
  const std::string prefix = "listening on 127.0.0.1:";
  ASSERT_EQ(line.rfind(prefix, 0), 0u) << line;
  const int port = std::stoi(line.substr(prefix.size()));
  ASSERT_GT(port, 0);
  absl::StatusOr<bool> up = rpc::CheckHealth(LoopbackChannel(port), "inkcell.v1.ScanService", 5);
  ASSERT_TRUE(up.ok() && *up) << up.status();

  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(::kill(pid, SIGTERM), 0);
  int status = 0;
  pid_t done = 0;
  while ((done = ::waitpid(pid, &status, WNOHANG)) == 0 &&
         std::chrono::steady_clock::now() - t0 < std::chrono::seconds(5)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (done == 0) {
    ::kill(pid, SIGKILL);
    ::waitpid(pid, &status, 0);
    FAIL() << "inkcell-scand did not exit within 5 s of SIGTERM";
  }
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(4));
}

}  // namespace
}  // namespace inkcell::testing
