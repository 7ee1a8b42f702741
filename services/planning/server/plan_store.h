// The planning service's storage and request flow, without gRPC (planning_service.h translates
// protos). It gets processed scans from a ScanSource (scan_source.h; in the cell the scan
// service's store, stored_scan_source.h) and writes under its own directory:
//
//   DIR/plans/<plan_id>/plan.json     the planning stage's contract (plan_artifact.h: curves in
//                                     the scan frame S, poses_B, transitions, stats) plus
//                                     plan_id, scan_result_id, recipe
//   DIR/plans/<plan_id>/preview.png   the unwrapped-ball preview (preview.h)
//
// plan_id = "pl-" + 32 hex of SHA-256(scan_result_id, the recipe's values): a repeat returns the
// stored plan
// without planning again. Result directories are built under a temporary name and renamed.
//
//   inkcell::planning_server::PlanStoreOptions o{.data_dir = "/var/lib/inkcell",
//                                                .scan_data_dir = "/var/lib/inkcell"};
//   inkcell::planning_server::StoredScanSource scans(o.scan_data_dir);
//   auto plan = inkcell::planning_server::PlanPath(o, scans, {.scan_result_id = "sr-..."});
#pragma once

#include <optional>
#include <string>

#include "Eigen/Geometry"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/recipe.h"
#include "nlohmann/json.hpp"
#include "services/planning/core/plan_artifact.h"
#include "services/planning/server/scan_source.h"

namespace inkcell::planning_server {

struct PlanStoreOptions {
  std::string data_dir;  ///< where plans go (DIR/plans); required
  /// The scan service's --data-dir; required. Only the service's wiring reads it (it makes the
  /// StoredScanSource); PlanPath takes its scans from the ScanSource it is given.
  std::string scan_data_dir;
  /// INVALID_ARGUMENT naming the flag (--data-dir, --scan-data).
  absl::Status Validate() const;
};

/// Creates DIR/plans.
absl::Status PreparePlanDataDir(const PlanStoreOptions& options);

struct PlanRequest {
  std::string scan_result_id;
  std::string recipe;  ///< built-in recipe name; "" = the one the scan was processed with
  /// The recipe's values (a job's stored recipe); used instead of `recipe` when set.
  std::optional<Recipe> recipe_values;
};

struct PlanOutcome {
  std::string plan_id;
  std::string dir;                                          ///< DIR/plans/<plan_id>
  nlohmann::json plan;                                      ///< the stored plan.json
  Eigen::Isometry3d T_S_B = Eigen::Isometry3d::Identity();  ///< of the scan, from plan.json
  bool reused = false;    ///< true: the stored plan was returned, nothing was planned
  double compute_ms = 0;  ///< planning + preview + write, 0 when reused
};

/// Plans `request.scan_result_id` from `scans`. INVALID_ARGUMENT naming scan_result_id
/// (malformed), recipe (unknown) or recipe_values.<field> (out of its bounds, common/recipe.h);
/// NOT_FOUND for a scan result `scans` does not have (ScanSource::Load's codes pass through); the
/// planning stage's errors (FAILED_PRECONDITION when no groove curve can be formed) pass through.
/// An incomplete plan (its self-check failed, planning::PlanResult::complete) is
/// FAILED_PRECONDITION "plan is incomplete: <the reason, with the largest uncovered stretch in B
/// and S>" and nothing is stored, so a repeat fails the same way.
absl::StatusOr<PlanOutcome> PlanPath(const PlanStoreOptions& options, const ScanSource& scans,
                                     const PlanRequest& request);

/// The stored plan `plan_id` under `data_dir` (the planning service's --data-dir), read with
/// planning::ReadPlanArtifact: INVALID_ARGUMENT naming plan_id for a malformed id, NOT_FOUND
/// "plan_id: no plan '<id>' in <data_dir>", the reader's codes for a damaged plan.json.
absl::StatusOr<planning::PlanArtifact> LoadStoredPlan(const std::string& data_dir,
                                                      absl::string_view plan_id);

}  // namespace inkcell::planning_server
