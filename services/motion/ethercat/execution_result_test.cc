// The names of the stop reasons and row phases: what the reports and feedback.csv's status column
// say, one distinct name each.
#include "services/motion/ethercat/execution_result.h"

#include <iterator>
#include <set>
#include <string>
#include <utility>

#include "gtest/gtest.h"

namespace inkcell::ethercat {
namespace {

TEST(ExecutionResultTest, StopReasonNames) {
  const std::pair<StopReason, const char*> names[] = {
      {StopReason::kNone, "completed"},
      {StopReason::kClientStop, "client stop"},
      {StopReason::kEstop, "e-stop"},
      {StopReason::kDriveFault, "drive fault"},
      {StopReason::kFollowingError, "following error"},
      {StopReason::kWkcError, "working counter error"},
      {StopReason::kLostFrame, "lost frame"},
      {StopReason::kSlaveLeftOp, "slave left OP"},
      {StopReason::kCycleOverrun, "cycle overrun"},
      {StopReason::kLinkError, "link error"},
      {static_cast<StopReason>(200), "unknown"},
  };
  std::set<std::string> distinct;
  for (const auto& [reason, name] : names) {
    EXPECT_STREQ(StopReasonName(reason), name);
    distinct.insert(StopReasonName(reason));
  }
  EXPECT_EQ(distinct.size(), std::size(names));
}

TEST(ExecutionResultTest, RowPhaseNames) {
  const std::pair<RowPhase, const char*> names[] = {
      {RowPhase::kMove, "move"},       {RowPhase::kRun, "run"},
      {RowPhase::kSettle, "settle"},   {RowPhase::kStop, "stop"},
      {RowPhase::kDisable, "disable"}, {static_cast<RowPhase>(9), "unknown"},
  };
  for (const auto& [phase, name] : names) EXPECT_STREQ(RowPhaseName(phase), name);
}

}  // namespace
}  // namespace inkcell::ethercat
