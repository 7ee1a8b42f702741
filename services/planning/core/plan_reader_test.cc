// plan.json reader (plan_artifact.h) on hostile input: a field of the wrong JSON type is
// INVALID_ARGUMENT, never an uncaught nlohmann::json exception (which aborts the CLI and the motion
// daemon). The inputs are the ones the plan fuzzer found (fuzz/corpus/plan_fuzzer/regression-*).
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "gtest/gtest.h"
#include "services/planning/core/plan_artifact.h"

namespace inkcell::planning {
namespace {

class PlanReaderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char dir[] = "/tmp/plan_reader_test-XXXXXX";
    ASSERT_NE(::mkdtemp(dir), nullptr);
    dir_ = dir;
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  absl::StatusOr<PlanArtifact> Read(const std::string& text) {
    const std::string path = dir_ + "/plan.json";
    std::ofstream(path, std::ios::binary) << text;
    return ReadPlanArtifact(path, {.allow_incomplete = true});
  }
  std::string dir_;
};

constexpr char kTsb[] = R"("T_S_B": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])";

TEST_F(PlanReaderTest, FieldsOfTheWrongJsonTypeAreInvalidArgumentNotAnException) {
  const std::string head =
      std::string(
          R"({"schema": "inkcell.plan/1", "units": "mm", "frame": "scan", "complete": true, )") +
      R"("sphere": {"radius": 110}, )" + kTsb + ", ";
  const std::string curve =
      R"("points": [[1, 0, 0], [0, 1, 0]], "normals": [[1, 0, 0], [0, 1, 0]], )"
      R"("tangents": [[0, 1, 0], [1, 0, 0]])";
  const std::string cases[] = {
      R"({"units": 5, "frame": "scan"})",
      R"({"units": "mm", "frame": ["scan"]})",
      head + R"("curves": [[1]]})",
      head + R"("curves": [{"name": 7, )" + curve + "}]}",
      head + R"("curves": [{"closed": "yes", )" + curve + "}]}",
      head + R"("curves": [{"length_mm": "long", )" + curve + "}]}",
      head + R"("curves": [{)" + curve + R"(}, {)" + curve + R"(}], "transitions": [3]})",
      head + R"("curves": [{)" + curve + R"(}, {)" + curve +
          R"(}], "transitions": [{"from": 1, "points": [], "normals": [], "speed_factor": []}]})",
  };
  for (const std::string& text : cases) {
    absl::StatusOr<PlanArtifact> plan;
    EXPECT_NO_THROW(plan = Read(text)) << text;
    EXPECT_EQ(plan.status().code(), absl::StatusCode::kInvalidArgument) << text << "\n"
                                                                        << plan.status();
  }
}

// The plan fuzzer's seeds are whole version-1 plans, so the fuzzer starts past the checks.
TEST(PlanFuzzerSeedsTest, ReadAsPlans) {
  const std::string dir = std::string(INKCELL_SOURCE_DIR) + "/fuzz/corpus/plan_fuzzer/";
  const absl::StatusOr<PlanArtifact> two = ReadPlanArtifact(dir + "two_curves.json");
  ASSERT_TRUE(two.ok()) << two.status();
  EXPECT_EQ(two->curves.size(), 2u);
  EXPECT_TRUE(two->T_W_S.has_value());
  EXPECT_EQ(ReadPlanArtifact(dir + "incomplete.json").status().code(),
            absl::StatusCode::kFailedPrecondition);
  const absl::StatusOr<PlanArtifact> incomplete =
      ReadPlanArtifact(dir + "incomplete.json", {.allow_incomplete = true});
  ASSERT_TRUE(incomplete.ok()) << incomplete.status();
  EXPECT_EQ(incomplete->incomplete_reason, "an uncovered stretch of 40 mm");
}

}  // namespace
}  // namespace inkcell::planning
