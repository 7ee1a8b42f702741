// inkcell.v1.PlanningService over real gRPC on loopback: a simulated scan uploaded, processed
// and planned; the curves against the simulator's grooves; the documented errors.
#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/rpc/client.h"
#include "gtest/gtest.h"
#include "inkcell/v1/planning.grpc.pb.h"
#include "tests/service_test_util.h"

namespace inkcell::testing {
namespace {

class PlanningServiceTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(MakeTempDir("planning-service"));
    server_ = StartServer(TestServerOptions(), *dir_, /*with_planning=*/true).release();
  }
  static void TearDownTestSuite() {
    delete server_;
    server_ = nullptr;
  }
  void SetUp() override {
    ASSERT_NE(server_, nullptr);
    channel_ = LoopbackChannel(server_->port());
    scan_ = v1::ScanService::NewStub(channel_);
    planning_ = v1::PlanningService::NewStub(channel_);
  }
  grpc::Status Plan(const v1::PlanPathRequest& req, v1::PlanPathResponse* resp) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    return planning_->PlanPath(&ctx, req, resp);
  }

  static std::string* dir_;
  static rpc::Server* server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::ScanService::Stub> scan_;
  std::unique_ptr<v1::PlanningService::Stub> planning_;
};
std::string* PlanningServiceTest::dir_ = nullptr;
rpc::Server* PlanningServiceTest::server_ = nullptr;

TEST_F(PlanningServiceTest, PlansTheSimulatedBallsGrooves) {
  const sim::SimulatedScan& scan = PlanningScan();
  const std::string bytes = XyzBytes(scan.cloud);
  ASSERT_TRUE(Upload(scan_.get(), HeaderFor("plan-me", bytes), bytes, 1 << 20).ok());
  v1::ProcessScanRequest preq;
  preq.set_scan_id("plan-me");
  v1::ProcessScanResponse presp;
  {
    grpc::ClientContext ctx;
    const grpc::Status s = scan_->ProcessScan(&ctx, preq, &presp);
    ASSERT_TRUE(s.ok()) << s.error_message();
  }

  v1::PlanPathRequest req;
  req.set_scan_result_id(presp.scan_result_id());
  req.set_include_points(true);
  v1::PlanPathResponse plan;
  const grpc::Status s = Plan(req, &plan);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(plan.plan_id().rfind("pl-", 0), 0u);
  // The paper's ball: ring-1, ring-2 and one loop, each closed, ink order from the graph.
  ASSERT_EQ(plan.curves_size(), 3);
  EXPECT_EQ(plan.curves(0).name(), "ring-1");
  EXPECT_EQ(plan.curves(1).name(), "ring-2");
  EXPECT_EQ(plan.curves(2).name(), "loop-1");
  // Lengths against the true centrelines at the groove bottom (R − depth).
  const double r = scan.truth.radius_mm - scan.truth.groove_depth_mm;
  const double ring = 2 * M_PI * r, loop = 2 * M_PI * r * std::sin(M_PI / 3);
  double inked = 0;
  for (int k = 0; k < 3; ++k) {
    const v1::InkCurve& c = plan.curves(k);
    EXPECT_TRUE(c.closed()) << c.name();
    EXPECT_NEAR(c.length_mm(), k < 2 ? ring : loop, 0.02 * ring) << c.name();
    inked += c.length_mm();
    ASSERT_EQ(c.points_size(), static_cast<int>(c.point_count())) << c.name();
    ASSERT_GT(c.point_count(), 500u);
    for (const v1::ToolPoint& p : c.points()) {  // frame B: on the groove bottom, normal radial
      const Eigen::Vector3d x(p.position_mm().x(), p.position_mm().y(), p.position_mm().z());
      const Eigen::Vector3d n(p.normal().x(), p.normal().y(), p.normal().z());
      ASSERT_NEAR(x.norm(), r, 0.6) << c.name();
      ASSERT_NEAR(n.norm(), 1, 1e-5);
      ASSERT_GT(n.dot(x.normalized()), 0.99);
    }
  }
  EXPECT_NEAR(plan.inked_length_mm(), inked, 1e-6 * inked);
  EXPECT_GT(plan.transition_length_mm(), 0);
  EXPECT_GT(std::filesystem::file_size(plan.preview_png_path()), 1000u);
  EXPECT_TRUE(std::filesystem::exists(plan.plan_json_path()));

  // Idempotent, and the summary alone without points.
  req.set_include_points(false);
  v1::PlanPathResponse again;
  ASSERT_TRUE(Plan(req, &again).ok());
  EXPECT_EQ(again.plan_id(), plan.plan_id());
  ASSERT_EQ(again.curves_size(), 3);
  EXPECT_EQ(again.curves(0).points_size(), 0);
  EXPECT_EQ(again.curves(0).point_count(), plan.curves(0).point_count());
  EXPECT_EQ(again.curves(2).length_mm(), plan.curves(2).length_mm());
}

TEST_F(PlanningServiceTest, IncompletePlanIsRefusedEveryTimeAndNothingIsStored) {
  // The holder's cap (60°, centred on a panel) hides part of a seam: no plan can cover it.
  sim::ScanSimOptions o;
  o.seed = 11;
  o.points = 200'000;
  o.holder_cap_deg = 60;
  absl::StatusOr<sim::SimulatedScan> scan = sim::SimulateScan(o);
  ASSERT_TRUE(scan.ok()) << scan.status();
  const std::string bytes = XyzBytes(scan->cloud);
  ASSERT_TRUE(Upload(scan_.get(), HeaderFor("capped", bytes), bytes, 1 << 20).ok());
  v1::ProcessScanRequest preq;
  preq.set_scan_id("capped");
  v1::ProcessScanResponse presp;
  {
    grpc::ClientContext ctx;
    const grpc::Status s = scan_->ProcessScan(&ctx, preq, &presp);
    ASSERT_TRUE(s.ok()) << s.error_message();
  }
  const std::filesystem::path plans = std::filesystem::path(*dir_) / "plans";
  auto stored = [&] {
    std::vector<std::string> names;
    for (const auto& e : std::filesystem::directory_iterator(plans)) {
      names.push_back(e.path().filename().string());
    }
    std::sort(names.begin(), names.end());
    return names;
  };
  const std::vector<std::string> before = stored();
  v1::PlanPathRequest req;
  req.set_scan_result_id(presp.scan_result_id());
  std::string first;
  for (int i = 0; i < 2; ++i) {  // the second time plans again: a refusal is never reused
    v1::PlanPathResponse resp;
    const grpc::Status s = Plan(req, &resp);
    ASSERT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION)
        << i << ": " << s.error_message();
    EXPECT_EQ(s.error_message().rfind("plan is incomplete: plan covers ", 0), 0u)
        << s.error_message();
    EXPECT_NE(s.error_message().find("of the detected groove network (minimum 99.0 %)"),
              std::string::npos)
        << s.error_message();
    EXPECT_NE(s.error_message().find(" B ("), std::string::npos) << s.error_message();
    EXPECT_NE(s.error_message().find("S ("), std::string::npos) << s.error_message();
    EXPECT_NE(s.error_message().find("must not be inked"), std::string::npos);
    EXPECT_TRUE(resp.plan_id().empty());
    if (i == 0) first = s.error_message();
    EXPECT_EQ(s.error_message(), first);  // deterministic
    EXPECT_EQ(stored(), before);          // no plan, no leftover temporary directory
  }
}

TEST_F(PlanningServiceTest, Errors) {
  auto expect = [&](const std::string& id, const std::string& recipe, grpc::StatusCode code,
                    const std::string& needle) {
    v1::PlanPathRequest req;
    req.set_scan_result_id(id);
    req.set_recipe(recipe);
    v1::PlanPathResponse resp;
    const grpc::Status s = Plan(req, &resp);
    EXPECT_EQ(s.error_code(), code) << needle << ": " << s.error_message();
    EXPECT_NE(s.error_message().find(needle), std::string::npos) << s.error_message();
  };
  expect("", "", grpc::StatusCode::INVALID_ARGUMENT, "scan_result_id: empty");
  expect("../../etc/passwd", "", grpc::StatusCode::INVALID_ARGUMENT, "is not a scan result id");
  expect("sr-0123456789abcdef0123456789abcdef", "", grpc::StatusCode::NOT_FOUND,
         "is not a processed scan");
}

TEST_F(PlanningServiceTest, HealthForThePlanningService) {
  for (const char* service : {"", "inkcell.v1.PlanningService", "inkcell.v1.ScanService"}) {
    absl::StatusOr<bool> up = rpc::CheckHealth(channel_, service, 5);
    ASSERT_TRUE(up.ok()) << up.status();
    EXPECT_TRUE(*up) << service;
  }
}

}  // namespace
}  // namespace inkcell::testing
