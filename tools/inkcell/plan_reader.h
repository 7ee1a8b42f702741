// Forwarding header: plan.json's reader is the planning stage's, services/planning/core/
// plan_artifact.h. Kept only until the motion server includes that header directly; new code
// includes plan_artifact.h.
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "services/planning/core/plan_artifact.h"

namespace inkcell::cli {

using PlanFile = planning::PlanArtifact;
using ReadPlanOptions = planning::ReadPlanOptions;

/// planning::ReadPlanArtifact.
inline absl::StatusOr<PlanFile> ReadPlanFile(const std::string& path,
                                             const ReadPlanOptions& options = {}) {
  return planning::ReadPlanArtifact(path, options);
}

}  // namespace inkcell::cli
