// The names of the stop reasons and row phases: what the reports and feedback.csv's status column
// say, one distinct name each.
#include "services/motion/ethercat/execution_result.h"

#include <set>
#include <string>

#include "gtest/gtest.h"

namespace inkcell::ethercat {
namespace {

TEST(ExecutionResultTest, StopReasonNames) {
  EXPECT_STREQ(StopReasonName(StopReason::kNone), "completed");
  EXPECT_STREQ(StopReasonName(StopReason::kClientStop), "client stop");
  EXPECT_STREQ(StopReasonName(StopReason::kEstop), "e-stop");
  EXPECT_STREQ(StopReasonName(StopReason::kDriveFault), "drive fault");
  EXPECT_STREQ(StopReasonName(StopReason::kFollowingError), "following error");
  EXPECT_STREQ(StopReasonName(StopReason::kWkcError), "working counter error");
  EXPECT_STREQ(StopReasonName(StopReason::kLostFrame), "lost frame");
  EXPECT_STREQ(StopReasonName(StopReason::kSlaveLeftOp), "slave left OP");
  EXPECT_STREQ(StopReasonName(StopReason::kCycleOverrun), "cycle overrun");
  EXPECT_STREQ(StopReasonName(StopReason::kLinkError), "link error");
  EXPECT_STREQ(StopReasonName(static_cast<StopReason>(200)), "unknown");
  std::set<std::string> names;
  for (int r = 0; r <= static_cast<int>(StopReason::kLinkError); ++r) {
    names.insert(StopReasonName(static_cast<StopReason>(r)));
  }
  EXPECT_EQ(names.size(), 10u);
}

TEST(ExecutionResultTest, RowPhaseNames) {
  EXPECT_STREQ(RowPhaseName(RowPhase::kMove), "move");
  EXPECT_STREQ(RowPhaseName(RowPhase::kRun), "run");
  EXPECT_STREQ(RowPhaseName(RowPhase::kSettle), "settle");
  EXPECT_STREQ(RowPhaseName(RowPhase::kStop), "stop");
  EXPECT_STREQ(RowPhaseName(RowPhase::kDisable), "disable");
  EXPECT_STREQ(RowPhaseName(static_cast<RowPhase>(9)), "unknown");
}

}  // namespace
}  // namespace inkcell::ethercat
