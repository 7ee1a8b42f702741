// inkcell-jobd as a process: SIGTERM while a stage call hangs. The daemon must exit within its
// stated bound (--shutdown-deadline + --shutdown-grace + 5 s) with the job left resumable, and
// start no new attempt after the signal. The stage services are an in-process stand-in whose scan
// never answers until its call is cancelled. And --min-free-bytes: health NOT_SERVING while the
// store's or the camera's file system is below the floor, naming it.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>

#include "common/file_util.h"
#include "common/rpc/client.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "inkcell/v1/job.grpc.pb.h"
#include "inkcell/v1/scan.grpc.pb.h"
#include "services/job/core/job_store.h"
#include "sim/cell/child_process.h"

namespace inkcell {
namespace {

namespace fs = std::filesystem;

// A scan service that hangs: it answers only when its call is cancelled (or after 10 min).
class HangingScan final : public v1::ScanService::Service {
 public:
  grpc::Status ProcessScan(grpc::ServerContext* ctx, const v1::ProcessScanRequest*,
                           v1::ProcessScanResponse*) override {
    {
      std::lock_guard<std::mutex> l(mu);
      ++calls;
      cv.notify_all();
    }
    const auto until = std::chrono::steady_clock::now() + std::chrono::minutes(10);
    while (!ctx->IsCancelled() && std::chrono::steady_clock::now() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    std::lock_guard<std::mutex> l(mu);
    if (ctx->IsCancelled()) ++cancelled;
    return grpc::Status(grpc::StatusCode::UNAVAILABLE, "scanner hung");
  }
  std::mutex mu;
  std::condition_variable cv;
  int calls = 0, cancelled = 0;
};

// The stand-in stage services on a free loopback port; *address is "127.0.0.1:PORT".
std::unique_ptr<grpc::Server> StartPeers(HangingScan& scan, std::string* address) {
  grpc::ServerBuilder b;
  int port = 0;
  b.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
  b.RegisterService(&scan);
  std::unique_ptr<grpc::Server> server = b.BuildAndStart();
  *address = "127.0.0.1:" + std::to_string(port);
  return server;
}

TEST(JobdShutdownTest, SigtermWhileAStageHangsStopsWithinTheBoundAndKeepsTheJobResumable) {
  const fs::path dir =
      fs::temp_directory_path() / ("inkcell_jobd_stop_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "camera");

  HangingScan scan;
  std::string peer;
  std::unique_ptr<grpc::Server> peers = StartPeers(scan, &peer);
  ASSERT_NE(peers, nullptr);

  constexpr double kShutdownDeadlineS = 1, kShutdownGraceS = 1;
  // The bound jobd states: --shutdown-deadline + --shutdown-grace + 5 s.
  const auto bound = std::chrono::milliseconds(
      static_cast<int>((kShutdownDeadlineS + kShutdownGraceS + 5) * 1000));
  absl::StatusOr<std::unique_ptr<cell::ChildProcess>> jobd =
      cell::ChildProcess::Spawn({INKCELL_JOBD,
                                 "--listen",
                                 "127.0.0.1:0",
                                 "--store",
                                 (dir / "jobs.db").string(),
                                 "--camera-dir",
                                 (dir / "camera").string(),
                                 "--scan-root",
                                 "/scans",
                                 "--scan",
                                 peer,
                                 "--planning",
                                 peer,
                                 "--motion",
                                 peer,
                                 "--inspection",
                                 peer,
                                 "--shutdown-deadline",
                                 std::to_string(kShutdownDeadlineS),
                                 "--shutdown-grace",
                                 std::to_string(kShutdownGraceS)},
                                (dir / "jobd.log").string(), "listening on ", absl::Seconds(30));
  ASSERT_TRUE(jobd.ok()) << jobd.status();
  const std::string address = (*jobd)->ready_line().substr(std::string("listening on ").size());

  auto stub =
      v1::JobService::NewStub(grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
  v1::CreateJobRequest req;
  req.set_request_id("req-hang");
  req.set_ball_id("ball-hang");
  req.set_recipe("size5");
  req.set_scan_path("hang.ply");
  req.set_units(v1::UNITS_MILLIMETRES);
  v1::CreateJobResponse created;
  {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    const grpc::Status s = stub->CreateJob(&ctx, req, &created);
    ASSERT_TRUE(s.ok()) << s.error_message();
  }
  {
    std::unique_lock<std::mutex> l(scan.mu);
    ASSERT_TRUE(scan.cv.wait_for(l, std::chrono::seconds(30), [&] { return scan.calls > 0; }));
  }

  (*jobd)->Signal(SIGTERM);
  const absl::StatusOr<int> exited = (*jobd)->Wait(absl::FromChrono(bound));
  ASSERT_TRUE(exited.ok()) << "inkcell-jobd was still running " << bound.count()
                           << " ms after SIGTERM with a stage call in flight";
  const int status = *exited;
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
  {
    std::lock_guard<std::mutex> l(scan.mu);
    EXPECT_EQ(scan.calls, 1);  // no new attempt after the signal
  }
  // The hung call was cancelled (its handler sees it shortly after jobd is gone).
  for (int i = 0; i < 500; ++i) {
    std::lock_guard<std::mutex> l(scan.mu);
    if (scan.cancelled == 1) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(scan.cancelled, 1);

  // The job is where it was, not lost and not failed: the next start resumes it.
  auto store = job::OpenSqliteJobStore((dir / "jobs.db").string(), {});
  ASSERT_TRUE(store.ok()) << store.status();
  absl::StatusOr<job::Job> j = (*store)->GetJob(created.job().job_id());
  ASSERT_TRUE(j.ok()) << j.status();
  EXPECT_EQ(j->state, job::JobState::kRegistered) << j->reason;
  EXPECT_EQ(j->scan_path, "/scans/hang.ply");
  store->reset();
  peers->Shutdown();
  fs::remove_all(dir);
}

TEST(JobdDiskFloorTest, HealthIsNotServingBelowTheFreeSpaceFloorAndNamesTheDirectory) {
  const fs::path dir =
      fs::temp_directory_path() / ("inkcell_jobd_floor_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "camera");
  // Peers that answer health: the job service's own health then depends on its disk only.
  grpc::EnableDefaultHealthCheckService(true);
  HangingScan scan;
  std::string peer;
  std::unique_ptr<grpc::Server> peers = StartPeers(scan, &peer);
  ASSERT_NE(peers, nullptr);
  // No floor, then one no disk meets (2^62 bytes).
  for (const std::string floor : {"0", "4611686018427387904"}) {
    const std::string log = (dir / ("jobd-" + floor + ".log")).string();
    absl::StatusOr<std::unique_ptr<cell::ChildProcess>> jobd = cell::ChildProcess::Spawn(
        {INKCELL_JOBD, "--listen", "127.0.0.1:0", "--store", (dir / "jobs.db").string(),
         "--camera-dir", (dir / "camera").string(), "--scan-root", "/scans", "--scan", peer,
         "--planning", peer, "--motion", peer, "--inspection", peer, "--min-free-bytes", floor},
        log, "listening on ", absl::Seconds(30));
    ASSERT_TRUE(jobd.ok()) << jobd.status();
    const std::string address = (*jobd)->ready_line().substr(std::string("listening on ").size());
    auto channel = grpc::CreateChannel(address.substr(0, address.find(' ')),
                                       grpc::InsecureChannelCredentials());
    const bool want = floor == "0";
    absl::StatusOr<bool> serving = !want;
    // The disk and the peers are looked at every second or so.
    for (int i = 0; i < 100 && (!serving.ok() || *serving != want); ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      serving = rpc::CheckHealth(channel, "", 2.0);
    }
    ASSERT_TRUE(serving.ok()) << serving.status();
    EXPECT_EQ(*serving, want) << "--min-free-bytes " << floor;
    (*jobd)->Signal(SIGTERM);
    (void)(*jobd)->Wait(absl::Seconds(20));
    absl::StatusOr<std::string> text = ReadFileToString(log);
    ASSERT_TRUE(text.ok()) << text.status();
    const bool said = text->find("disk space below the floor") != std::string::npos &&
                      text->find(dir.string()) != std::string::npos;
    EXPECT_EQ(said, !want) << *text;
  }
  peers->Shutdown();
  fs::remove_all(dir);
}

}  // namespace
}  // namespace inkcell
