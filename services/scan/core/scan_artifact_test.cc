// scan.json: what is written reads back the same; an unknown schema and every missing or wrongly
// typed member are refused, naming the member.
#include "services/scan/core/scan_artifact.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace inkcell::scan {
namespace {

using ::testing::HasSubstr;

ScanResult Example() {
  ScanResult r;
  r.units_detected = Units::kMetres;
  r.scale_to_mm = 1000;
  r.units_reason = "fitted radius 0.11 lies in the recipe's range in metres";
  r.sphere.center = {1.5, -2.25, 300.125};
  r.sphere.radius_mm = 110.2;
  r.sphere.inlier_ratio = 0.93;
  r.sphere.rms_residual_mm = 0.12;
  r.sphere.ransac_iterations = 7;
  r.sphere.ransac_center = {1.4, -2.2, 300.1};
  r.sphere.ransac_radius_mm = 110.3;
  r.sphere.refined_points = 123456;
  r.T_S_B.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).matrix();
  r.T_S_B.translation() = r.sphere.center;
  r.frame.rings.method = FrameMethod::kRings;
  r.frame.rings.R_S_B = r.T_S_B.linear();
  r.frame.rings.residual_mm = 0.4;
  r.frame.rings.ring_points[0] = 900;
  r.frame.rings.ring_points[1] = 850;
  r.frame.rings.valid = true;
  r.frame.pca.method = FrameMethod::kPca;
  r.frame.pca.R_S_B = Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitZ()).matrix();
  r.frame.pca.residual_mm = std::numeric_limits<double>::infinity();
  r.frame.chosen = r.frame.rings;
  r.frame.ring_angle_deg = 89.5;
  r.counts = {.input = 500000,
              .after_voxel = 200000,
              .after_outliers = 190000,
              .removed_sparse = 4000,
              .removed_statistic = 6000,
              .sphere_inliers = 180000,
              .groove_candidates = 20000,
              .groove_points = 18000,
              .groove_clusters = 3,
              .dense_groove_points = 40000};
  r.timings = {.units_ms = 1,
               .voxel_ms = 2,
               .outliers_ms = 3,
               .sphere_ms = 4,
               .groove_ms = 5,
               .frame_ms = 6,
               .total_ms = 21};
  return r;
}

class ScanArtifactTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char dir[] = "/tmp/scan_artifact_test-XXXXXX";
    ASSERT_NE(::mkdtemp(dir), nullptr);
    dir_ = dir;
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Path() const { return dir_ + "/scan.json"; }
  absl::StatusOr<ScanArtifact> ReadText(const std::string& text) {
    std::ofstream(Path(), std::ios::binary | std::ios::trunc) << text;
    return ReadScanArtifact(Path());
  }
  std::string dir_;
};

TEST_F(ScanArtifactTest, RoundTrip) {
  const ScanResult r = Example();
  ASSERT_TRUE(WriteScanArtifact(Path(), r, "size5", {{"input", {{"path", "ball.ply"}}}}).ok());
  const absl::StatusOr<ScanArtifact> a = ReadScanArtifact(Path());
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_FALSE(a->schema_inferred);
  EXPECT_EQ(a->recipe, "size5");
  EXPECT_EQ(a->extra, nlohmann::json({{"input", {{"path", "ball.ply"}}}}));
  const ScanResult& b = a->result;
  EXPECT_EQ(b.units_detected, Units::kMetres);
  EXPECT_EQ(b.scale_to_mm, 1000);
  EXPECT_EQ(b.units_reason, r.units_reason);
  EXPECT_EQ(b.sphere.center, r.sphere.center);
  EXPECT_EQ(b.sphere.radius_mm, r.sphere.radius_mm);
  EXPECT_EQ(b.sphere.inlier_ratio, r.sphere.inlier_ratio);
  EXPECT_EQ(b.sphere.rms_residual_mm, r.sphere.rms_residual_mm);
  EXPECT_EQ(b.sphere.ransac_iterations, r.sphere.ransac_iterations);
  EXPECT_EQ(b.sphere.ransac_center, r.sphere.ransac_center);
  EXPECT_EQ(b.sphere.ransac_radius_mm, r.sphere.ransac_radius_mm);
  EXPECT_EQ(b.sphere.refined_points, r.sphere.refined_points);
  EXPECT_TRUE(b.T_S_B.isApprox(r.T_S_B, 1e-12));
  EXPECT_EQ(b.frame.chosen.method, FrameMethod::kRings);
  EXPECT_TRUE(b.frame.chosen.R_S_B.isApprox(r.T_S_B.linear(), 1e-12));
  EXPECT_EQ(b.frame.chosen.residual_mm, 0.4);
  EXPECT_EQ(b.frame.rings.ring_points[1], 850u);
  EXPECT_TRUE(b.frame.rings.valid);
  EXPECT_FALSE(b.frame.pca.valid);
  EXPECT_TRUE(std::isinf(b.frame.pca.residual_mm));  // stored as null
  EXPECT_TRUE(b.frame.pca.R_S_B.col(0).isApprox(r.frame.pca.R_S_B.col(0), 1e-12));
  EXPECT_EQ(b.frame.ring_angle_deg, 89.5);
  EXPECT_EQ(b.counts.input, r.counts.input);
  EXPECT_EQ(b.counts.dense_groove_points, r.counts.dense_groove_points);
  EXPECT_EQ(b.counts.groove_clusters, r.counts.groove_clusters);
  EXPECT_EQ(b.timings.frame_ms, 6);
  EXPECT_EQ(b.timings.total_ms, 21);
  // Written again, the same document.
  EXPECT_EQ(ScanArtifactJson(b, a->recipe, a->extra), ScanArtifactJson(r, "size5", a->extra));
}

TEST_F(ScanArtifactTest, ContractMembersWinOverExtra) {
  const nlohmann::json j = ScanArtifactJson(Example(), "size6", {{"recipe", "x"}, {"id", 1}});
  EXPECT_EQ(j["recipe"], "size6");
  EXPECT_EQ(j["schema"], kScanSchema);
  EXPECT_EQ(j["id"], 1);
}

TEST_F(ScanArtifactTest, UnknownSchemaIsRefused) {
  nlohmann::json j = ScanArtifactJson(Example(), "size5", {});
  j["schema"] = "inkcell.scan/2";
  const absl::Status s = ReadText(j.dump()).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("inkcell.scan/2"));
  j["schema"] = 1;
  EXPECT_THAT(ReadText(j.dump()).status().message(), HasSubstr("'schema' must be a string"));
}

TEST_F(ScanArtifactTest, FileWithoutSchemaReadsAsVersionOne) {
  nlohmann::json j = ScanArtifactJson(Example(), "size5", {});
  j.erase("schema");
  const absl::StatusOr<ScanArtifact> a = ReadText(j.dump());
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_TRUE(a->schema_inferred);
  EXPECT_EQ(a->result.sphere.radius_mm, 110.2);
}

TEST_F(ScanArtifactTest, EveryMissingOrMistypedMemberIsNamed) {
  const nlohmann::json good = ScanArtifactJson(Example(), "size5", {});
  // Each member of the contract, top level and nested, removed and then given a string.
  std::vector<nlohmann::json::json_pointer> members;
  for (const auto& [key, value] : good.items()) {
    if (key == "schema") continue;
    members.emplace_back("/" + key);
    if (value.is_object()) {
      for (const auto& [inner, v] : value.items()) {
        members.emplace_back("/" + key + "/" + inner);
        if (v.is_object()) {
          for (const auto& [leaf, unused] : v.items()) {
            members.emplace_back("/" + key + "/" + inner + "/" + leaf);
          }
        }
      }
    }
  }
  ASSERT_GT(members.size(), 40u);
  for (const auto& p : members) {
    std::string name = p.to_string().substr(1);
    std::replace(name.begin(), name.end(), '/', '.');
    nlohmann::json missing = good;
    missing[p.parent_pointer()].erase(p.back());
    absl::Status s = ReadText(missing.dump()).status();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << name;
    EXPECT_THAT(s.message(), HasSubstr("'" + name + "' is missing")) << name;
    if (good[p].is_string() && name != "units_detected" && name.find("method") == name.npos) {
      continue;  // free text: any string will do
    }
    nlohmann::json mistyped = good;
    mistyped[p] = "wrong";
    s = ReadText(mistyped.dump()).status();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << name;
    EXPECT_THAT(s.message(), HasSubstr(name)) << name << ": " << s;
  }
}

TEST_F(ScanArtifactTest, NotJsonAndNoFile) {
  EXPECT_EQ(ReadText("[1, 2").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ReadScanArtifact(dir_ + "/none.json").status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace inkcell::scan
