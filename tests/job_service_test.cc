// The job service over real gRPC on loopback (port 0): its API, error codes, idempotency,
// watch streams, cancel/in-doubt rules and restart recovery. The four stage services are small
// stand-ins here (scripted answers, counted calls), so each job-service rule can be driven
// deterministically; the whole cell with the real services is the end-to-end test.
#include "services/job/server/job_service.h"

#include <unistd.h>

#include <atomic>
#include <cmath>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <future>
#include <mutex>
#include <thread>

#include "absl/strings/match.h"
#include "common/rpc/client.h"
#include "common/rpc/log.h"
#include "common/rpc/server.h"
#include "common/sha256.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "inkcell/v1/inspection.grpc.pb.h"
#include "inkcell/v1/job.grpc.pb.h"
#include "inkcell/v1/motion.grpc.pb.h"
#include "inkcell/v1/planning.grpc.pb.h"
#include "inkcell/v1/scan.grpc.pb.h"
#include "services/job/core/artifact_holds.h"
#include "services/job/core/job_runner.h"
#include "services/job/core/notifying_job_store.h"
#include "services/job/server/camera.h"
#include "services/job/server/grpc_stage_runner.h"
#include "services/job/server/logging_job_store.h"
#include "services/job/server/peer_health.h"

namespace inkcell {
namespace {

namespace fs = std::filesystem;
using v1::JobState;

// ---- stand-in stage services ------------------------------------------------------------------

struct Script {
  std::mutex mu;
  std::condition_variable cv;
  int scans = 0, plans = 0, trajectories = 0, executions = 0, inspections = 0;
  bool hold_execution = false;   // Execute waits until released
  bool break_execution = false;  // Execute ends with UNAVAILABLE after one progress message
  double coverage = 0.99;
  // What the stages were sent last.
  std::string scan_recipe, scan_file, inspect_recipe, overlay_path;
  v1::PlanPathRequest plan_request;
  double ink_speed_mm_s = -1;
};

class FakeScan final : public v1::ScanService::Service {
 public:
  explicit FakeScan(Script& s) : s_(s) {}
  grpc::Status ProcessScan(grpc::ServerContext*, const v1::ProcessScanRequest* req,
                           v1::ProcessScanResponse* resp) override {
    std::lock_guard<std::mutex> l(s_.mu);
    ++s_.scans;
    s_.scan_recipe = req->recipe();
    s_.scan_file = req->file_path();
    if (req->file_path().find("bad") != std::string::npos) {
      return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "file_path: not a point cloud");
    }
    resp->set_scan_result_id("scan-" + req->ball_id());
    resp->mutable_sphere()->set_radius_mm(110.2);
    resp->mutable_sphere()->set_rms_mm(0.031);
    return grpc::Status::OK;
  }

 private:
  Script& s_;
};

class FakePlanning final : public v1::PlanningService::Service {
 public:
  explicit FakePlanning(Script& s) : s_(s) {}
  grpc::Status PlanPath(grpc::ServerContext*, const v1::PlanPathRequest* req,
                        v1::PlanPathResponse* resp) override {
    std::lock_guard<std::mutex> l(s_.mu);
    ++s_.plans;
    s_.plan_request = *req;
    if (req->scan_result_id().find("incomplete") != std::string::npos) {
      // What the planning service answers when the plan's self-check fails.
      return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                          "plan is incomplete: plan covers 81.0 % of the detected groove network "
                          "(minimum 99.0 %); largest uncovered stretch: 186.5 mm of unscanned "
                          "groove from B (81.4, -0.1, 72.2) to (-83.1, 0.0, 70.2) (S (4.0, 69.7, "
                          "360.7) to (-103.4, 34.5, 241.2)); it must not be inked");
    }
    resp->set_plan_id("plan-of-" + req->scan_result_id());
    auto* coverage = resp->add_metrics();
    coverage->set_name("plan_coverage");
    coverage->set_value(0.997);
    for (int i = 0; i < 3; ++i) resp->add_curves()->set_name("curve");
    return grpc::Status::OK;
  }

 private:
  Script& s_;
};

class FakeMotion final : public v1::MotionService::Service {
 public:
  explicit FakeMotion(Script& s) : s_(s) {}
  grpc::Status PlanTrajectory(grpc::ServerContext*, const v1::PlanTrajectoryRequest* req,
                              v1::PlanTrajectoryResponse* resp) override {
    std::lock_guard<std::mutex> l(s_.mu);
    ++s_.trajectories;
    s_.ink_speed_mm_s = req->ink_speed_mm_s();
    resp->set_trajectory_id("traj-of-" + req->plan_id());
    resp->set_cycle_time_s(0.5);
    return grpc::Status::OK;
  }
  grpc::Status Execute(grpc::ServerContext* ctx, const v1::ExecuteRequest* req,
                       grpc::ServerWriter<v1::ExecuteProgress>* w) override {
    std::unique_lock<std::mutex> l(s_.mu);
    ++s_.executions;
    ops.push_back(req->operation_id());
    v1::ExecuteProgress p;
    p.set_result(v1::EXECUTION_RESULT_RUNNING);
    w->Write(p);
    if (s_.break_execution) {
      return grpc::Status(grpc::StatusCode::UNAVAILABLE, "connection to the drives lost");
    }
    s_.cv.wait(l, [&] { return !s_.hold_execution || ctx->IsCancelled(); });
    p.set_result(v1::EXECUTION_RESULT_COMPLETED);
    p.set_duration_s(0.5);
    w->Write(p);
    return grpc::Status::OK;
  }
  std::vector<std::string> ops;

 private:
  Script& s_;
};

class FakeInspection final : public v1::InspectionService::Service {
 public:
  explicit FakeInspection(Script& s) : s_(s) {}
  grpc::Status Inspect(grpc::ServerContext*, const v1::InspectRequest* req,
                       v1::InspectionReport* resp) override {
    std::lock_guard<std::mutex> l(s_.mu);
    ++s_.inspections;
    s_.inspect_recipe = req->recipe();
    s_.overlay_path = req->overlay_png_path();
    resp->set_coverage(s_.coverage);
    resp->set_overflow_of_ink(0.01);
    resp->set_pass(s_.coverage >= 0.95);
    return grpc::Status::OK;
  }

 private:
  Script& s_;
};

// ---- fixture: the stand-ins on one server, the real job service on another ----------------------

class JobServiceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("inkcell_jobsvc_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "camera");
    grpc::EnableDefaultHealthCheckService(true);  // the stand-ins answer health checks too
    grpc::ServerBuilder b;
    int port = 0;
    b.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
    scan_ = std::make_unique<FakeScan>(script_);
    planning_ = std::make_unique<FakePlanning>(script_);
    motion_ = std::make_unique<FakeMotion>(script_);
    inspection_ = std::make_unique<FakeInspection>(script_);
    b.RegisterService(scan_.get());
    b.RegisterService(planning_.get());
    b.RegisterService(motion_.get());
    b.RegisterService(inspection_.get());
    peers_server_ = b.BuildAndStart();
    ASSERT_NE(peers_server_, nullptr);
    peers_address_ = "127.0.0.1:" + std::to_string(port);
    StartJobService();
  }

  void StartJobService() {
    auto sqlite = job::OpenSqliteJobStore((dir_ / "jobs.db").string(), {});
    ASSERT_TRUE(sqlite.ok()) << sqlite.status();
    // The stages' directories as the shared data volume shows them (artifact_holds.h).
    hold_dirs_ = {{"images", (dir_ / "camera").string()}};
    for (const char* k : {"scans", "plans", "trajectories", "executions"}) {
      fs::create_directories(dir_ / "data" / k);
      hold_dirs_[k] = (dir_ / "data" / k).string();
    }
    store_ = std::make_unique<job::NotifyingJobStore>(
        std::make_unique<job::HoldingJobStore>(*std::move(sqlite), hold_dirs_, nullptr));
    auto ch = grpc::CreateChannel(peers_address_, grpc::InsecureChannelCredentials());
    camera_ =
        std::make_unique<job::DirectoryCamera>((dir_ / "camera").string(), absl::Milliseconds(200));
    stages_ = std::make_unique<job::GrpcStageRunner>(*store_, job::StagePeers{ch, ch, ch, ch},
                                                     job::StageDeadlines{}, *camera_);
    job::JobRunnerOptions ro;
    ro.orchestrator.first_backoff = absl::Milliseconds(10);
    runner_ = std::make_unique<job::JobRunner>(*store_, *stages_, ro);
    rpc::ServerOptions o;
    o.listen = "127.0.0.1:0";
    auto server = rpc::Server::Create(o, "inkcell-jobd-test");
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = *std::move(server);
    job::JobServiceOptions so;
    so.scan_root = "/scans";
    so.watch_poll = watch_poll_;
    so.hold_dirs = hold_dirs_;
    auto svc = std::make_unique<job::JobServiceImpl>(*store_, *runner_, server_->pool(), so);
    service_ = svc.get();
    server_->AddService(std::move(svc), "inkcell.v1.JobService", {});
    ASSERT_TRUE(server_->Start().ok());
    ASSERT_TRUE(runner_->Start().ok());
    auto channel = grpc::CreateChannel(server_->address(), grpc::InsecureChannelCredentials());
    stub_ = v1::JobService::NewStub(channel);
    channel_ = channel;
  }

  void StopJobService() {
    service_->Shutdown();
    server_->Shutdown();
    runner_->Stop();
    server_.reset();
    runner_.reset();
    stages_.reset();
    store_.reset();
  }

  void TearDown() override {
    {
      std::lock_guard<std::mutex> l(script_.mu);
      script_.hold_execution = false;
      script_.cv.notify_all();
    }
    if (server_) StopJobService();
    peers_server_->Shutdown();
    fs::remove_all(dir_);
  }

  void CameraImages(const std::string& ball) {
    fs::create_directories(dir_ / "camera" / ball);
    std::ofstream(dir_ / "camera" / ball / "before.png") << "x";
    std::ofstream(dir_ / "camera" / ball / "after.png") << "x";
  }

  v1::CreateJobRequest Request(const std::string& n) {
    v1::CreateJobRequest r;
    r.set_request_id("req-" + n);
    r.set_ball_id("ball-" + n);
    r.set_recipe("size7");
    r.set_scan_path("/scans/" + n + ".ply");
    r.set_units(v1::UNITS_MILLIMETRES);
    return r;
  }

  grpc::Status Create(const v1::CreateJobRequest& r, v1::CreateJobResponse* out) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    return stub_->CreateJob(&ctx, r, out);
  }

  v1::Job Get(const std::string& id) {
    grpc::ClientContext ctx;
    v1::GetJobRequest r;
    r.set_job_id(id);
    v1::Job j;
    EXPECT_TRUE(stub_->GetJob(&ctx, r, &j).ok());
    return j;
  }

  // Watches until the job rests (terminal or IN_DOUBT); returns the states seen.
  std::vector<JobState> Watch(const std::string& id, JobState until) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
    v1::WatchJobRequest r;
    r.set_job_id(id);
    auto reader = stub_->WatchJob(&ctx, r);
    std::vector<JobState> seen;
    v1::JobEvent e;
    while (reader->Read(&e)) {
      seen.push_back(e.to());
      if (e.to() == until) {
        ctx.TryCancel();
        break;
      }
    }
    reader->Finish();
    return seen;
  }

  fs::path dir_;
  job::HoldDirs hold_dirs_;
  absl::Duration watch_poll_ = absl::Milliseconds(250);
  Script script_;
  std::unique_ptr<FakeScan> scan_;
  std::unique_ptr<FakePlanning> planning_;
  std::unique_ptr<FakeMotion> motion_;
  std::unique_ptr<FakeInspection> inspection_;
  std::unique_ptr<grpc::Server> peers_server_;
  std::string peers_address_;
  std::unique_ptr<job::NotifyingJobStore> store_;
  std::unique_ptr<job::DirectoryCamera> camera_;
  std::unique_ptr<job::GrpcStageRunner> stages_;
  std::unique_ptr<job::JobRunner> runner_;
  std::unique_ptr<rpc::Server> server_;
  job::JobServiceImpl* service_ = nullptr;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::JobService::Stub> stub_;
};

TEST_F(JobServiceTest, HealthAndAJobFromCreationToPassedWatched) {
  EXPECT_TRUE(*rpc::CheckHealth(channel_, "inkcell.v1.JobService", 2.0));
  EXPECT_TRUE(*rpc::CheckHealth(channel_, "", 2.0));
  CameraImages("ball-1");
  v1::CreateJobResponse c;
  ASSERT_TRUE(Create(Request("1"), &c).ok());
  EXPECT_TRUE(c.created());
  const std::vector<JobState> seen = Watch(c.job().job_id(), v1::JOB_STATE_PASSED);
  EXPECT_EQ(seen, (std::vector<JobState>{v1::JOB_STATE_REGISTERED, v1::JOB_STATE_SCANNED,
                                         v1::JOB_STATE_PLANNED, v1::JOB_STATE_EXECUTING,
                                         v1::JOB_STATE_EXECUTED, v1::JOB_STATE_INSPECTED,
                                         v1::JOB_STATE_PASSED}));
  const v1::Job j = Get(c.job().job_id());
  EXPECT_EQ(j.state(), v1::JOB_STATE_PASSED);
  EXPECT_DOUBLE_EQ(j.metrics().coverage(), 0.99);
  EXPECT_DOUBLE_EQ(j.metrics().fit_rms_mm(), 0.031);
  EXPECT_EQ(j.metrics().curves(), 3u);
  // The trajectory it planned and executed (for its plot): the motion service's id.
  EXPECT_TRUE(j.trajectory_id().starts_with("traj-of-plan-of-")) << j.trajectory_id();
  EXPECT_EQ(script_.executions, 1);
}

TEST_F(JobServiceTest, ListJobEventsAnswersTheHistoryAtOnceInPages) {
  CameraImages("ball-e");
  v1::CreateJobResponse c;
  ASSERT_TRUE(Create(Request("e"), &c).ok());
  Watch(c.job().job_id(), v1::JOB_STATE_PASSED);
  auto list = [&](std::int64_t after, int page, v1::ListJobEventsResponse* out) {
    grpc::ClientContext ctx;
    v1::ListJobEventsRequest r;
    r.set_job_id(c.job().job_id());
    r.set_after_seq(after);
    r.set_page_size(page);
    return stub_->ListJobEvents(&ctx, r, out);
  };
  v1::ListJobEventsResponse all;
  ASSERT_TRUE(list(0, 0, &all).ok());
  std::vector<JobState> to;
  for (const v1::JobEvent& e : all.events()) to.push_back(e.to());
  EXPECT_EQ(to, (std::vector<JobState>{v1::JOB_STATE_REGISTERED, v1::JOB_STATE_SCANNED,
                                       v1::JOB_STATE_PLANNED, v1::JOB_STATE_EXECUTING,
                                       v1::JOB_STATE_EXECUTED, v1::JOB_STATE_INSPECTED,
                                       v1::JOB_STATE_PASSED}));
  EXPECT_EQ(all.next_after_seq(), 0);
  EXPECT_EQ(all.events(6).reason(), "coverage and overflow within the recipe");
  for (int i = 1; i < all.events_size(); ++i) {
    EXPECT_GT(all.events(i).seq(), all.events(i - 1).seq());
    EXPECT_GE(all.events(i).at_unix_ms(), all.events(i - 1).at_unix_ms());
  }
  // Pages of 3: 3 + 3 + 1, each continuing where the last ended.
  std::vector<std::int64_t> seqs;
  std::int64_t after = 0;
  for (int page = 0; page < 3; ++page) {
    v1::ListJobEventsResponse r;
    ASSERT_TRUE(list(after, 3, &r).ok());
    for (const v1::JobEvent& e : r.events()) seqs.push_back(e.seq());
    after = r.next_after_seq();
    EXPECT_EQ(after == 0, page == 2) << page;
  }
  ASSERT_EQ(seqs.size(), 7u);
  EXPECT_EQ(seqs.back(), all.events(6).seq());
  v1::ListJobEventsResponse r;
  EXPECT_EQ(list(0, 1001, &r).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(list(-1, 0, &r).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  grpc::ClientContext ctx;
  v1::ListJobEventsRequest unknown;
  unknown.set_job_id("J-000000000000");
  EXPECT_EQ(stub_->ListJobEvents(&ctx, unknown, &r).error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST_F(JobServiceTest, AnOperatorsChangeNamesTheCallerInTheJobsEvents) {
  {
    std::lock_guard<std::mutex> l(script_.mu);
    script_.break_execution = true;
  }
  CameraImages("ball-w");
  v1::CreateJobResponse c;
  ASSERT_TRUE(Create(Request("w"), &c).ok());
  Watch(c.job().job_id(), v1::JOB_STATE_IN_DOUBT);
  runner_->WaitIdle();
  v1::ResolveInDoubtRequest rr;
  rr.set_job_id(c.job().job_id());
  rr.set_request_id("op-w");
  rr.set_inked(false);
  rr.set_note("no ink seen on the ball");
  v1::Job j;
  grpc::ClientContext ctx;
  ASSERT_TRUE(stub_->ResolveInDoubt(&ctx, rr, &j).ok());
  EXPECT_EQ(j.state(), v1::JOB_STATE_FAILED);
  // Without tokens the caller is its address; with tokens "NAME (ROLE) from ..." (rpc_test).
  EXPECT_TRUE(absl::StartsWith(
      j.reason(), "operator: the ball was not inked (request op-w) from ipv4:127.0.0.1:"))
      << j.reason();
  EXPECT_TRUE(absl::EndsWith(j.reason(), ": no ink seen on the ball")) << j.reason();
  grpc::ClientContext lctx;
  v1::ListJobEventsRequest lr;
  lr.set_job_id(c.job().job_id());
  v1::ListJobEventsResponse events;
  ASSERT_TRUE(stub_->ListJobEvents(&lctx, lr, &events).ok());
  ASSERT_GT(events.events_size(), 0);
  const v1::JobEvent& last = events.events(events.events_size() - 1);
  EXPECT_EQ(last.from(), v1::JOB_STATE_IN_DOUBT);
  EXPECT_EQ(last.to(), v1::JOB_STATE_FAILED);
  EXPECT_EQ(last.reason(), j.reason());
}

// Every state-changing call leaves one audit record: a change in its own transaction, a
// refusal or a replay on its own, each with the method, the job or recipe, the code and the
// peer. The trail reads back exactly, per job too, and a bad page is refused.
TEST_F(JobServiceTest, EveryStateChangingCallIsAuditedRefusalsAndReplaysToo) {
  CameraImages("ball-a");
  v1::CreateJobResponse c;
  ASSERT_TRUE(Create(Request("a"), &c).ok());  // 1 OK (written)
  ASSERT_TRUE(Create(Request("a"), &c).ok());  // 2 OK, a replay
  v1::CreateJobRequest bad = Request("b");
  bad.set_ball_id("../etc");
  EXPECT_EQ(Create(bad, &c).error_code(), grpc::StatusCode::INVALID_ARGUMENT);  // 3
  const std::string id = c.job().job_id();
  Watch(id, v1::JOB_STATE_PASSED);
  runner_->WaitIdle();
  {
    grpc::ClientContext ctx;
    v1::ResolveInDoubtRequest r;
    r.set_job_id(id);
    r.set_request_id("op-1");
    v1::Job j;
    EXPECT_EQ(stub_->ResolveInDoubt(&ctx, r, &j).error_code(),  // 4
              grpc::StatusCode::FAILED_PRECONDITION);
  }
  {
    grpc::ClientContext ctx;
    v1::CancelJobRequest r;
    r.set_job_id(id);
    v1::Job j;
    EXPECT_EQ(stub_->CancelJob(&ctx, r, &j).error_code(),  // 5
              grpc::StatusCode::FAILED_PRECONDITION);
  }
  {
    grpc::ClientContext ctx;
    v1::CreateRecipeRequest r;
    r.mutable_recipe()->set_name("size5");
    v1::Recipe out;
    EXPECT_EQ(stub_->CreateRecipe(&ctx, r, &out).error_code(),  // 6
              grpc::StatusCode::INVALID_ARGUMENT);
  }
  auto list = [&](const std::string& target, bool oldest_first, int page_size,
                  v1::ListAuditResponse* out) {
    grpc::ClientContext ctx;
    v1::ListAuditRequest r;
    r.set_target(target);
    r.set_oldest_first(oldest_first);
    r.set_page_size(page_size);
    return stub_->ListAudit(&ctx, r, out);
  };
  v1::ListAuditResponse all;
  ASSERT_TRUE(list("", true, 0, &all).ok());
  std::vector<std::string> rows;
  for (const v1::AuditRecord& a : all.records()) {
    rows.push_back(a.method() + " " + a.target() + " " + a.code());
    EXPECT_TRUE(absl::StartsWith(a.peer(), "ipv4:127.0.0.1:")) << a.peer();
    EXPECT_EQ(a.identity(), "");  // no tokens on this server
    EXPECT_GT(a.at_unix_ms(), 0);
  }
  EXPECT_EQ(rows, (std::vector<std::string>{
                      "CreateJob " + id + " OK",
                      "CreateJob " + id + " OK",
                      "CreateJob  INVALID_ARGUMENT",
                      "ResolveInDoubt " + id + " FAILED_PRECONDITION",
                      "CancelJob " + id + " FAILED_PRECONDITION",
                      "CreateRecipe size5 INVALID_ARGUMENT",
                  }));
  ASSERT_EQ(all.records_size(), 6);
  EXPECT_TRUE(absl::StartsWith(all.records(0).message(), "created for ball ball-a, recipe size7"))
      << all.records(0).message();
  EXPECT_TRUE(absl::StrContains(all.records(1).message(), "nothing changed"))
      << all.records(1).message();
  EXPECT_TRUE(absl::StrContains(all.records(2).message(), "ball_id")) << all.records(2).message();
  EXPECT_TRUE(absl::StrContains(all.records(3).message(), "not IN_DOUBT"))
      << all.records(3).message();
  // One job's records, newest first, in pages of 3.
  v1::ListAuditResponse page;
  ASSERT_TRUE(list(id, false, 0, &page).ok());
  EXPECT_EQ(page.records_size(), 4);
  ASSERT_TRUE(list(id, /*oldest_first=*/false, 3, &page).ok());
  ASSERT_EQ(page.records_size(), 3);
  EXPECT_EQ(page.records(0).method(), "CancelJob");
  EXPECT_NE(page.next_cursor(), 0);
  EXPECT_EQ(list("", false, 1001, &page).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(list("../x", false, 0, &page).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  // A time window: [since, until) in Unix milliseconds, either side open at 0.
  auto window = [&](std::int64_t since, std::int64_t until, v1::ListAuditResponse* out) {
    grpc::ClientContext ctx;
    v1::ListAuditRequest r;
    r.set_since_unix_ms(since);
    r.set_until_unix_ms(until);
    return stub_->ListAudit(&ctx, r, out);
  };
  const std::int64_t oldest = all.records(0).at_unix_ms(), newest = all.records(5).at_unix_ms();
  ASSERT_TRUE(window(oldest, newest + 1, &page).ok());
  EXPECT_EQ(page.records_size(), 6);
  ASSERT_TRUE(window(newest + 1, 0, &page).ok());
  EXPECT_EQ(page.records_size(), 0);
  ASSERT_TRUE(window(0, oldest, &page).ok());
  EXPECT_EQ(page.records_size(), 0);
  ASSERT_TRUE(window(0, newest + 1, &page).ok());
  EXPECT_EQ(page.records_size(), 6);
  EXPECT_EQ(window(oldest, oldest, &page).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(window(-1, 0, &page).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

TEST_F(JobServiceTest, AFailedJobsArtifactsAreHeldUntilAnOperatorReleasesThem) {
  {
    std::lock_guard<std::mutex> l(script_.mu);
    script_.break_execution = true;
  }
  CameraImages("ball-h");
  v1::CreateJobResponse c;
  ASSERT_TRUE(Create(Request("h"), &c).ok());
  const std::string id = c.job().job_id();
  Watch(id, v1::JOB_STATE_IN_DOUBT);
  runner_->WaitIdle();
  // Every stage's artifact is held: the names the stages answered, the motion ledger's name of
  // the execution that broke off (sha256 of its operation id), the ball's images.
  ASSERT_EQ(motion_->ops.size(), 1u);
  const std::string exec = Sha256Hex(motion_->ops[0]).substr(0, 32);
  const std::vector<std::pair<std::string, std::string>> held = {
      {"scans", "scan-ball-h"},
      {"plans", "plan-of-scan-ball-h"},
      {"trajectories", "traj-of-plan-of-scan-ball-h"},
      {"executions", exec},
      {"images", "ball-h"}};
  for (const auto& [kind, name] : held) {
    EXPECT_TRUE(fs::exists(hold_dirs_[kind] + "/.holds/" + name)) << kind << " " << name;
  }
  fs::create_directories(hold_dirs_["plans"] + "/plan-of-scan-ball-h");  // on disk: present

  auto release = [&](const std::string& request_id, v1::Job* out) {
    v1::ReleaseArtifactsRequest rr;
    rr.set_job_id(id);
    rr.set_request_id(request_id);
    rr.set_note("scrap bin, seen by QA");
    grpc::ClientContext ctx;
    return stub_->ReleaseArtifacts(&ctx, rr, out);
  };
  v1::Job j;
  // IN_DOUBT: the feedback is the evidence for the decision; resolve first.
  EXPECT_EQ(release("rel-1", &j).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_TRUE(fs::exists(hold_dirs_["executions"] + "/.holds/" + exec));
  v1::ResolveInDoubtRequest rr;
  rr.set_job_id(id);
  rr.set_request_id("op-h");
  rr.set_inked(false);
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub_->ResolveInDoubt(&ctx, rr, &j).ok());
  }
  ASSERT_EQ(j.state(), v1::JOB_STATE_FAILED);
  const std::string verdict = j.reason();
  EXPECT_FALSE(verdict.empty());
  for (const auto& [kind, name] : held) {
    EXPECT_TRUE(fs::exists(hold_dirs_[kind] + "/.holds/" + name)) << kind;  // still held
  }
  ASSERT_TRUE(release("rel-1", &j).ok());
  EXPECT_EQ(j.state(), v1::JOB_STATE_FAILED);
  for (const auto& [kind, name] : held) {
    EXPECT_FALSE(fs::exists(hold_dirs_[kind] + "/.holds/" + name)) << kind;
  }
  ASSERT_EQ(j.released_artifacts_size(), 5);
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(j.released_artifacts(i).kind(), held[i].first);
    EXPECT_EQ(j.released_artifacts(i).name(), held[i].second);
    EXPECT_EQ(j.released_artifacts(i).present(), i == 1 || i == 4) << i;  // plan, images
  }
  EXPECT_EQ(j.reason(), verdict);  // the job keeps why it FAILED; the release is an event
  // The release is an event without a state change; a replay adds none.
  v1::Job again;
  ASSERT_TRUE(release("rel-1", &again).ok());
  EXPECT_EQ(again.version(), j.version());
  grpc::ClientContext lctx;
  v1::ListJobEventsRequest lr;
  lr.set_job_id(id);
  v1::ListJobEventsResponse events;
  ASSERT_TRUE(stub_->ListJobEvents(&lctx, lr, &events).ok());
  const v1::JobEvent& last = events.events(events.events_size() - 1);
  EXPECT_EQ(last.from(), v1::JOB_STATE_FAILED);
  EXPECT_EQ(last.to(), v1::JOB_STATE_FAILED);
  EXPECT_TRUE(
      absl::StartsWith(last.reason(), "artifacts released (request rel-1) from ipv4:127.0.0.1:"))
      << last.reason();
  EXPECT_TRUE(absl::StrContains(last.reason(),
                                ": scrap bin, seen by QA [scans/scan-ball-h (already "
                                "removed), plans/plan-of-scan-ball-h, "))
      << last.reason();
  EXPECT_EQ(events.events(events.events_size() - 2).reason(), verdict);
  EXPECT_EQ(again.reason(), verdict);
  EXPECT_EQ(events.events(events.events_size() - 2).to(), v1::JOB_STATE_FAILED);
  EXPECT_EQ(events.events(events.events_size() - 2).from(), v1::JOB_STATE_IN_DOUBT);
  // A job that is still running, and a bad request, are refused.
  {
    v1::ReleaseArtifactsRequest bad;
    bad.set_job_id(id);
    grpc::ClientContext ctx;
    EXPECT_EQ(stub_->ReleaseArtifacts(&ctx, bad, &j).error_code(),
              grpc::StatusCode::INVALID_ARGUMENT);
  }
}

TEST_F(JobServiceTest, PeerHealthFollowsTheStageServices) {
  std::mutex mu;
  std::condition_variable cv;
  std::vector<std::pair<bool, std::string>> changes;
  auto ch = grpc::CreateChannel(peers_address_, grpc::InsecureChannelCredentials());
  job::PeerHealthWatcher w({{"scan", ch}, {"motion", ch}}, absl::Milliseconds(50),
                           [&](bool up, const std::string& down) {
                             std::lock_guard<std::mutex> l(mu);
                             changes.emplace_back(up, down);
                             cv.notify_all();
                           });
  w.Start();
  auto wait_for = [&](std::size_t n) {
    std::unique_lock<std::mutex> l(mu);
    return cv.wait_for(l, std::chrono::seconds(10), [&] { return changes.size() >= n; });
  };
  ASSERT_TRUE(wait_for(1));
  EXPECT_TRUE(changes[0].first);
  peers_server_->Shutdown();  // every stage service goes away
  ASSERT_TRUE(wait_for(2));
  EXPECT_FALSE(changes[1].first);
  EXPECT_EQ(changes[1].second, "scan");
  w.Stop();
}

TEST_F(JobServiceTest, SameRequestIdHundredTimesMakesOneJob) {
  std::string id;
  for (int i = 0; i < 100; ++i) {
    v1::CreateJobResponse c;
    ASSERT_TRUE(Create(Request("same"), &c).ok());
    EXPECT_EQ(c.created(), i == 0);
    if (i == 0) id = c.job().job_id();
    EXPECT_EQ(c.job().job_id(), id);
  }
  grpc::ClientContext ctx;
  v1::ListJobsRequest lr;
  v1::ListJobsResponse lj;
  ASSERT_TRUE(stub_->ListJobs(&ctx, lr, &lj).ok());
  EXPECT_EQ(lj.jobs_size(), 1);
  v1::CreateJobRequest other = Request("same");
  other.set_ball_id("another-ball");
  v1::CreateJobResponse c;
  EXPECT_EQ(Create(other, &c).error_code(), grpc::StatusCode::ALREADY_EXISTS);
}

TEST_F(JobServiceTest, BadRequestsNameTheField) {
  struct Case {
    const char* name;
    void (*mutate)(v1::CreateJobRequest&);
    const char* field;
  } cases[] = {
      {"no request id", [](v1::CreateJobRequest& r) { r.clear_request_id(); }, "request_id"},
      {"no ball id", [](v1::CreateJobRequest& r) { r.clear_ball_id(); }, "ball_id"},
      {"no units", [](v1::CreateJobRequest& r) { r.set_units(v1::UNITS_UNSPECIFIED); }, "units"},
      {"no scan", [](v1::CreateJobRequest& r) { r.clear_scan_path(); }, "scan_path"},
      {"unknown recipe", [](v1::CreateJobRequest& r) { r.set_recipe("size9"); }, "recipe"},
  };
  for (const Case& k : cases) {
    v1::CreateJobRequest r = Request("x");
    k.mutate(r);
    v1::CreateJobResponse c;
    const grpc::Status s = Create(r, &c);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << k.name;
    EXPECT_NE(s.error_message().find(k.field), std::string::npos)
        << k.name << ": " << s.error_message();
  }
  grpc::ClientContext ctx;
  v1::GetJobRequest g;
  g.set_job_id("J-000000000000");
  v1::Job j;
  EXPECT_EQ(stub_->GetJob(&ctx, g, &j).error_code(), grpc::StatusCode::NOT_FOUND);
  grpc::ClientContext wctx;
  v1::WatchJobRequest w;
  w.set_job_id("J-000000000000");
  auto reader = stub_->WatchJob(&wctx, w);
  v1::JobEvent e;
  EXPECT_FALSE(reader->Read(&e));
  EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST_F(JobServiceTest, OversizeMessageAndDeadline) {
  v1::CreateJobRequest r = Request("big");
  r.set_scan_path(std::string(3 << 20, 'x'));  // over the 2 MiB receive limit
  v1::CreateJobResponse c;
  EXPECT_EQ(Create(r, &c).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() - std::chrono::milliseconds(1));
  v1::ListJobsRequest lr;
  v1::ListJobsResponse lj;
  EXPECT_EQ(stub_->ListJobs(&ctx, lr, &lj).error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
}

TEST_F(JobServiceTest, ExecutingJobCannotBeCancelledOthersCan) {
  {
    std::lock_guard<std::mutex> l(script_.mu);
    script_.hold_execution = true;
  }
  CameraImages("ball-run");
  v1::CreateJobResponse c;
  ASSERT_TRUE(Create(Request("run"), &c).ok());
  Watch(c.job().job_id(), v1::JOB_STATE_EXECUTING);
  grpc::ClientContext ctx;
  v1::CancelJobRequest cr;
  cr.set_job_id(c.job().job_id());
  cr.set_request_id("cancel-1");
  v1::Job j;
  EXPECT_EQ(stub_->CancelJob(&ctx, cr, &j).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  // A second job waits behind the first (one robot): it can be cancelled, twice (idempotent).
  v1::CreateJobResponse c2;
  ASSERT_TRUE(Create(Request("queued"), &c2).ok());
  for (int i = 0; i < 2; ++i) {
    grpc::ClientContext ctx2;
    cr.set_job_id(c2.job().job_id());
    ASSERT_TRUE(stub_->CancelJob(&ctx2, cr, &j).ok());
    EXPECT_EQ(j.state(), v1::JOB_STATE_CANCELLED);
  }
  {
    std::lock_guard<std::mutex> l(script_.mu);
    script_.hold_execution = false;
    script_.cv.notify_all();
  }
  Watch(c.job().job_id(), v1::JOB_STATE_PASSED);
  runner_->WaitIdle();
  EXPECT_EQ(Get(c2.job().job_id()).state(), v1::JOB_STATE_CANCELLED);
  EXPECT_EQ(script_.executions, 1);  // the cancelled ball was never inked
}

TEST_F(JobServiceTest, BrokenExecutionIsInDoubtUntilAnOperatorResolvesIt) {
  {
    std::lock_guard<std::mutex> l(script_.mu);
    script_.break_execution = true;
  }
  CameraImages("ball-d");
  v1::CreateJobResponse c;
  ASSERT_TRUE(Create(Request("d"), &c).ok());
  Watch(c.job().job_id(), v1::JOB_STATE_IN_DOUBT);
  runner_->WaitIdle();
  EXPECT_EQ(script_.executions, 1);  // never retried
  v1::ResolveInDoubtRequest rr;
  rr.set_job_id(c.job().job_id());
  rr.set_request_id("op-7");
  rr.set_inked(true);
  v1::Job j;
  for (int i = 0; i < 2; ++i) {  // the replay returns the job, it does not fail
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub_->ResolveInDoubt(&ctx, rr, &j).ok()) << i;
  }
  Watch(c.job().job_id(), v1::JOB_STATE_PASSED);
  EXPECT_EQ(script_.executions, 1);
  // Resolving a job that is not in doubt (with a new request id) is refused.
  grpc::ClientContext ctx;
  rr.set_request_id("op-8");
  EXPECT_EQ(stub_->ResolveInDoubt(&ctx, rr, &j).error_code(),
            grpc::StatusCode::FAILED_PRECONDITION);
}

TEST_F(JobServiceTest, BadScanFailsTheJobWithTheReason) {
  v1::CreateJobRequest r = Request("b");
  r.set_scan_path("/scans/bad.ply");
  v1::CreateJobResponse c;
  ASSERT_TRUE(Create(r, &c).ok());
  Watch(c.job().job_id(), v1::JOB_STATE_FAILED);
  const v1::Job j = Get(c.job().job_id());
  EXPECT_EQ(j.state(), v1::JOB_STATE_FAILED);
  EXPECT_NE(j.reason().find("not a point cloud"), std::string::npos) << j.reason();
  EXPECT_EQ(script_.scans, 1);  // INVALID_ARGUMENT is not retried
}

TEST_F(JobServiceTest, IncompletePlanFailsTheJobAtPlanningAndNeverReachesMotion) {
  v1::CreateJobResponse c;
  ASSERT_TRUE(Create(Request("incomplete"), &c).ok());
  const std::vector<JobState> seen = Watch(c.job().job_id(), v1::JOB_STATE_FAILED);
  EXPECT_EQ(seen, (std::vector<JobState>{v1::JOB_STATE_REGISTERED, v1::JOB_STATE_SCANNED,
                                         v1::JOB_STATE_FAILED}));
  runner_->WaitIdle();
  const v1::Job j = Get(c.job().job_id());
  EXPECT_EQ(j.state(), v1::JOB_STATE_FAILED);
  EXPECT_NE(j.reason().find("FAILED_PRECONDITION"), std::string::npos) << j.reason();
  EXPECT_NE(j.reason().find("plan is incomplete"), std::string::npos) << j.reason();
  EXPECT_NE(j.reason().find("covers 81.0 %"), std::string::npos) << j.reason();
  std::lock_guard<std::mutex> l(script_.mu);
  EXPECT_EQ(script_.plans, 1);         // FAILED_PRECONDITION is not retried
  EXPECT_EQ(script_.trajectories, 0);  // motion is never called, not even for a trajectory
  EXPECT_EQ(script_.executions, 0);
  EXPECT_EQ(script_.inspections, 0);
}

TEST_F(JobServiceTest, PlanCoverageIsAJobMetric) {
  CameraImages("ball-cov");
  v1::CreateJobResponse c;
  ASSERT_TRUE(Create(Request("cov"), &c).ok());
  Watch(c.job().job_id(), v1::JOB_STATE_PASSED);
  EXPECT_DOUBLE_EQ(Get(c.job().job_id()).metrics().plan_coverage(), 0.997);
}

TEST_F(JobServiceTest, RecipesAreValidatedAndVersioned) {
  v1::CreateRecipeRequest cr;
  v1::Recipe out;
  {
    grpc::ClientContext ctx;
    cr.mutable_recipe()->set_name("size5");
    EXPECT_EQ(stub_->CreateRecipe(&ctx, cr, &out).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  }
  *cr.mutable_recipe() = v1::Recipe();
  cr.mutable_recipe()->set_name("youth-5");
  cr.mutable_recipe()->set_radius_min_mm(100);
  cr.mutable_recipe()->set_radius_max_mm(105);
  cr.mutable_recipe()->set_groove_width_mm(5);
  cr.mutable_recipe()->set_groove_depth_mm(1.2);
  cr.mutable_recipe()->set_pen_diameter_mm(2.5);
  cr.mutable_recipe()->set_ink_speed_mm_s(90);
  cr.mutable_recipe()->set_min_coverage(0.95);
  cr.mutable_recipe()->set_max_overflow(0.05);
  cr.mutable_recipe()->set_ink_speed_mm_s(0.000001);
  {
    grpc::ClientContext ctx;
    const grpc::Status s = stub_->CreateRecipe(&ctx, cr, &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(s.error_message().find("ink_speed_mm_s"), std::string::npos) << s.error_message();
  }
  cr.mutable_recipe()->set_ink_speed_mm_s(90);
  for (int i = 0; i < 2; ++i) {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub_->CreateRecipe(&ctx, cr, &out).ok());
    EXPECT_EQ(out.version(), 1);                              // a replay keeps the version
    EXPECT_DOUBLE_EQ(out.min_plan_coverage().value(), 0.99);  // unset: the default, not 0
  }
  for (double bad : {1.5, -0.1}) {
    grpc::ClientContext ctx;
    v1::CreateRecipeRequest b = cr;
    b.mutable_recipe()->mutable_min_plan_coverage()->set_value(bad);
    const grpc::Status s = stub_->CreateRecipe(&ctx, b, &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << bad;
    EXPECT_NE(s.error_message().find("min_plan_coverage"), std::string::npos) << s.error_message();
  }
  {
    grpc::ClientContext ctx;
    v1::CreateRecipeRequest strict = cr;
    strict.mutable_recipe()->set_name("youth-5-strict");
    strict.mutable_recipe()->mutable_min_plan_coverage()->set_value(0.995);
    ASSERT_TRUE(stub_->CreateRecipe(&ctx, strict, &out).ok());
    EXPECT_DOUBLE_EQ(out.min_plan_coverage().value(), 0.995);
    grpc::ClientContext get_ctx;
    v1::GetRecipeRequest g;
    g.set_name("youth-5-strict");
    v1::Recipe back;
    ASSERT_TRUE(stub_->GetRecipe(&get_ctx, g, &back).ok());
    EXPECT_DOUBLE_EQ(back.min_plan_coverage().value(), 0.995);  // kept by the store
    grpc::ClientContext builtin_ctx;
    g.set_name("size7");
    ASSERT_TRUE(stub_->GetRecipe(&builtin_ctx, g, &back).ok());
    EXPECT_DOUBLE_EQ(back.min_plan_coverage().value(), 0.99);
  }
  {
    grpc::ClientContext ctx;
    cr.mutable_recipe()->set_min_coverage(1.5);
    const grpc::Status s = stub_->CreateRecipe(&ctx, cr, &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(s.error_message().find("min_coverage"), std::string::npos) << s.error_message();
  }
  grpc::ClientContext ctx;
  v1::ListRecipesResponse all;
  ASSERT_TRUE(stub_->ListRecipes(&ctx, v1::ListRecipesRequest(), &all).ok());
  EXPECT_EQ(all.recipes_size(), 5);  // 3 built in + youth-5 + youth-5-strict
  // Its 100–105 mm radius and 5 mm groove match no built-in, which the scan and inspection
  // services need: a job naming it is refused with the reason, not scanned with other geometry.
  v1::CreateJobRequest r = Request("y");
  r.set_recipe("youth-5");
  v1::CreateJobResponse c;
  const grpc::Status s = Create(r, &c);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_NE(s.error_message().find("built-in base"), std::string::npos) << s.error_message();
}

TEST_F(JobServiceTest, AJobUsesAStoredRecipeAndEveryValueReachesItsStage) {
  v1::CreateRecipeRequest cr;
  // size7's geometry (its base), slower ink, a stricter plan self-check and inspection.
  v1::Recipe* rec = cr.mutable_recipe();
  rec->set_name("size7-slow");
  rec->set_radius_min_mm(749.0 / (2 * M_PI) + 0.5);
  rec->set_radius_max_mm(780.0 / (2 * M_PI));
  rec->set_groove_width_mm(6.0);
  rec->set_groove_depth_mm(1.5);
  rec->set_pen_diameter_mm(3.0);
  rec->set_ink_speed_mm_s(40);
  rec->set_min_coverage(0.995);
  rec->set_max_overflow(0.05);
  rec->mutable_min_plan_coverage()->set_value(0.995);
  v1::Recipe out;
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub_->CreateRecipe(&ctx, cr, &out).ok());
  }
  // The stand-in scan fits 110.2 mm: outside size7-slow's range, so first a ball that fits.
  CameraImages("ball-slow");
  v1::CreateJobRequest r = Request("slow");
  r.set_recipe("size7-slow");
  v1::CreateJobResponse c;
  ASSERT_TRUE(Create(r, &c).ok());
  Watch(c.job().job_id(), v1::JOB_STATE_FAILED);
  v1::Job j = Get(c.job().job_id());
  EXPECT_EQ(j.state(), v1::JOB_STATE_FAILED);
  EXPECT_NE(j.reason().find("outside recipe 'size7-slow'"), std::string::npos) << j.reason();

  // A recipe whose range holds the fitted ball: the whole job runs on it.
  rec->set_name("size5-slow");
  rec->set_radius_min_mm(109.5);
  rec->set_radius_max_mm(111.0);
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub_->CreateRecipe(&ctx, cr, &out).ok());
  }
  r.set_request_id("req-slow-5");
  r.set_recipe("size5-slow");
  ASSERT_TRUE(Create(r, &c).ok());
  Watch(c.job().job_id(), v1::JOB_STATE_REJECTED);
  j = Get(c.job().job_id());
  {
    std::lock_guard<std::mutex> l(script_.mu);
    EXPECT_EQ(script_.scan_recipe, "size5");  // the built-in base, by name
    ASSERT_TRUE(script_.plan_request.has_recipe_values());
    EXPECT_EQ(script_.plan_request.recipe_values().name(), "size5-slow");
    EXPECT_DOUBLE_EQ(script_.plan_request.recipe_values().min_plan_coverage().value(), 0.995);
    EXPECT_DOUBLE_EQ(script_.plan_request.recipe_values().groove_width_mm(), 6.0);
    EXPECT_DOUBLE_EQ(script_.ink_speed_mm_s, 40);  // the recipe's ink speed, sent to motion
    EXPECT_EQ(script_.inspect_recipe, "size5");
  }
  // Coverage 0.99 passes the base's 0.95 but not the recipe's own 0.995.
  EXPECT_EQ(j.state(), v1::JOB_STATE_REJECTED) << j.reason();
}

TEST_F(JobServiceTest, IdsThatArePathsAreRefusedAtEveryCallWithABoundedMessage) {
  const std::string huge(10000, 'x');
  auto bounded = [&](const grpc::Status& s, const char* field, const std::string& what) {
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << what;
    EXPECT_NE(s.error_message().find(field), std::string::npos)
        << what << ": " << s.error_message();
    EXPECT_LT(s.error_message().size(), 400u) << what;
  };
  for (const std::string& bad : {std::string("../../etc"), std::string("/tmp/abs"),
                                 std::string("a/b"), std::string(".."), huge}) {
    v1::CreateJobRequest r = Request("ids");
    r.set_ball_id(bad);
    v1::CreateJobResponse c;
    bounded(Create(r, &c), "ball_id", "CreateJob ball_id " + bad.substr(0, 20));
    r = Request("ids");
    r.set_recipe(bad);
    bounded(Create(r, &c), "recipe", "CreateJob recipe " + bad.substr(0, 20));
    {
      grpc::ClientContext ctx;
      v1::GetJobRequest g;
      g.set_job_id(bad);
      v1::Job j;
      bounded(stub_->GetJob(&ctx, g, &j), "job_id", "GetJob");
    }
    {
      grpc::ClientContext ctx;
      v1::CancelJobRequest cr;
      cr.set_job_id(bad);
      cr.set_request_id("cancel-ids");
      v1::Job j;
      bounded(stub_->CancelJob(&ctx, cr, &j), "job_id", "CancelJob");
    }
    {
      grpc::ClientContext ctx;
      v1::ResolveInDoubtRequest rr;
      rr.set_job_id(bad);
      rr.set_request_id("op-ids");
      v1::Job j;
      bounded(stub_->ResolveInDoubt(&ctx, rr, &j), "job_id", "ResolveInDoubt");
    }
    {
      grpc::ClientContext ctx;
      v1::WatchJobRequest w;
      w.set_job_id(bad);
      auto reader = stub_->WatchJob(&ctx, w);
      v1::JobEvent e;
      EXPECT_FALSE(reader->Read(&e));
      bounded(reader->Finish(), "job_id", "WatchJob");
    }
    {
      grpc::ClientContext ctx;
      v1::ListJobsRequest lr;
      lr.set_ball_id(bad);
      v1::ListJobsResponse lj;
      bounded(stub_->ListJobs(&ctx, lr, &lj), "ball_id", "ListJobs");
    }
    {
      grpc::ClientContext ctx;
      v1::CreateRecipeRequest cr;
      *cr.mutable_recipe() = v1::Recipe();
      cr.mutable_recipe()->set_name(bad);
      v1::Recipe out;
      bounded(stub_->CreateRecipe(&ctx, cr, &out), "name", "CreateRecipe");
    }
    {
      grpc::ClientContext ctx;
      v1::GetRecipeRequest g;
      g.set_name(bad);
      v1::Recipe out;
      bounded(stub_->GetRecipe(&ctx, g, &out), "name", "GetRecipe");
    }
  }
  // Request ids are opaque but bounded too.
  v1::CreateJobRequest r = Request("ids");
  r.set_request_id(huge);
  v1::CreateJobResponse c;
  bounded(Create(r, &c), "request_id", "CreateJob request_id");
  grpc::ClientContext ctx;
  v1::ListJobsResponse lj;
  ASSERT_TRUE(stub_->ListJobs(&ctx, v1::ListJobsRequest(), &lj).ok());
  EXPECT_EQ(lj.jobs_size(), 0);  // nothing was made
  EXPECT_EQ(script_.scans, 0);
}

TEST_F(JobServiceTest, CameraPathsAndTheOverlayStayInTheCameraDirectory) {
  // A job row older than the id rule could carry any ball id: the camera checks it itself.
  job::DirectoryCamera cam((dir_ / "camera").string(), absl::Milliseconds(1));
  std::atomic<bool> cancelled{false};
  for (const char* bad : {"../outside", "/tmp", "..", "a/../../b"}) {
    job::Job j;
    j.id = "J-000000000001";
    j.ball_id = bad;
    absl::StatusOr<job::ImagePair> p = cam.Capture(j, "{}", cancelled);
    EXPECT_EQ(p.status().code(), absl::StatusCode::kInvalidArgument) << bad;
  }
  CameraImages("ball-cam");
  v1::CreateJobResponse c;
  ASSERT_TRUE(Create(Request("cam"), &c).ok());
  Watch(c.job().job_id(), v1::JOB_STATE_PASSED);
  std::lock_guard<std::mutex> l(script_.mu);
  EXPECT_EQ(script_.overlay_path,
            (dir_ / "camera" / "ball-cam" / "after.png.overlay.png").string());
}

TEST_F(JobServiceTest, ScanPathsOutsideTheScanRootAreRefusedAndNeverSent) {
  for (const char* bad :
       {"/etc/passwd", "/etc/shadow", "../etc/passwd", "/scans/../etc/passwd", "/scansX/a.ply"}) {
    v1::CreateJobRequest r = Request("leak");
    r.set_scan_path(bad);
    v1::CreateJobResponse c;
    const grpc::Status s = Create(r, &c);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << bad;
    EXPECT_NE(s.error_message().find("scan_path"), std::string::npos) << s.error_message();
    EXPECT_EQ(s.error_message().find("root:"), std::string::npos) << s.error_message();
  }
  EXPECT_EQ(script_.scans, 0);  // the scan service never saw them
  // Relative paths are taken beneath the root; the job keeps (and sends) ROOT/REL.
  CameraImages("ball-rel");
  v1::CreateJobRequest r = Request("rel");
  r.set_scan_path("lot-7/rel.ply");
  v1::CreateJobResponse c;
  ASSERT_TRUE(Create(r, &c).ok());
  EXPECT_EQ(c.job().scan_path(), "/scans/lot-7/rel.ply");
  Watch(c.job().job_id(), v1::JOB_STATE_PASSED);
  std::lock_guard<std::mutex> l(script_.mu);
  EXPECT_EQ(script_.scan_file, "/scans/lot-7/rel.ply");
}

TEST_F(JobServiceTest, ClientTextInAReasonIsCappedAt200Characters) {
  {
    std::lock_guard<std::mutex> l(script_.mu);
    script_.hold_execution = true;
  }
  CameraImages("ball-hold");
  v1::CreateJobResponse first, queued;
  ASSERT_TRUE(Create(Request("hold"), &first).ok());
  Watch(first.job().job_id(), v1::JOB_STATE_EXECUTING);
  ASSERT_TRUE(Create(Request("queued"), &queued).ok());
  grpc::ClientContext ctx;
  v1::CancelJobRequest cr;
  cr.set_job_id(queued.job().job_id());
  cr.set_request_id("cancel-long");
  cr.set_reason(std::string(10000, 'r'));
  v1::Job j;
  ASSERT_TRUE(stub_->CancelJob(&ctx, cr, &j).ok());
  EXPECT_EQ(j.state(), v1::JOB_STATE_CANCELLED);
  EXPECT_LT(j.reason().size(), 300u);
  EXPECT_NE(j.reason().find(std::string(200, 'r')), std::string::npos);
  EXPECT_EQ(j.reason().find(std::string(201, 'r')), std::string::npos);
}

TEST_F(JobServiceTest, CancellingOneWatchDoesNotMakeTheOtherWatchesSpin) {
  // Long polls: a watch that waits properly wakes only on a change (there is none here).
  StopJobService();
  watch_poll_ = absl::Seconds(30);
  StartJobService();
  {
    std::lock_guard<std::mutex> l(script_.mu);
    script_.hold_execution = true;  // the job rests in EXECUTING: no more events
  }
  CameraImages("ball-w");
  v1::CreateJobResponse c;
  ASSERT_TRUE(Create(Request("w"), &c).ok());
  Watch(c.job().job_id(), v1::JOB_STATE_EXECUTING);
  // Two watchers of the resting job.
  auto open = [&](grpc::ClientContext* ctx) {
    v1::WatchJobRequest w;
    w.set_job_id(c.job().job_id());
    auto reader = stub_->WatchJob(ctx, w);
    v1::JobEvent e;
    while (reader->Read(&e) && e.to() != v1::JOB_STATE_EXECUTING) {
    }
    return reader;
  };
  grpc::ClientContext a_ctx, b_ctx;
  auto a = open(&a_ctx);
  auto b = open(&b_ctx);
  // Both are in their wait once the store's wait count stops moving; then cancel A.
  for (int i = 0; i < 200 && service_->active_watchers() != 2; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(service_->active_watchers(), 2);
  a_ctx.TryCancel();
  a->Finish();
  for (int i = 0; i < 500 && service_->active_watchers() != 1; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(service_->active_watchers(), 1);
  const std::uint64_t before = store_->waits_returned();
  std::this_thread::sleep_for(std::chrono::seconds(1));
  // B waits for a change (none comes within its 30 s poll): it may return once from the wait
  // it was in, never thousands of times.
  EXPECT_LE(store_->waits_returned() - before, 2u);
  b_ctx.TryCancel();
  b->Finish();
}

TEST_F(JobServiceTest, StoppingDuringAnExecutionCancelsItAndLeavesTheJobInDoubtWithTheReason) {
  {
    std::lock_guard<std::mutex> l(script_.mu);
    script_.hold_execution = true;  // the robot is inking: the call stays open
  }
  CameraImages("ball-stop");
  v1::CreateJobResponse c;
  ASSERT_TRUE(Create(Request("stop"), &c).ok());
  Watch(c.job().job_id(), v1::JOB_STATE_EXECUTING);
  for (int i = 0; i < 3000; ++i) {  // the motion service has the call
    {
      std::lock_guard<std::mutex> l(script_.mu);
      if (script_.executions == 1) break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  std::future<void> stopped = std::async(std::launch::async, [&] { runner_->Stop(); });
  const bool in_time = stopped.wait_for(std::chrono::seconds(30)) == std::future_status::ready;
  if (!in_time) {
    std::lock_guard<std::mutex> l(script_.mu);
    script_.hold_execution = false;  // let the old behaviour finish so the test can end
    script_.cv.notify_all();
  }
  stopped.wait();
  ASSERT_TRUE(in_time) << "JobRunner::Stop waited for the execution in flight";
  const v1::Job j = Get(c.job().job_id());
  EXPECT_EQ(j.state(), v1::JOB_STATE_IN_DOUBT) << j.reason();
  EXPECT_NE(j.reason().find("stopping"), std::string::npos) << j.reason();
  EXPECT_NE(j.reason().find("operator"), std::string::npos) << j.reason();
  EXPECT_EQ(script_.executions, 1);
}

TEST_F(JobServiceTest, RestartTurnsAnExecutingJobInDoubtAndFinishesTheRest) {
  // What a killed job service leaves behind: one ball EXECUTING, one PLANNED.
  StopJobService();
  std::string executing_id, planned_id;
  {
    auto raw = job::OpenSqliteJobStore((dir_ / "jobs.db").string(), {});
    ASSERT_TRUE(raw.ok());
    auto walk = [&](const std::string& n, job::JobState until) {
      job::NewJob nj;
      nj.request_id = "req-" + n;
      nj.ball_id = "ball-" + n;
      nj.recipe = "size7";
      nj.scan_path = "/scans/" + n + ".ply";
      nj.units = "mm";
      job::Job j = (*raw)->CreateJob(nj)->job;
      while (j.state != until) {
        job::TransitionRequest t;
        t.job_id = j.id;
        t.expected_version = j.version;
        t.from = j.state;
        t.to = *job::NextStageState(j.state);
        if (t.to == job::JobState::kPlanned) {
          // What the plan stage stores, so the restarted service can execute it.
          t.artifacts.push_back({"trajectory", R"({"trajectory_id":"traj-x","cycle_time_s":0.5})"});
        }
        j = *(*raw)->Transition(t);
      }
      return j.id;
    };
    executing_id = walk("crashed", job::JobState::kExecuting);
    planned_id = walk("waiting", job::JobState::kPlanned);
  }
  CameraImages("ball-waiting");
  StartJobService();
  Watch(planned_id, v1::JOB_STATE_PASSED);
  EXPECT_EQ(Get(executing_id).state(), v1::JOB_STATE_IN_DOUBT);
  EXPECT_NE(Get(executing_id).reason().find("operator"), std::string::npos);
  ASSERT_EQ(motion_->ops.size(), 1u);  // only the waiting ball was executed
  EXPECT_EQ(motion_->ops[0].rfind(planned_id, 0), 0u) << motion_->ops[0];
}

// ---- an execution and a motion service that is restarting ---------------------------------------

// A job that has its trajectory, in a store of its own (the fixture's runner never sees it), and
// a stage runner whose motion service is at `motion_address`.
struct DirectExecution {
  std::unique_ptr<job::JobStore> store;
  job::Job job;
  std::unique_ptr<job::DirectoryCamera> camera;
  std::unique_ptr<job::GrpcStageRunner> runner;
};
DirectExecution MakeDirectExecution(const fs::path& dir, const std::string& motion_address,
                                    absl::Duration connect_wait) {
  DirectExecution d;
  auto store = job::OpenSqliteJobStore((dir / "direct.db").string(), {});
  EXPECT_TRUE(store.ok()) << store.status();
  if (!store.ok()) return d;
  d.store = *std::move(store);
  job::NewJob nj;
  nj.request_id = "direct";
  nj.ball_id = "ball-direct";
  d.job = d.store->CreateJob(nj)->job;
  job::TransitionRequest note;
  note.job_id = d.job.id;
  note.expected_version = d.job.version;
  note.from = note.to = d.job.state;
  note.note = true;
  note.reason = "trajectory";
  note.artifacts = {{"trajectory", R"({"trajectory_id":"T-1","cycle_time_s":0.5})"}};
  auto noted = d.store->Transition(note);
  EXPECT_TRUE(noted.ok()) << noted.status();
  if (noted.ok()) d.job = *noted;
  d.camera =
      std::make_unique<job::DirectoryCamera>((dir / "camera").string(), absl::Milliseconds(200));
  auto ch = grpc::CreateChannel(motion_address, grpc::InsecureChannelCredentials());
  job::StageDeadlines deadlines;
  deadlines.motion_connect_wait = connect_wait;
  d.runner = std::make_unique<job::GrpcStageRunner>(*d.store, job::StagePeers{ch, ch, ch, ch},
                                                    deadlines, *d.camera);
  return d;
}

// A loopback port that a server with `service` listened on and has left (a service that went
// away: connections to it are refused); 0 when no server started.
int PortOfAGoneService(grpc::Service& service) {
  int port = 0;
  grpc::ServerBuilder b;
  b.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
  b.RegisterService(&service);
  std::unique_ptr<grpc::Server> server = b.BuildAndStart();
  if (server == nullptr) return 0;
  server->Shutdown();
  return port;
}

// The soak's case: the motion service killed and started again on its address. The execution
// that reaches it meanwhile waits for the connection, is sent once, and runs.
TEST_F(JobServiceTest, AnExecutionWaitsForARestartedMotionServiceAndIsSentOnce) {
  FakeMotion motion(script_);
  const int port = PortOfAGoneService(motion);
  ASSERT_GT(port, 0);
  const std::string address = "127.0.0.1:" + std::to_string(port);
  DirectExecution d = MakeDirectExecution(dir_, address, absl::Seconds(30));
  ASSERT_NE(d.runner, nullptr);
  std::unique_ptr<grpc::Server> second;
  std::thread restart([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(500));  // connections refused meanwhile
    grpc::ServerBuilder b;
    b.AddListeningPort(address, grpc::InsecureServerCredentials());
    b.RegisterService(&motion);
    second = b.BuildAndStart();
  });
  absl::StatusOr<job::StepResult> r = d.runner->Run(job::Stage::kExecute, d.job, "op-restart");
  restart.join();
  ASSERT_NE(second, nullptr);
  EXPECT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(motion.ops, std::vector<std::string>{"op-restart"});
  second->Shutdown();
}

// A motion service that does not come back: the execution fails before anything is sent, as a
// refusal (FAILED_PRECONDITION: the orchestrator makes the job FAILED, not IN_DOUBT).
TEST_F(JobServiceTest, AnExecutionForAMotionServiceThatStaysDownIsRefusedUnsent) {
  FakeMotion gone(script_);
  const int port = PortOfAGoneService(gone);
  ASSERT_GT(port, 0);
  DirectExecution d =
      MakeDirectExecution(dir_, "127.0.0.1:" + std::to_string(port), absl::Milliseconds(300));
  ASSERT_NE(d.runner, nullptr);
  absl::StatusOr<job::StepResult> r = d.runner->Run(job::Stage::kExecute, d.job, "op-down");
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition) << r.status();
  EXPECT_TRUE(absl::StrContains(r.status().message(), "nothing was sent")) << r.status();
  EXPECT_TRUE(absl::StrContains(r.status().message(), "not reachable for 300ms")) << r.status();
}

// Every state change of a job is one log line in words, the ball first; FAILED is a warning; a
// refused change logs nothing.
TEST(LoggingJobStoreTest, EachChangeIsOneLineBallFirst) {
  const fs::path dir = fs::temp_directory_path() / ("inkcell_joblog_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  auto sqlite = job::OpenSqliteJobStore((dir / "jobs.db").string(), {});
  ASSERT_TRUE(sqlite.ok()) << sqlite.status();
  job::LoggingJobStore store(*std::move(sqlite));
  rpc::SetLogService("inkcell-jobd");
  std::vector<std::string> lines;
  std::mutex mu;
  rpc::SetLogSink([&](absl::string_view l) {
    std::lock_guard<std::mutex> lock(mu);
    lines.emplace_back(l);
  });
  job::NewJob nj;
  nj.request_id = "r-1";
  nj.ball_id = "B-7";
  const job::Job j = store.CreateJob(nj)->job;
  job::TransitionRequest t;
  t.job_id = j.id;
  t.expected_version = j.version;
  t.from = job::JobState::kRegistered;
  t.to = job::JobState::kScanned;
  t.reason = "sphere r = 110.2 mm";
  ASSERT_TRUE(store.Transition(t).ok());
  EXPECT_FALSE(store.Transition(t).ok());  // the version moved on: refused, not logged
  t.expected_version = j.version + 1;
  t.from = job::JobState::kScanned;
  t.to = job::JobState::kFailed;
  t.reason = "planning: 2 % of the groove not covered";
  ASSERT_TRUE(store.Transition(t).ok());
  // A ball caught EXECUTING by a restart is IN_DOUBT and said to be waiting.
  nj.request_id = "r-2";
  nj.ball_id = "B-8";
  job::Job k = store.CreateJob(nj)->job;
  for (auto [from, to] : {std::pair{job::JobState::kRegistered, job::JobState::kScanned},
                          std::pair{job::JobState::kScanned, job::JobState::kPlanned},
                          std::pair{job::JobState::kPlanned, job::JobState::kExecuting}}) {
    job::TransitionRequest e;
    e.job_id = k.id;
    e.expected_version = k.version;
    e.from = from;
    e.to = to;
    e.reason = "simulated history";
    auto moved = store.Transition(e);
    ASSERT_TRUE(moved.ok()) << moved.status();
    k = *moved;
  }
  ASSERT_TRUE(store.RecoverOnStart().ok());
  rpc::SetLogSink(nullptr);
  ASSERT_EQ(lines.size(), 6u);
  EXPECT_TRUE(absl::StrContains(lines[5], absl::StrCat(" warning ball B-8, job ", k.id,
                                                       ": IN_DOUBT, waiting for an operator: ")))
      << lines[5];
  auto after_time = [](const std::string& l) { return l.substr(l.find(' ') + 1); };
  EXPECT_EQ(after_time(lines[0]),
            absl::StrCat("info  ball B-7, job ", j.id,
                         ": REGISTERED → SCANNED: sphere r = 110.2 mm [inkcell-jobd]\n"));
  EXPECT_EQ(
      after_time(lines[1]),
      absl::StrCat("warning ball B-7, job ", j.id,
                   ": SCANNED → FAILED: planning: 2 % of the groove not covered [inkcell-jobd]\n"));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace inkcell
