// Reads plan.json (the planning stage's file contract, see reports.h) back into planning types,
// for the stages downstream of planning.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "Eigen/Geometry"
#include "absl/status/statusor.h"
#include "services/planning/core/plan.h"

namespace inkcell::cli {

/// A plan as written by `inkcell plan`: curves and transitions in the scan frame S (mm).
struct PlanFile {
  std::vector<planning::InkCurve> curves;
  std::vector<planning::Transition> transitions;
  Eigen::Isometry3d T_S_B = Eigen::Isometry3d::Identity();
  std::optional<Eigen::Isometry3d> T_W_S;  ///< present when the plan was calibrated
  double radius_mm = 0;
  /// The planner's self-check ("complete"); false only with ReadPlanOptions::allow_incomplete.
  bool complete = true;
  std::string incomplete_reason;  ///< why, when !complete
};

struct ReadPlanOptions {
  /// Accept a plan whose self-check failed ("complete": false). Only for readers that never move
  /// the robot (e.g. rendering what the plan would ink, for diagnosis).
  bool allow_incomplete = false;
};

/// INVALID_ARGUMENT naming the field for anything missing, mistyped, non-finite or inconsistent
/// (normals per point, speed factors per transition point in (0, 1]); NOT_FOUND for a missing
/// file; FAILED_PRECONDITION for an incomplete plan ("complete": false: it must not be inked)
/// unless `options.allow_incomplete`.
absl::StatusOr<PlanFile> ReadPlanFile(const std::string& path, const ReadPlanOptions& options = {});

}  // namespace inkcell::cli
