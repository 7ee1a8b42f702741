// The planning service takes a recipe's values inline (PlanPathRequest.recipe_values), as the
// job service sends a job's recipe: its min_plan_coverage decides the self-check, and values
// out of their bounds are refused naming the field. Over real gRPC on loopback.
#include <string>

#include "gtest/gtest.h"
#include "inkcell/v1/planning.grpc.pb.h"
#include "tests/service_test_util.h"

namespace inkcell::testing {
namespace {

v1::Recipe Size5Values() {
  v1::Recipe r;
  r.set_name("size5-custom");
  r.set_radius_min_mm(109.07);
  r.set_radius_max_mm(111.46);
  r.set_groove_width_mm(6.0);
  r.set_groove_depth_mm(1.5);
  r.set_pen_diameter_mm(3.0);
  r.set_ink_speed_mm_s(100);
  r.set_min_coverage(0.95);
  r.set_max_overflow(0.05);
  return r;
}

TEST(PlanningRecipeValuesTest, TheRecipesMinPlanCoverageReachesTheSelfCheck) {
  const std::string dir = MakeTempDir("planning-recipe");
  std::unique_ptr<rpc::Server> server = StartServer(TestServerOptions(), dir, true);
  ASSERT_NE(server, nullptr);
  auto channel = LoopbackChannel(server->port());
  auto scan = v1::ScanService::NewStub(channel);
  auto planning = v1::PlanningService::NewStub(channel);

  // The holder's cap hides part of a seam: the plan cannot cover the whole groove network.
  sim::ScanSimOptions o;
  o.seed = 11;
  o.points = 200'000;
  o.holder_cap_deg = 60;
  absl::StatusOr<sim::SimulatedScan> sim_scan = sim::SimulateScan(o);
  ASSERT_TRUE(sim_scan.ok()) << sim_scan.status();
  const std::string bytes = XyzBytes(sim_scan->cloud);
  ASSERT_TRUE(Upload(scan.get(), HeaderFor("capped", bytes), bytes, 1 << 20).ok());
  v1::ProcessScanRequest preq;
  preq.set_scan_id("capped");
  v1::ProcessScanResponse presp;
  {
    grpc::ClientContext ctx;
    const grpc::Status s = scan->ProcessScan(&ctx, preq, &presp);
    ASSERT_TRUE(s.ok()) << s.error_message();
  }
  auto plan = [&](const v1::PlanPathRequest& req) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
    v1::PlanPathResponse resp;
    return planning->PlanPath(&ctx, req, &resp);
  };
  v1::PlanPathRequest req;
  req.set_scan_result_id(presp.scan_result_id());
  req.set_recipe("size5");
  *req.mutable_recipe_values() = Size5Values();
  req.mutable_recipe_values()->mutable_min_plan_coverage()->set_value(0.95);
  grpc::Status s = plan(req);
  ASSERT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << s.error_message();
  // The minimum is the recipe's 95 %, not the built-in's 99 %.
  EXPECT_NE(s.error_message().find("(minimum 95.0 %)"), std::string::npos) << s.error_message();

  // Values out of their bounds are refused, naming the field; nothing is planned.
  req.mutable_recipe_values()->set_ink_speed_mm_s(1e-9);
  s = plan(req);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("recipe_values"), std::string::npos) << s.error_message();
  EXPECT_NE(s.error_message().find("ink_speed_mm_s"), std::string::npos) << s.error_message();
  server->Shutdown();
}

}  // namespace
}  // namespace inkcell::testing
