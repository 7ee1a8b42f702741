#include "services/motion/server/stored_plan_source.h"

#include "services/planning/server/plan_store.h"

namespace inkcell::motion_server {

absl::StatusOr<planning::PlanArtifact> StoredPlanSource::Load(absl::string_view plan_id) const {
  return planning_server::LoadStoredPlan(dir_, plan_id);
}

}  // namespace inkcell::motion_server
