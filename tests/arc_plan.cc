#include "tests/arc_plan.h"

#include <cmath>
#include <optional>
#include <system_error>

#include "services/motion/core/cell.h"
#include "services/planning/core/plan.h"
#include "services/planning/core/plan_artifact.h"
#include "services/scan/core/scan_stage.h"

namespace inkcell::testing {

nlohmann::json PlanJson(const scan::ScanResult& scan, const planning::PlanResult& plan) {
  const planning::PlanScan s{.center_S = scan.sphere.center,
                             .radius_mm = scan.sphere.radius_mm,
                             .T_S_B = scan.T_S_B,
                             .scan_total_ms = scan.timings.total_ms};
  return planning::PlanArtifactJson(s, plan, std::nullopt, 0.99);
}

planning::InkCurve ArcCurve() {
  planning::InkCurve arc;
  arc.name = "ring-1";
  for (int i = 0; i <= 100; ++i) {
    const double a = 0.02 * i;
    arc.points.emplace_back(108 * std::cos(a), 0, 108 * std::sin(a));
    arc.normals.push_back(arc.points.back().normalized());
    arc.tangents.emplace_back(-std::sin(a), 0, std::cos(a));
  }
  arc.length_mm = 216;
  return arc;
}

absl::Status WriteArcPlan(const std::filesystem::path& plan_json) {
  const motion::Cell cell = motion::DefaultCell();
  scan::ScanResult sr;
  sr.sphere.radius_mm = 110;
  sr.T_S_B.translation() = cell.T_W_S.inverse() * (cell.T_W_T * cell.T_T_B.translation());
  planning::PlanResult plan;
  plan.curves.push_back(ArcCurve());
  plan.coverage.fraction = 1;
  plan.coverage.covered_length_mm = 216;
  plan.complete = true;
  std::error_code ec;
  std::filesystem::create_directories(plan_json.parent_path(), ec);
  return planning::WritePlanArtifact(plan_json.string(), PlanJson(sr, plan));
}

}  // namespace inkcell::testing
