// JSON documents written by the `inkcell` commands (the file contracts of scan.json, plan.json).
#pragma once

#include "nlohmann/json.hpp"
#include "services/scan/core/scan_stage.h"

namespace inkcell::cli {

/// scan.json: {"units":"mm","frame":"scan","sphere":{...},"T_S_B":[[4x4]],"frame_fit":{...},
/// "counts":{...},"timings_ms":{...},"units_detected":"mm|m","units_reason":"..."}
nlohmann::json ScanReport(const scan::ScanResult& r);

}  // namespace inkcell::cli

#include <optional>

#include "services/planning/core/hand_eye.h"
#include "services/planning/core/planner.h"

namespace inkcell::cli {

/// plan.json: the planning stage's file contract. Points in the scan frame S, mm, at the pen
/// contact point, in ink order; normals outward (the pen axis is −normal); per-point tool poses
/// in the ball frame B ("poses_B") and, with a calibration, T_W_S and the poses in the robot
/// frame W ("poses_W"), each [x, y, z, qw, qx, qy, qz] (tool z along the pen, tool x along the
/// ink direction). The self-check: "coverage" {fraction, covered_length_mm, uncovered_length_mm,
/// min_plan_coverage, uncovered[] {kind, length_mm, start/end/centre in B and S}}, "complete"
/// (false: must not be inked; then "incomplete_reason" says why) and "junctions" [] {position_B,
/// position_S, grooves, resolution}. `min_plan_coverage` is the minimum the plan was judged by.
nlohmann::json PlanReport(const scan::ScanResult& scan, const planning::PlanResult& plan,
                          const std::optional<planning::HandEyeResult>& calibration,
                          double min_plan_coverage);

}  // namespace inkcell::cli
