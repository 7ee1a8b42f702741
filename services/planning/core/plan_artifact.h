// plan.json, the planning stage's file contract: written by `inkcell plan` and the planning
// service, read by `inkcell trajectory`, `inkcell render` and the motion service. One writer and
// one reader, so they cannot drift.
//
//   {"schema": "inkcell.plan/1", "units": "mm", "frame": "scan",
//    "sphere": {center, radius}, "T_S_B": [[4x4]], "slicer": "conical",
//    ["T_W_S": [[4x4]], "calibration": {rms_mm, residual_mm, rejected}],   with a calibration
//    "curves": [{name, closed, length_mm, path_points, points, normals, tangents, poses_B,
//                [poses_W]}],
//    "transitions": [{from, to, kind, length_mm, points, normals, speed_factor}],
//    "coverage": {fraction, covered_length_mm, uncovered_length_mm, min_plan_coverage,
//                 uncovered [] {kind, length_mm, start/end/centre in B and S},
//                 detached [] (the same fields: valleys apart from the network, not counted)},
//    "complete": true|false, ["incomplete_reason": "..."], "junctions": [] {position_B,
//    position_S, grooves, resolution}, "stats": {...}, "timings_ms": {...},
//    ...the writer's own members (plan_id, recipe, input), kept as they are}
//
// Points in the scan frame S, mm, at the pen contact point, in ink order; normals outward (the
// pen axis is −normal); tool poses [x, y, z, qw, qx, qy, qz] in B ("poses_B") and, calibrated,
// in the robot frame W ("poses_W"), tool z along the pen, tool x along the ink direction.
// "complete": false means the plan's self-check failed: it must not be inked.
//
// Reading refuses an unknown "schema" and a missing or wrongly typed member it reads, naming it;
// nothing takes a default (T_W_S is absent for an uncalibrated plan, which is not a default).
// Files without "schema" were written before the field existed; every such file the product
// wrote has the version-1 layout, so it is read as inkcell.plan/1 (strictly) and
// PlanArtifact::schema_inferred says so, for the caller to note.
//
//   nlohmann::json j = planning::PlanArtifactJson(scan, plan, std::nullopt, 0.99);
//   INKCELL_RETURN_IF_ERROR(planning::WritePlanArtifact("plan.json", j));
//   INKCELL_ASSIGN_OR_RETURN(planning::PlanArtifact p, planning::ReadPlanArtifact("plan.json"));
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "Eigen/Geometry"
#include "absl/status/statusor.h"
#include "nlohmann/json.hpp"
#include "services/planning/core/hand_eye.h"
#include "services/planning/core/plan.h"

namespace inkcell::planning {

struct PlanResult;

/// The version this build writes and the only one it reads.
inline constexpr char kPlanSchema[] = "inkcell.plan/1";

/// What plan.json records of the scan the plan was made from.
struct PlanScan {
  Eigen::Vector3d center_S = Eigen::Vector3d::Zero();  ///< fitted sphere centre in S, mm
  double radius_mm = 0;
  Eigen::Isometry3d T_S_B = Eigen::Isometry3d::Identity();
  double scan_total_ms = 0;  ///< the scan stage's wall time, for timings_ms.scan_total
};

/// plan.json's document (the writer's members can be added before WritePlanArtifact).
/// `min_plan_coverage` is the minimum the plan was judged by.
nlohmann::json PlanArtifactJson(const PlanScan& scan, const PlanResult& plan,
                                const std::optional<HandEyeResult>& calibration,
                                double min_plan_coverage);

/// Writes a PlanArtifactJson document atomically. INVALID_ARGUMENT when `plan` does not carry
/// this build's schema (it was not made by PlanArtifactJson).
absl::Status WritePlanArtifact(const std::string& path, const nlohmann::json& plan);

/// plan.json read back: curves and transitions in the scan frame S (mm).
struct PlanArtifact {
  std::vector<InkCurve> curves;
  std::vector<Transition> transitions;
  Eigen::Isometry3d T_S_B = Eigen::Isometry3d::Identity();
  std::optional<Eigen::Isometry3d> T_W_S;  ///< present when the plan was calibrated
  double radius_mm = 0;
  /// The planner's self-check ("complete"); false only with ReadPlanOptions::allow_incomplete.
  bool complete = true;
  std::string incomplete_reason;  ///< why, when !complete
  bool schema_inferred = false;   ///< the file had no "schema" (written before versioning)
};

struct ReadPlanOptions {
  /// Accept a plan whose self-check failed ("complete": false). Only for readers that never move
  /// the robot (e.g. rendering what the plan would ink, for diagnosis).
  bool allow_incomplete = false;
};

/// INVALID_ARGUMENT naming the member for an unknown schema and for anything missing, mistyped,
/// non-finite or inconsistent (one normal and tangent per point, one speed factor in (0, 1] per
/// transition point, one transition fewer than curves); FAILED_PRECONDITION for an incomplete
/// plan ("complete": false: it must not be inked) unless `options.allow_incomplete`, checked
/// before the rest so an incomplete plan is refused whatever else is in it.
absl::StatusOr<PlanArtifact> PlanArtifactFromJson(const nlohmann::json& j,
                                                  const ReadPlanOptions& options = {});

/// Reads plan.json: NOT_FOUND for a missing file, INVALID_ARGUMENT "'<path>' ..." when it is not
/// JSON, otherwise as PlanArtifactFromJson.
absl::StatusOr<PlanArtifact> ReadPlanArtifact(const std::string& path,
                                              const ReadPlanOptions& options = {});

}  // namespace inkcell::planning
