// The life of one ball in the cell (DESIGN.md §1, §8): the job states, which transitions are
// legal, and which states are terminal. Pure C++, no storage.
//
//   REGISTERED → SCANNED → PLANNED → EXECUTING → EXECUTED → INSPECTED → PASSED | REJECTED
//   any non-terminal → FAILED | CANCELLED (but EXECUTING cannot be cancelled: it is stopped,
//   and ends FAILED or IN_DOUBT); EXECUTING → IN_DOUBT (found mid-execution after a restart);
//   IN_DOUBT → EXECUTED (operator: the ball was inked) | FAILED (operator: not inked / scrap).
//
//   if (!IsLegalTransition(JobState::kPlanned, JobState::kExecuting)) ...
#pragma once

#include <optional>
#include <string>

#include "absl/strings/string_view.h"

namespace inkcell::job {

enum class JobState {
  kRegistered,
  kScanned,
  kPlanned,
  kExecuting,
  kExecuted,
  kInspected,
  kPassed,
  kRejected,
  kFailed,
  kCancelled,
  kInDoubt,
};

/// Upper-case name as in the API ("REGISTERED", "IN_DOUBT", ...).
const char* JobStateName(JobState s);
/// Inverse of JobStateName; nullopt for an unknown name.
std::optional<JobState> JobStateFromName(absl::string_view name);

/// PASSED, REJECTED, FAILED and CANCELLED: nothing happens to the job any more.
bool IsTerminal(JobState s);

/// Whether `from → to` is a transition the cell may make (see the diagram above).
bool IsLegalTransition(JobState from, JobState to);

/// The state a job goes to when its next stage succeeds: SCANNED after REGISTERED, ...,
/// INSPECTED after EXECUTED; nullopt for INSPECTED (the verdict decides PASSED/REJECTED),
/// terminal states and IN_DOUBT.
std::optional<JobState> NextStageState(JobState s);

}  // namespace inkcell::job
