// The cell's PlanSource: plans read from the planning service's data directory (one cell shares
// a volume; plan_store.h has the layout). The one place the motion service meets the planning
// service's storage.
//
//   StoredPlanSource plans(options.plan_data);
//   INKCELL_ASSIGN_OR_RETURN(planning::PlanArtifact plan, plans.Load(request.plan_id()));
#pragma once

#include <string>

#include "services/motion/server/plan_source.h"

namespace inkcell::motion_server {

class StoredPlanSource final : public PlanSource {
 public:
  /// `plan_data_dir`: the planning service's --data-dir.
  explicit StoredPlanSource(std::string plan_data_dir) : dir_(std::move(plan_data_dir)) {}
  /// planning_server::LoadStoredPlan's codes.
  absl::StatusOr<planning::PlanArtifact> Load(absl::string_view plan_id) const override;

 private:
  const std::string dir_;
};

}  // namespace inkcell::motion_server
