// Where the motion service gets its plans: an interface, so the motion service knows what it
// needs of a plan (the planning stage's contract, plan_artifact.h) and nothing of how or where
// the planning service keeps it. The cell's implementation reads the planning service's store
// (stored_plan_source.h); tests can hand in plans directly (MotionServiceOptions::plans).
//
//   StoredPlanSource plans("/var/lib/inkcell");                  // the planning --data-dir
//   absl::StatusOr<planning::PlanArtifact> p = plans.Load("pl-0123...");  // curves in S, mm
#pragma once

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "services/planning/core/plan_artifact.h"

namespace inkcell::motion_server {

class PlanSource {
 public:
  virtual ~PlanSource() = default;
  /// The plan `plan_id`: INVALID_ARGUMENT naming plan_id for a malformed id, NOT_FOUND when
  /// there is no such plan, the plan reader's codes (INVALID_ARGUMENT, DATA_LOSS) for a damaged
  /// one. Thread-safe.
  virtual absl::StatusOr<planning::PlanArtifact> Load(absl::string_view plan_id) const = 0;
};

}  // namespace inkcell::motion_server
