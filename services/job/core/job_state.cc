#include "services/job/core/job_state.h"

namespace inkcell::job {

namespace {
constexpr struct {
  JobState state;
  const char* name;
} kNames[] = {
    {JobState::kRegistered, "REGISTERED"}, {JobState::kScanned, "SCANNED"},
    {JobState::kPlanned, "PLANNED"},       {JobState::kExecuting, "EXECUTING"},
    {JobState::kExecuted, "EXECUTED"},     {JobState::kInspected, "INSPECTED"},
    {JobState::kPassed, "PASSED"},         {JobState::kRejected, "REJECTED"},
    {JobState::kFailed, "FAILED"},         {JobState::kCancelled, "CANCELLED"},
    {JobState::kInDoubt, "IN_DOUBT"},
};
}  // namespace

const char* JobStateName(JobState s) {
  for (const auto& n : kNames) {
    if (n.state == s) return n.name;
  }
  return "UNKNOWN";
}

std::optional<JobState> JobStateFromName(absl::string_view name) {
  for (const auto& n : kNames) {
    if (name == n.name) return n.state;
  }
  return std::nullopt;
}

bool IsTerminal(JobState s) {
  return s == JobState::kPassed || s == JobState::kRejected || s == JobState::kFailed ||
         s == JobState::kCancelled;
}

std::optional<JobState> NextStageState(JobState s) {
  switch (s) {
    case JobState::kRegistered:
      return JobState::kScanned;
    case JobState::kScanned:
      return JobState::kPlanned;
    case JobState::kPlanned:
      return JobState::kExecuting;
    case JobState::kExecuting:
      return JobState::kExecuted;
    case JobState::kExecuted:
      return JobState::kInspected;
    default:
      return std::nullopt;
  }
}

bool IsLegalTransition(JobState from, JobState to) {
  if (IsTerminal(from) || from == to) return false;
  if (NextStageState(from) == to) return true;
  switch (from) {
    case JobState::kInspected:
      return to == JobState::kPassed || to == JobState::kRejected || to == JobState::kFailed;
    case JobState::kExecuting:
      // A running execution is stopped, never cancelled: it ends FAILED (stopped, the ball is
      // known not to be finished) or IN_DOUBT (nobody knows how far it got).
      return to == JobState::kFailed || to == JobState::kInDoubt;
    case JobState::kInDoubt:
      return to == JobState::kExecuted || to == JobState::kFailed;
    default:
      return to == JobState::kFailed || to == JobState::kCancelled;
  }
}

}  // namespace inkcell::job
