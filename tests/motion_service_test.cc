// The motion service over real gRPC on loopback (port 0), with the slave simulator in-process:
// a plan → trajectory, executions streamed to the end, the operation-id rule (never twice),
// one execution at a time, Stop and a dropped client stopping the motion, and the error codes.
#include "services/motion/server/motion_service.h"

#include <malloc.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <thread>

#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "common/raster.h"
#include "common/rpc/client.h"
#include "common/rpc/server.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "inkcell/v1/motion.grpc.pb.h"
#include "services/motion/core/cell.h"
#include "services/motion/core/motion_planner.h"
#include "services/motion/core/trajectory.h"
#include "services/planning/core/planner.h"
#include "services/scan/core/scan_stage.h"
#include "sim/ecat/bump_trajectory.h"
#include "sim/ecat/execution_simulator.h"
#include "sim/scan/scan_simulator.h"
#include "tests/arc_plan.h"

namespace inkcell {
namespace {

namespace fs = std::filesystem;

void WriteArcPlan(const fs::path& plan_json) { ASSERT_TRUE(testing::WriteArcPlan(plan_json).ok()); }

class MotionServiceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("inkcell_motionsvc_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "data" / "trajectories" / "T-short");
    fs::create_directories(dir_ / "data" / "trajectories" / "T-long");
    ASSERT_TRUE(motion::WriteTrajectoryCsv((dir_ / "data/trajectories/T-short/traj.csv").string(),
                                           ecat_sim::BumpTrajectory(0.6))
                    .ok());
    ASSERT_TRUE(motion::WriteTrajectoryCsv((dir_ / "data/trajectories/T-long/traj.csv").string(),
                                           ecat_sim::BumpTrajectory(8.0))
                    .ok());
    StartServer({});
  }
  // (Re)starts the server with the fixture's data and `tweak` applied to the service options.
  void StartServer(std::function<void(motion_server::MotionServiceOptions&)> tweak) {
    server_.reset();
    rpc::ServerOptions o;
    o.listen = "127.0.0.1:0";
    auto server = rpc::Server::Create(o, "inkcell-motiond-test");
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = *std::move(server);
    motion_server::MotionServiceOptions mo;
    mo.data_dir = (dir_ / "data").string();
    mo.plan_data = (dir_ / "plans").string();
    mo.progress_period_s = 0.05;
    mo.bus.spec = "sim";
    mo.bus.simulator = &ecat_sim::ExecutionSimulator();
    if (tweak) tweak(mo);
    auto svc = motion_server::MakeMotionService(mo, &server_->pool());
    ASSERT_TRUE(svc.ok()) << svc.status();
    server_->AddService(*std::move(svc), motion_server::kMotionServiceName,
                        motion_server::MotionServiceRoles());
    ASSERT_TRUE(server_->Start().ok());
    channel_ = grpc::CreateChannel(server_->address(), grpc::InsecureChannelCredentials());
    stub_ = v1::MotionService::NewStub(channel_);
  }
  void TearDown() override {
    server_.reset();
    fs::remove_all(dir_);
  }

  struct Run {
    grpc::Status status;
    std::vector<v1::ExecuteProgress> messages;
  };
  Run Execute(const std::string& traj, const std::string& op, bool dry = false,
              std::function<void(int)> on_message = nullptr, grpc::ClientContext* ctx = nullptr) {
    grpc::ClientContext own;
    grpc::ClientContext& c = ctx != nullptr ? *ctx : own;
    c.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    v1::ExecuteRequest req;
    req.set_trajectory_id(traj);
    req.set_operation_id(op);
    req.set_dry_run(dry);
    req.set_move_to_start(true);
    auto reader = stub_->Execute(&c, req);
    Run r;
    v1::ExecuteProgress p;
    while (reader->Read(&p)) {
      r.messages.push_back(p);
      if (on_message) on_message(static_cast<int>(r.messages.size()));
    }
    r.status = reader->Finish();
    return r;
  }

  fs::path dir_;
  std::unique_ptr<rpc::Server> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::MotionService::Stub> stub_;
};

TEST_F(MotionServiceTest, PlansATrajectoryFromAPlanIdempotently) {
  // A plan as the planning service stores it: simulate a ball on the holder, scan, plan.
  sim::ScanSimOptions so;
  so.seed = 3;
  so.points = 150'000;
  so.random_pose = false;
  so.random_rotation = true;
  so.clamp_axis_S = sim::kCellClampAxisS;  // as the default cell's gripper holds it
  auto scan = sim::SimulateScan(so);
  ASSERT_TRUE(scan.ok()) << scan.status();
  auto sr = scan::RunScanStage(scan->cloud, scan::ScanOptions::ForRecipe(*LoadRecipe("size5")));
  ASSERT_TRUE(sr.ok()) << sr.status();
  auto plan = planning::PlanInkPath(sr->groove_B, sr->sphere.radius_mm,
                                    planning::PlannerOptions::ForRecipe(*LoadRecipe("size5")));
  ASSERT_TRUE(plan.ok()) << plan.status();
  // The motion service refuses an incomplete plan (see RefusesAnIncompletePlan).
  ASSERT_TRUE(plan->complete) << planning::IncompletePlanReason(*plan, 0.99, sr->T_S_B);
  fs::create_directories(dir_ / "plans/plans/P-1");
  ASSERT_TRUE(WriteFileAtomic((dir_ / "plans/plans/P-1/plan.json").string(),
                              testing::PlanJson(*sr, *plan).dump())
                  .ok());
  v1::PlanTrajectoryRequest req;
  req.set_plan_id("P-1");
  v1::PlanTrajectoryResponse a, b;
  {
    grpc::ClientContext ctx;
    const grpc::Status s = stub_->PlanTrajectory(&ctx, req, &a);
    ASSERT_TRUE(s.ok()) << s.error_message();
  }
  EXPECT_GT(a.cycle_time_s(), 5);
  EXPECT_EQ(a.cycle_s(), 0.001);
  // The time law samples [0, T] every cycle and holds the last pose: ceil(T / cycle) + 1 samples.
  EXPECT_EQ(a.samples(), static_cast<std::uint64_t>(std::ceil(a.cycle_time_s() * 1000 - 1e-9)) + 1)
      << a.cycle_time_s();
  auto traj = motion::ReadTrajectoryCsv(a.trajectory_csv_path(), {});
  ASSERT_TRUE(traj.ok()) << traj.status();
  EXPECT_EQ(traj->samples.size(), a.samples());
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub_->PlanTrajectory(&ctx, req, &b).ok());
  }
  EXPECT_EQ(a.trajectory_id(), b.trajectory_id());
  EXPECT_DOUBLE_EQ(a.cycle_time_s(), b.cycle_time_s());
  // The park moves inside it, the same when answered from the store (its report.json).
  EXPECT_GT(a.park_in_s(), 0);
  EXPECT_GT(a.park_out_s(), 0);
  EXPECT_LT(a.park_in_s() + a.park_out_s(), a.cycle_time_s());
  EXPECT_DOUBLE_EQ(a.park_in_s(), b.park_in_s());
  EXPECT_DOUBLE_EQ(a.park_out_s(), b.park_out_s());
  // Its picture, drawn from the stored trajectory: a PNG of the plot's size with something on it.
  {
    grpc::ClientContext ctx;
    v1::GetTrajectoryPlotRequest preq;
    preq.set_trajectory_id(a.trajectory_id());
    v1::TrajectoryPlot plot;
    const grpc::Status s = stub_->GetTrajectoryPlot(&ctx, preq, &plot);
    ASSERT_TRUE(s.ok()) << s.error_message();
    EXPECT_TRUE(plot.png().starts_with("\x89PNG\r\n\x1a\n"));
    EXPECT_GT(plot.png().size(), 20'000u);  // curves, labels, limits: not a blank canvas
    EXPECT_LE(plot.png().size(), motion_server::kMaxTrajectoryPlotBytes);
    absl::StatusOr<Image> image = DecodePng(plot.png());
    ASSERT_TRUE(image.ok()) << image.status();
    EXPECT_EQ(image->width, 1600);
    EXPECT_EQ(image->height, 1000);
  }
  // An unknown trajectory and ids that are not ids (a path, empty).
  for (const auto& [id, code] : std::vector<std::pair<std::string, grpc::StatusCode>>{
           {"T-0000000000000000", grpc::StatusCode::NOT_FOUND},
           {"../trajectories/" + a.trajectory_id(), grpc::StatusCode::INVALID_ARGUMENT},
           {"", grpc::StatusCode::INVALID_ARGUMENT}}) {
    grpc::ClientContext ctx;
    v1::GetTrajectoryPlotRequest preq;
    preq.set_trajectory_id(id);
    v1::TrajectoryPlot plot;
    const grpc::Status s = stub_->GetTrajectoryPlot(&ctx, preq, &plot);
    EXPECT_EQ(s.error_code(), code) << id << ": " << s.error_message();
    EXPECT_NE(s.error_message().find("trajectory"), std::string::npos) << s.error_message();
    EXPECT_TRUE(plot.png().empty());
  }
  // Unknown and malformed plan ids.
  for (const char* id : {"P-404", "../etc"}) {
    grpc::ClientContext ctx;
    req.set_plan_id(id);
    v1::PlanTrajectoryResponse r;
    const grpc::Status s = stub_->PlanTrajectory(&ctx, req, &r);
    EXPECT_TRUE(s.error_code() == grpc::StatusCode::NOT_FOUND ||
                s.error_code() == grpc::StatusCode::INVALID_ARGUMENT)
        << id << ": " << s.error_message();
    EXPECT_NE(s.error_message().find("plan_id"), std::string::npos) << s.error_message();
  }
}

// Every method of the service has its roles (a method missing from the table is refused for
// everybody): the stage's callers, operator and admin, never MES or the plant's readers.
TEST(MotionServiceRolesTest, EveryMethodIsForOperatorAndAdminOnly) {
  const google::protobuf::ServiceDescriptor* service =
      v1::PlanTrajectoryRequest::descriptor()->file()->FindServiceByName("MotionService");
  ASSERT_NE(service, nullptr);
  const rpc::MethodRoles roles = motion_server::MotionServiceRoles();
  EXPECT_EQ(roles.size(), static_cast<std::size_t>(service->method_count()));
  for (int i = 0; i < service->method_count(); ++i) {
    const std::string name =
        absl::StrCat("/", service->full_name(), "/", service->method(i)->name());
    auto it = roles.find(name);
    ASSERT_NE(it, roles.end()) << name;
    EXPECT_EQ(it->second, (std::vector<rpc::Role>{rpc::Role::kOperator, rpc::Role::kAdmin}))
        << name;
  }
}

// Plans come from the PlanSource the service is given, not from a directory it knows.
class OnePlanSource final : public motion_server::PlanSource {
 public:
  explicit OnePlanSource(fs::path plan_json) : path_(std::move(plan_json)) {}
  absl::StatusOr<planning::PlanArtifact> Load(absl::string_view plan_id) const override {
    if (plan_id != "P-given") return absl::NotFoundError("plan_id: not in the given source");
    return planning::ReadPlanArtifact(path_.string());
  }

 private:
  const fs::path path_;
};

TEST_F(MotionServiceTest, PlansComeFromThePlanSourceItIsGiven) {
  const fs::path elsewhere = dir_ / "elsewhere" / "plan.json";
  fs::create_directories(elsewhere.parent_path());
  WriteArcPlan(elsewhere);
  StartServer([&](motion_server::MotionServiceOptions& mo) {
    mo.plans = std::make_shared<const OnePlanSource>(elsewhere);
  });
  grpc::ClientContext ctx;
  v1::PlanTrajectoryRequest req;
  req.set_plan_id("P-given");
  v1::PlanTrajectoryResponse resp;
  const grpc::Status s = stub_->PlanTrajectory(&ctx, req, &resp);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_GT(resp.samples(), 0);
  grpc::ClientContext ctx2;
  req.set_plan_id("P-other");
  const grpc::Status missing = stub_->PlanTrajectory(&ctx2, req, &resp);
  EXPECT_EQ(missing.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(missing.error_message(), "plan_id: not in the given source");
}

TEST_F(MotionServiceTest, RefusesAnIncompletePlan) {
  // An incomplete plan made by hand (its self-check found 120 mm of groove no curve covers), as
  // `inkcell plan --allow-incomplete` writes it: no trajectory is planned from it.
  scan::ScanResult sr;
  sr.sphere.radius_mm = 110;
  sr.T_S_B.translation() = Eigen::Vector3d(0, 0, 400);
  planning::PlanResult plan;
  plan.curves.push_back(testing::ArcCurve());
  plan.coverage.fraction = 0.64;
  plan.coverage.covered_length_mm = 216;
  plan.coverage.uncovered_length_mm = 120;
  planning::UncoveredStretch u;
  u.start = Eigen::Vector3d(0, 0, 108);
  u.end = Eigen::Vector3d(0, 108, 0);
  u.centre = Eigen::Vector3d(0, 76.4, 76.4);
  u.length_mm = 120;
  u.kind = "gap";
  plan.coverage.uncovered.push_back(u);
  plan.complete = false;
  fs::create_directories(dir_ / "plans/plans/P-incomplete");
  ASSERT_TRUE(WriteFileAtomic((dir_ / "plans/plans/P-incomplete/plan.json").string(),
                              testing::PlanJson(sr, plan).dump())
                  .ok());
  v1::PlanTrajectoryRequest req;
  req.set_plan_id("P-incomplete");
  for (int i = 0; i < 2; ++i) {
    grpc::ClientContext ctx;
    v1::PlanTrajectoryResponse r;
    const grpc::Status s = stub_->PlanTrajectory(&ctx, req, &r);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << s.error_message();
    EXPECT_EQ(s.error_message().rfind("plan is incomplete: plan covers 64.0 %", 0), 0u)
        << s.error_message();
    EXPECT_NE(s.error_message().find("re-plan; it must not be inked"), std::string::npos)
        << s.error_message();
  }
  // Nothing was planned from it: only the fixture's two trajectories exist.
  int trajectories = 0;
  for (const auto& e : fs::directory_iterator(dir_ / "data" / "trajectories")) {
    trajectories += e.is_directory();
  }
  EXPECT_EQ(trajectories, 2);
}

TEST_F(MotionServiceTest, ExecutesToTheEndAndNeverRunsAnOperationTwice) {
  Run r = Execute("T-short", "job-1/execute/4");
  ASSERT_TRUE(r.status.ok()) << r.status.error_message();
  ASSERT_FALSE(r.messages.empty());
  const v1::ExecuteProgress& fin = r.messages.back();
  EXPECT_EQ(fin.result(), v1::EXECUTION_RESULT_COMPLETED) << fin.stop_reason();
  EXPECT_EQ(fin.wkc_errors(), 0u) << fin.stop_reason();
  EXPECT_EQ(fin.late_cycles(), 0u);     // the in-process simulator runs on virtual time
  EXPECT_TRUE(fin.bus_virtual_time());  // and says so: its bus_time_s is not wall time
  EXPECT_LT(fin.max_following_error_rad(), 0.03);
  ASSERT_FALSE(fin.feedback_csv_path().empty());
  std::ifstream fb(fin.feedback_csv_path());
  std::string schema, header;
  std::getline(fb, schema);
  std::getline(fb, header);
  EXPECT_EQ(schema, "# inkcell.feedback/1");
  EXPECT_EQ(header.rfind("t,q1,q2,q3,q4,q5,q6,q7,valve", 0), 0u) << header;
  // The same operation id again: refused, nothing moves.
  Run again = Execute("T-short", "job-1/execute/4");
  EXPECT_EQ(again.status.error_code(), grpc::StatusCode::ALREADY_EXISTS);
  EXPECT_NE(again.status.error_message().find("completed"), std::string::npos)
      << again.status.error_message();
  // A dry run does not use up an operation id; a new id runs again (from where the axes are).
  Run dry = Execute("T-short", "job-2/execute/4", /*dry=*/true);
  ASSERT_TRUE(dry.status.ok()) << dry.status.error_message();
  EXPECT_EQ(dry.messages.back().result(), v1::EXECUTION_RESULT_DRY_RUN_OK);
  Run second = Execute("T-short", "job-2/execute/4");
  ASSERT_TRUE(second.status.ok()) << second.status.error_message();
  EXPECT_EQ(second.messages.back().result(), v1::EXECUTION_RESULT_COMPLETED);
}

TEST_F(MotionServiceTest, BadRequestsAreRefusedBeforeAnythingMoves) {
  Run none = Execute("T-none", "op-a");
  EXPECT_EQ(none.status.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_NE(none.status.error_message().find("trajectory_id"), std::string::npos);
  Run bad = Execute("../x", "op-b");
  EXPECT_EQ(bad.status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  Run noop = Execute("T-short", "");
  EXPECT_EQ(noop.status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(noop.status.error_message().find("operation_id"), std::string::npos);
  // A trajectory beyond a joint limit: INVALID_ARGUMENT from the executor's check.
  motion::Trajectory fast = ecat_sim::BumpTrajectory(0.6);
  for (auto& s : fast.samples) s.q[0] *= 60;  // 12 rad swings in 0.6 s
  fs::create_directories(dir_ / "data/trajectories/T-fast");
  ASSERT_TRUE(
      motion::WriteTrajectoryCsv((dir_ / "data/trajectories/T-fast/traj.csv").string(), fast).ok());
  Run limit = Execute("T-fast", "op-c");
  EXPECT_EQ(limit.status.error_code(), grpc::StatusCode::INVALID_ARGUMENT)
      << limit.status.error_message();
}

// The tests that reach a running execution from outside hold the simulator's virtual time to
// the wall clock's pace: unpaced, the 8 s motion is over in a few ms.
void Paced(motion_server::MotionServiceOptions& o) { o.bus.sim_paced = true; }

TEST_F(MotionServiceTest, OneAtATimeAndStopStopsIt) {
  StartServer(Paced);
  std::atomic<bool> started{false};
  Run first;
  std::thread t([&] {
    first = Execute("T-long", "op-long", false, [&](int n) {
      if (n == 1) started = true;
    });
  });
  while (!started) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  Run second = Execute("T-short", "op-other");
  EXPECT_EQ(second.status.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  {
    grpc::ClientContext ctx;
    v1::StopRequest sr;
    sr.set_reason("operator pressed stop");
    v1::StopResponse resp;
    ASSERT_TRUE(stub_->Stop(&ctx, sr, &resp).ok());
    EXPECT_TRUE(resp.was_running());
  }
  t.join();
  ASSERT_TRUE(first.status.ok()) << first.status.error_message();
  EXPECT_EQ(first.messages.back().result(), v1::EXECUTION_RESULT_STOPPED);
  EXPECT_NE(first.messages.back().stop_reason().find("operator pressed stop"), std::string::npos)
      << first.messages.back().stop_reason();
  EXPECT_LT(first.messages.back().t_s(), 7.0);             // it did not run to the end
  EXPECT_FALSE(first.messages.back().bus_virtual_time());  // paced: held to the wall clock
}

TEST_F(MotionServiceTest, ADroppedClientStopsTheMotion) {
  StartServer(Paced);
  grpc::ClientContext ctx;
  Run r = Execute(
      "T-long", "op-drop", false,
      [&](int n) {
        if (n == 2) ctx.TryCancel();
      },
      &ctx);
  EXPECT_EQ(r.status.error_code(), grpc::StatusCode::CANCELLED);
  // The service is free again soon (the motion was stopped, not run for 8 s).
  const auto t0 = std::chrono::steady_clock::now();
  Run next;
  do {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    next = Execute("T-short", "op-after-drop");
  } while (next.status.error_code() == grpc::StatusCode::FAILED_PRECONDITION &&
           std::chrono::steady_clock::now() - t0 < std::chrono::seconds(20));
  ASSERT_TRUE(next.status.ok()) << next.status.error_message();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(5));
  v1::BusStatus bs;
  grpc::ClientContext sctx;
  ASSERT_TRUE(stub_->GetBusStatus(&sctx, v1::GetBusStatusRequest(), &bs).ok());
  EXPECT_EQ(bs.interface(), "in-memory");
  EXPECT_EQ(bs.expected_wkc(), 24u);
  EXPECT_EQ(bs.drives_size(), 7);
}

TEST_F(MotionServiceTest, TinyOrNonFiniteInkSpeedIsInvalidArgumentNotACrash) {
  WriteArcPlan(dir_ / "plans/plans/P-arc/plan.json");
  auto plan = [&](double ink_speed) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
    v1::PlanTrajectoryRequest req;
    req.set_plan_id("P-arc");
    req.set_ink_speed_mm_s(ink_speed);
    v1::PlanTrajectoryResponse r;
    return stub_->PlanTrajectory(&ctx, req, &r);
  };
  // Before: 1e-9 mm/s passed the 0–1000 check and sized ~1e15 samples (std::bad_alloc, abort).
  for (double v : {1e-9, 1e-6, 0.5, -1.0, 1001.0, std::numeric_limits<double>::quiet_NaN(),
                   std::numeric_limits<double>::infinity()}) {
    const grpc::Status s = plan(v);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << v << ": " << s.error_message();
    EXPECT_EQ(s.error_message().rfind("ink_speed_mm_s: ", 0), 0u) << s.error_message();
  }
  // The daemon is alive and the same plan is fine at a real speed.
  const grpc::Status ok = plan(motion::kMinInkSpeedMmS * 50);
  EXPECT_TRUE(ok.ok()) << ok.error_message();
}

TEST_F(MotionServiceTest, TrajectoryLongerThanTheLimitIsResourceExhaustedBeforeSampling) {
  StartServer([](motion_server::MotionServiceOptions& o) { o.max_trajectory_samples = 20'000; });
  WriteArcPlan(dir_ / "plans/plans/P-arc/plan.json");
  grpc::ClientContext ctx;
  v1::PlanTrajectoryRequest req;
  req.set_plan_id("P-arc");
  req.set_ink_speed_mm_s(1);  // 216 mm at 1 mm/s: > 216 s, past 20 000 cycles of 1 ms
  v1::PlanTrajectoryResponse r;
  const grpc::Status s = stub_->PlanTrajectory(&ctx, req, &r);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
  EXPECT_NE(s.error_message().find("the limit is 20000"), std::string::npos) << s.error_message();
  EXPECT_NE(s.error_message().find("ink_speed_mm_s"), std::string::npos) << s.error_message();
}

TEST_F(MotionServiceTest, ExecuteStreamsBeyondTheCapAreResourceExhausted) {
  StartServer([](motion_server::MotionServiceOptions& o) {
    Paced(o);
    o.max_execute_streams = 1;
  });
  std::atomic<bool> started{false};
  Run first;
  std::thread t([&] {
    first = Execute("T-long", "op-cap-long", false, [&](int n) {
      if (n == 1) started = true;
    });
  });
  while (!started) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  // Before: every stream got a thread of its own and this one FAILED_PRECONDITION from it.
  Run second = Execute("T-short", "op-cap-other");
  EXPECT_EQ(second.status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED)
      << second.status.error_message();
  EXPECT_NE(second.status.error_message().find("Execute"), std::string::npos);
  {
    grpc::ClientContext ctx;
    v1::StopResponse resp;
    ASSERT_TRUE(stub_->Stop(&ctx, v1::StopRequest(), &resp).ok());
  }
  t.join();
  ASSERT_TRUE(first.status.ok()) << first.status.error_message();
}

TEST_F(MotionServiceTest, ErrorsQuoteAtMostTwoHundredBytesOfAClientId) {
  const std::string long_id(10'000, 'x');
  Run r = Execute(long_id, "op-long-id");
  EXPECT_EQ(r.status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_LT(r.status.error_message().size(), 400u);
  // An operation id may be 256 characters: its ALREADY_EXISTS message stays bounded too.
  const std::string op(256, '\x01');
  ASSERT_TRUE(Execute("T-short", op).status.ok());
  Run again = Execute("T-short", op);
  EXPECT_EQ(again.status.error_code(), grpc::StatusCode::ALREADY_EXISTS);
  EXPECT_LT(again.status.error_message().size(), 400u) << again.status.error_message();
  EXPECT_EQ(again.status.error_message().find('\x01'), std::string::npos);
}

// Resident anonymous memory that malloc holds free: VmRSS's anonymous part less what the
// program has allocated (in arenas and mapped on its own). Thread stacks are in it too (small).
std::int64_t ResidentFreeHeapBytes() {
  std::ifstream status("/proc/self/status");
  std::int64_t anon_kib = -1;
  for (std::string line; std::getline(status, line);) {
    if (line.rfind("RssAnon:", 0) == 0) anon_kib = std::stoll(line.substr(8));
  }
  const struct mallinfo2 m = mallinfo2();
  return anon_kib * 1024 - static_cast<std::int64_t>(m.uordblks + m.hblkhd);
}

// Every execution allocates and frees tens of MB on a thread of its own (a ball's trajectory,
// its feedback and the feedback CSV). With glibc's own thresholds they stayed resident in that
// thread's arena (20-36 MiB free and resident after each run here), so the daemon's RSS grew by
// a ball's working set for every arena an execution landed in, with or without a drive fault.
// Now nothing of it stays resident once the call is done.
TEST_F(MotionServiceTest, AnExecutionsMemoryIsGivenBackWhenItEnds) {
  const double seconds[] = {14, 26, 20, 30, 17, 23};  // ball-sized runs, as the soak's
  for (std::size_t i = 0; i < std::size(seconds); ++i) {
    const fs::path d = dir_ / "data/trajectories" / absl::StrCat("T-ball", i);
    fs::create_directories(d);
    ASSERT_TRUE(
        motion::WriteTrajectoryCsv((d / "traj.csv").string(), ecat_sim::BumpTrajectory(seconds[i]))
            .ok());
  }
  // The soak's case: a life that began with a drive fault, which stops the first run.
  StartServer(
      [](motion_server::MotionServiceOptions& o) { o.bus.sim_faults = "drive-fault:3@3000"; });
  std::int64_t most = 0;
  for (int k = 0; k < 12; ++k) {
    const std::size_t i = static_cast<std::size_t>(k) % std::size(seconds);
    Run r = Execute(absl::StrCat("T-ball", i), absl::StrCat("op-ball-", k));
    ASSERT_TRUE(r.status.ok()) << r.status.error_message();
    ASSERT_FALSE(r.messages.empty());
    EXPECT_EQ(r.messages.back().result(),
              k == 0 ? v1::EXECUTION_RESULT_STOPPED : v1::EXECUTION_RESULT_COMPLETED)
        << k << ": " << r.messages.back().stop_reason();
    // Its large blocks were unmapped when freed, before the call's status was sent.
    const std::int64_t held = ResidentFreeHeapBytes();
    std::printf("execution %d (%s s): %.1f MiB resident and free\n", k,
                absl::StrCat(seconds[i]).c_str(), static_cast<double>(held) / (1 << 20));
    most = std::max(most, held);
  }
  // One run's working set is 10-30 MB; what stays is stacks and small free chunks.
  EXPECT_LT(most, 8 << 20) << "malloc kept " << most << " bytes resident after an execution";
}

// The bus is never implied: no bus, or one that is neither raw:IFNAME nor sim, is refused before
// anything opens; simulator faults need the simulator. An operation survives a restart.
TEST_F(MotionServiceTest, TheBusMustBeNamedAndTheLedgerOutlivesARestart) {
  for (const char* spec : {"", "foo", "raw:", "in-memory"}) {
    motion_server::MotionServiceOptions mo;
    mo.data_dir = (dir_ / "data").string();
    mo.bus.spec = spec;
    mo.bus.simulator = &ecat_sim::ExecutionSimulator();
    auto svc = motion_server::MakeMotionService(mo, &server_->pool());
    ASSERT_FALSE(svc.ok()) << spec;
    EXPECT_EQ(svc.status().code(), absl::StatusCode::kInvalidArgument) << spec;
    EXPECT_NE(svc.status().message().find("--bus"), absl::string_view::npos) << svc.status();
  }
  motion_server::MotionServiceOptions raw;
  raw.data_dir = (dir_ / "data").string();
  raw.bus = {.spec = "raw:eth0", .sim_faults = "estop@5"};
  EXPECT_EQ(motion_server::MakeMotionService(raw, &server_->pool()).status().code(),
            absl::StatusCode::kInvalidArgument);

  ASSERT_TRUE(Execute("T-short", "op-restart").status.ok());
  StartServer({});
  Run again = Execute("T-short", "op-restart");
  EXPECT_EQ(again.status.error_code(), grpc::StatusCode::ALREADY_EXISTS);
  EXPECT_NE(again.status.error_message().find("already ran (completed)"), std::string::npos)
      << again.status.error_message();
}

}  // namespace
}  // namespace inkcell
