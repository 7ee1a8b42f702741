// ProcessScan's file_path over real gRPC: opened beneath the scan service's file root only, read
// from the descriptor that was checked, never a FIFO or device, and no file content in errors.
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <thread>

#include "common/cloud_io.h"
#include "common/rpc/client.h"
#include "common/rpc/server.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "inkcell/v1/scan.grpc.pb.h"
#include "services/scan/server/scan_service.h"
#include "tests/service_test_util.h"

namespace inkcell::testing {
namespace {

namespace fs = std::filesystem;

class ScanFileRootTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = MakeTempDir("scan-file-root");
    fs::create_directories(fs::path(dir_) / "root");
    std::ofstream(dir_ + "/secret.txt") << "root:x:0:0:SECRET-LINE\n";
    ASSERT_TRUE(WritePly(dir_ + "/outside.ply", SmallScan().cloud, {}).ok());
    ASSERT_TRUE(WritePly(Root("inside.ply"), SmallScan().cloud, {}).ok());
    absl::StatusOr<std::unique_ptr<rpc::Server>> server =
        rpc::Server::Create(TestServerOptions(), "test");
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = *std::move(server);
    scan_server::ScanStoreOptions so;
    so.data_dir = dir_ + "/data";
    so.file_root = dir_ + "/root";
    auto scan = scan_server::MakeScanService(so, &server_->pool());
    ASSERT_TRUE(scan.ok()) << scan.status();
    server_->AddService(*std::move(scan), scan_server::kScanServiceName,
                        scan_server::ScanServiceRoles());
    ASSERT_TRUE(server_->Start().ok());
    channel_ = LoopbackChannel(server_->port());
    stub_ = v1::ScanService::NewStub(channel_);
  }
  void TearDown() override {
    server_.reset();
    fs::remove_all(dir_);
  }
  std::string Root(const std::string& name) const { return dir_ + "/root/" + name; }

  grpc::Status Process(const std::string& path, v1::ProcessScanResponse* resp = nullptr) {
    v1::ProcessScanRequest req;
    req.set_file_path(path);
    req.set_units(v1::UNITS_MILLIMETRES);
    v1::ProcessScanResponse local;
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    return stub_->ProcessScan(&ctx, req, resp ? resp : &local);
  }

  std::string dir_;
  std::unique_ptr<rpc::Server> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::ScanService::Stub> stub_;
};

TEST_F(ScanFileRootTest, RefusesEveryPathThatLeavesTheRootOrIsNotARegularFile) {
  ASSERT_EQ(::mkfifo(Root("pipe.ply").c_str(), 0600), 0);
  fs::create_symlink(dir_ + "/outside.ply", Root("link.ply"));
  fs::create_symlink("loop-b.ply", Root("loop-a.ply"));
  fs::create_symlink("loop-a.ply", Root("loop-b.ply"));
  const std::string long_component(300, 'n');
  for (const std::string& p :
       {dir_ + "/outside.ply", Root("../outside.ply"), std::string("../secret.txt"),
        std::string("/etc/shadow"), Root("link.ply"), Root("loop-a.ply"),
        Root(long_component + "/x.ply"), Root("pipe.ply"), std::string("/dev/zero")}) {
    const grpc::Status s = Process(p);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << p << ": " << s.error_message();
    EXPECT_NE(s.error_message().find("file_path"), std::string::npos) << p;
    EXPECT_EQ(s.error_message().find("SECRET"), std::string::npos) << p;
    EXPECT_LT(s.error_message().size(), 600u) << p;
  }
  // The service is up and still reads what lies beneath its root.
  v1::ProcessScanResponse r;
  const grpc::Status ok = Process(Root("inside.ply"), &r);
  EXPECT_TRUE(ok.ok()) << ok.error_message();
  EXPECT_TRUE(*rpc::CheckHealth(channel_, scan_server::kScanServiceName, 2.0));
}

TEST_F(ScanFileRootTest, AFileThatIsNotACloudIsRefusedWithoutQuotingIt) {
  std::ofstream(Root("passwd")) << "root:x:0:0:root:/root:/bin/bash\n";
  const grpc::Status s = Process(Root("passwd"));
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(s.error_message().find("root:x"), std::string::npos) << s.error_message();
  EXPECT_EQ(s.error_message().find("/bin/bash"), std::string::npos) << s.error_message();
}

TEST_F(ScanFileRootTest, ASymlinkSwappedDuringTheCallsNeverServesTheOutsideFile) {
  // A different cloud outside: if it were ever read, its sphere would differ from inside.ply's.
  sim::SimulatedScan other = SmallScan();
  for (Eigen::Vector3f& p : other.cloud.points) p *= 1.25F;
  ASSERT_TRUE(WritePly(dir_ + "/outside.ply", other.cloud, {}).ok());
  v1::ProcessScanResponse inside;
  ASSERT_TRUE(Process(Root("inside.ply"), &inside).ok());
  std::atomic<bool> stop{false};
  std::thread flipper([&] {
    for (int i = 0; !stop.load(); ++i) {
      std::error_code ec;
      const std::string tmp = Root("race.tmp");
      fs::remove(tmp, ec);
      fs::create_symlink(i % 2 ? std::string("inside.ply") : dir_ + "/outside.ply", tmp, ec);
      fs::rename(tmp, Root("race.ply"), ec);
    }
  });
  int served = 0, outside = 0;
  for (int i = 0; i < 40; ++i) {
    v1::ProcessScanResponse r;
    if (Process(Root("race.ply"), &r).ok()) {
      ++served;
      if (std::abs(r.sphere().radius_mm() - inside.sphere().radius_mm()) > 1.0) ++outside;
    }
  }
  stop = true;
  flipper.join();
  EXPECT_EQ(outside, 0) << "of " << served << " served";
}

TEST(ScanStoreOptionsTest, TheDefaultFileRootIsTheDataDirsFilesDirectory) {
  scan_server::ScanStoreOptions o;
  o.data_dir = "/var/lib/inkcell";
  EXPECT_EQ(o.EffectiveFileRoot(), "/var/lib/inkcell/files");
  o.file_root = "/srv/scans";
  EXPECT_EQ(o.EffectiveFileRoot(), "/srv/scans");
}

}  // namespace
}  // namespace inkcell::testing
