// plan.json: what is written reads back the same (in the scan frame S); an unknown schema and
// every missing or wrongly typed member are refused, naming the member.
#include "services/planning/core/plan_artifact.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "services/planning/core/planner.h"

namespace inkcell::planning {
namespace {

using ::testing::HasSubstr;

InkCurve Arc(const std::string& name, double z) {
  InkCurve c;
  c.name = name;
  for (int i = 0; i <= 20; ++i) {
    const double a = 0.05 * i;
    c.points.emplace_back(108 * std::cos(a), 108 * std::sin(a), z);
    c.normals.push_back(c.points.back().normalized());
    c.tangents.emplace_back(-std::sin(a), std::cos(a), 0);
  }
  c.length_mm = 108;
  c.nodes = 7;
  return c;
}

PlanResult ExamplePlan() {
  PlanResult p;
  p.slicer = "conical";
  p.curves = {Arc("ring-1", 0), Arc("ring-2", 5), Arc("loop-1", 10)};
  p.curves[0].closed = true;
  for (std::size_t k = 0; k + 1 < p.curves.size(); ++k) {
    Transition t;
    t.from = p.curves[k].name;
    t.to = p.curves[k + 1].name;
    t.kind = k == 0 ? TransitionKind::kBlend : TransitionKind::kRetract;
    t.points = {p.curves[k].points.back(), p.curves[k + 1].points.front()};
    t.normals = {p.curves[k].normals.back(), p.curves[k + 1].normals.front()};
    t.speed_factor = {0.5, 1.0};
    t.length_mm = (t.points[1] - t.points[0]).norm();
    p.transitions.push_back(t);
  }
  p.coverage.fraction = 1;
  p.coverage.covered_length_mm = 324;
  p.complete = true;
  return p;
}

PlanScan ExampleScan() {
  PlanScan s;
  s.center_S = {5, -2, 300};
  s.radius_mm = 110.2;
  s.T_S_B.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, -1, 2).normalized()).matrix();
  s.T_S_B.translation() = s.center_S;
  s.scan_total_ms = 1234;
  return s;
}

class PlanArtifactTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char dir[] = "/tmp/plan_artifact_test-XXXXXX";
    ASSERT_NE(::mkdtemp(dir), nullptr);
    dir_ = dir;
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Path() const { return dir_ + "/plan.json"; }
  absl::StatusOr<PlanArtifact> ReadJson(const nlohmann::json& j, ReadPlanOptions o = {}) {
    std::ofstream(Path(), std::ios::binary | std::ios::trunc) << j.dump();
    return ReadPlanArtifact(Path(), o);
  }
  std::string dir_;
};

TEST_F(PlanArtifactTest, RoundTripInTheScanFrame) {
  const PlanResult plan = ExamplePlan();
  const PlanScan scan = ExampleScan();
  HandEyeResult calib;
  calib.T_W_S.translation() = Eigen::Vector3d(400, 0, 100);
  calib.T_W_S.linear() = Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()).matrix();
  nlohmann::json j = PlanArtifactJson(scan, plan, calib, 0.99);
  j["plan_id"] = "pl-1";  // a writer's own member
  ASSERT_TRUE(WritePlanArtifact(Path(), j).ok());
  const absl::StatusOr<PlanArtifact> a = ReadPlanArtifact(Path());
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_FALSE(a->schema_inferred);
  EXPECT_TRUE(a->complete);
  EXPECT_EQ(a->radius_mm, 110.2);
  EXPECT_TRUE(a->T_S_B.isApprox(scan.T_S_B, 1e-12));
  ASSERT_TRUE(a->T_W_S.has_value());
  EXPECT_TRUE(a->T_W_S->isApprox(calib.T_W_S, 1e-12));
  ASSERT_EQ(a->curves.size(), plan.curves.size());
  for (std::size_t k = 0; k < plan.curves.size(); ++k) {
    const InkCurve& w = plan.curves[k];
    const InkCurve& r = a->curves[k];
    EXPECT_EQ(r.name, w.name);
    EXPECT_EQ(r.closed, w.closed);
    EXPECT_EQ(r.length_mm, w.length_mm);
    ASSERT_EQ(r.points.size(), w.points.size());
    for (std::size_t i = 0; i < w.points.size(); ++i) {
      EXPECT_LT((r.points[i] - scan.T_S_B * w.points[i]).norm(), 1e-6);  // 1 nm rounding
      EXPECT_LT((r.normals[i] - scan.T_S_B.linear() * w.normals[i]).norm(), 1e-6);
      EXPECT_LT((r.tangents[i] - scan.T_S_B.linear() * w.tangents[i]).norm(), 1e-6);
    }
  }
  ASSERT_EQ(a->transitions.size(), 2u);
  EXPECT_EQ(a->transitions[0].kind, TransitionKind::kBlend);
  EXPECT_EQ(a->transitions[1].kind, TransitionKind::kRetract);
  EXPECT_EQ(a->transitions[1].from, "ring-2");
  EXPECT_EQ(a->transitions[1].speed_factor, plan.transitions[1].speed_factor);
  EXPECT_EQ(j["timings_ms"]["scan_total"], 1234);
}

TEST_F(PlanArtifactTest, EveryTransitionKindReadsBack) {
  for (TransitionKind k :
       {TransitionKind::kContinue, TransitionKind::kBlend, TransitionKind::kRetract}) {
    PlanResult plan = ExamplePlan();
    plan.transitions[0].kind = k;
    const absl::StatusOr<PlanArtifact> a =
        ReadJson(PlanArtifactJson(ExampleScan(), plan, std::nullopt, 0.99));
    ASSERT_TRUE(a.ok()) << a.status();
    EXPECT_EQ(a->transitions[0].kind, k) << TransitionKindName(k);
    EXPECT_FALSE(a->T_W_S.has_value());
  }
}

TEST_F(PlanArtifactTest, IncompletePlanIsRefusedUnlessAllowed) {
  PlanResult plan = ExamplePlan();
  plan.complete = false;
  plan.coverage.fraction = 0.8;
  const nlohmann::json j = PlanArtifactJson(ExampleScan(), plan, std::nullopt, 0.99);
  const absl::Status s = ReadJson(j).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(s.message(), HasSubstr("plan is incomplete: "));
  const absl::StatusOr<PlanArtifact> a = ReadJson(j, {.allow_incomplete = true});
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_FALSE(a->complete);
  EXPECT_EQ(a->incomplete_reason, j["incomplete_reason"]);
}

TEST_F(PlanArtifactTest, SchemaUnknownIsRefusedAndMissingIsVersionOne) {
  nlohmann::json j = PlanArtifactJson(ExampleScan(), ExamplePlan(), std::nullopt, 0.99);
  j["schema"] = "inkcell.plan/9";
  absl::Status s = ReadJson(j).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("inkcell.plan/9"));
  j["schema"] = nullptr;
  EXPECT_THAT(ReadJson(j).status().message(), HasSubstr("'schema' must be a string"));
  j.erase("schema");
  const absl::StatusOr<PlanArtifact> a = ReadJson(j);
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_TRUE(a->schema_inferred);
  // The writer refuses a document that is not one of its own.
  EXPECT_EQ(WritePlanArtifact(Path(), j).code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(PlanArtifactTest, MissingOrMistypedMembersAreNamed) {
  const nlohmann::json good = PlanArtifactJson(ExampleScan(), ExamplePlan(), std::nullopt, 0.99);
  const char* members[] = {"/units",
                           "/frame",
                           "/complete",
                           "/T_S_B",
                           "/sphere/radius",
                           "/curves",
                           "/curves/1/name",
                           "/curves/1/closed",
                           "/curves/1/length_mm",
                           "/curves/1/points",
                           "/curves/1/normals",
                           "/curves/1/tangents",
                           "/transitions",
                           "/transitions/0/from",
                           "/transitions/0/to",
                           "/transitions/0/kind",
                           "/transitions/0/length_mm",
                           "/transitions/0/points",
                           "/transitions/0/normals",
                           "/transitions/0/speed_factor"};
  for (const char* m : members) {
    const nlohmann::json::json_pointer p(m);
    // "/curves/1/name" is named "curves[1].name".
    std::string name = p.to_string().substr(1);
    for (const char* idx : {"/0/", "/1/"}) {
      const std::size_t at = name.find(idx);
      if (at != std::string::npos) name.replace(at, 3, std::string("[") + idx[1] + "].");
    }
    std::replace(name.begin(), name.end(), '/', '.');
    nlohmann::json missing = good;
    missing[p.parent_pointer()].erase(p.back());
    absl::Status s = ReadJson(missing).status();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << m;
    EXPECT_THAT(s.message(), HasSubstr(name)) << m << ": " << s;
    nlohmann::json mistyped = good;
    mistyped[p] = good[p].is_string() ? nlohmann::json(17) : nlohmann::json("x");
    s = ReadJson(mistyped).status();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << m;
    EXPECT_THAT(s.message(), HasSubstr(name)) << m << ": " << s;
  }
}

}  // namespace
}  // namespace inkcell::planning
