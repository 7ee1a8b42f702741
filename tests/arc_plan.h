// A small complete plan.json for the motion tests: a 216 mm arc on a 108 mm groove radius, with
// the ball where the default cell's gripper holds it (so the holder check passes), written as the
// planning service stores it.
//
//   ASSERT_TRUE(inkcell::testing::WriteArcPlan(dir / "plan.json").ok());
#pragma once

#include <filesystem>

#include "absl/status/status.h"
#include "nlohmann/json.hpp"
#include "services/planning/core/planner.h"
#include "services/scan/core/scan_stage.h"

namespace inkcell::testing {

/// The arc: 101 points from (108, 0, 0) towards +Z in the y = 0 plane of frame B, 216 mm: with
/// B's axes the scanner's, a great circle about the default cell's gripper axis (W y = −B y), so
/// no point of it is under the gripper's cups.
planning::InkCurve ArcCurve();

/// Writes the plan to `plan_json`, creating its directory.
absl::Status WriteArcPlan(const std::filesystem::path& plan_json);

/// plan.json (plan_artifact.h) of `plan` made on `scan`, judged by min_plan_coverage 0.99.
nlohmann::json PlanJson(const scan::ScanResult& scan, const planning::PlanResult& plan);

}  // namespace inkcell::testing
