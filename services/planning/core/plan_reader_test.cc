// plan.json reader on hostile input: a field of the wrong JSON type is INVALID_ARGUMENT, never an
// uncaught nlohmann::json exception (which aborts the CLI and the motion daemon). The inputs are
// the ones the plan fuzzer found (fuzz/corpus/plan_fuzzer/regression-*.json).
#include "tools/inkcell/plan_reader.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "gtest/gtest.h"

namespace inkcell::cli {
namespace {

class PlanReaderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char dir[] = "/tmp/plan_reader_test-XXXXXX";
    ASSERT_NE(::mkdtemp(dir), nullptr);
    dir_ = dir;
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  absl::StatusOr<PlanFile> Read(const std::string& text) {
    const std::string path = dir_ + "/plan.json";
    std::ofstream(path, std::ios::binary) << text;
    return ReadPlanFile(path, {.allow_incomplete = true});
  }
  std::string dir_;
};

constexpr char kTsb[] = R"("T_S_B": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])";

TEST_F(PlanReaderTest, FieldsOfTheWrongJsonTypeAreInvalidArgumentNotAnException) {
  const std::string head = std::string(R"({"units": "mm", "frame": "scan", )") + kTsb + ", ";
  const std::string curve =
      R"("points": [[1, 0, 0], [0, 1, 0]], "normals": [[1, 0, 0], [0, 1, 0]])";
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
    absl::StatusOr<PlanFile> plan;
    EXPECT_NO_THROW(plan = Read(text)) << text;
    EXPECT_EQ(plan.status().code(), absl::StatusCode::kInvalidArgument) << text << "\n"
                                                                        << plan.status();
  }
}

}  // namespace
}  // namespace inkcell::cli
