#include "services/motion/execution/trajectory_store.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <limits>

#include "gtest/gtest.h"

namespace inkcell::motion_exec {
namespace {

namespace fs = std::filesystem;

TEST(TrajectoryStore, RequestChecks) {
  EXPECT_TRUE(TrajectoryStore::CheckRequest({.plan_id = "P-1"}).ok());
  EXPECT_TRUE(TrajectoryStore::CheckRequest({.plan_id = "P-1", .ink_speed_mm_s = 1000}).ok());
  for (double v : {0.5, 1000.5, -1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    const absl::Status s = TrajectoryStore::CheckRequest({.plan_id = "P-1", .ink_speed_mm_s = v});
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << v;
    EXPECT_NE(s.message().find("ink_speed_mm_s"), absl::string_view::npos) << s;
  }
  for (const char* id : {"", ".", "..", "a/b", "P 1"}) {
    const absl::Status s = TrajectoryStore::CheckRequest({.plan_id = id});
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << id;
    EXPECT_NE(s.message().find("plan_id"), absl::string_view::npos) << s;
  }
  EXPECT_EQ(TrajectoryStore::CheckId("plan_id", std::string(129, 'a')).code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(TrajectoryStore, StoresWhatItReadsBackAndPlansOnlyOnce) {
  const fs::path dir = fs::temp_directory_path() / ("inkcell_tstore_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const motion::Cell cell = motion::DefaultCell();
  absl::StatusOr<std::unique_ptr<TrajectoryStore>> store =
      TrajectoryStore::Open({.dir = dir.string()}, cell);
  ASSERT_TRUE(store.ok()) << store.status();
  EXPECT_EQ((*store)->Load("T-none").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ((*store)->Load("../x").status().code(), absl::StatusCode::kInvalidArgument);
  int reads = 0;
  auto failing = [&]() -> absl::StatusOr<motion::MotionInput> {
    ++reads;
    return absl::DataLossError("plan.json: cut short");
  };
  EXPECT_EQ((*store)->GetOrPlan({.plan_id = "P-1"}, failing).status().code(),
            absl::StatusCode::kDataLoss);
  EXPECT_EQ(reads, 1);
  EXPECT_EQ((*store)->GetOrPlan({.plan_id = "P 1"}, failing).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(reads, 1);  // a bad request never reads its plan
  EXPECT_EQ(TrajectoryStore::Open({.dir = dir.string(), .cycle_ms = 0}, cell).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(TrajectoryStore::Open({.dir = ""}, cell).status().code(),
            absl::StatusCode::kInvalidArgument);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace inkcell::motion_exec
