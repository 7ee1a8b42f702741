// plan.json's writer (plan_artifact.h); the reader is plan_artifact.cc.
#include <cmath>

#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "common/json_util.h"
#include "services/planning/core/plan_artifact.h"
#include "services/planning/core/planner.h"

namespace inkcell::planning {
namespace {

double R4(double v) { return std::round(v * 1e4) / 1e4; }
double R6(double v) { return std::round(v * 1e6) / 1e6; }

nlohmann::json Points(const std::vector<Eigen::Vector3d>& pts, const Eigen::Isometry3d& T) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& p : pts) {
    const Eigen::Vector3d q = T * p;
    a.push_back({R6(q.x()), R6(q.y()), R6(q.z())});  // 1 nm: the motion stage differentiates these
  }
  return a;
}

nlohmann::json Directions(const std::vector<Eigen::Vector3d>& v, const Eigen::Matrix3d& R) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& d : v) {
    const Eigen::Vector3d q = R * d;
    a.push_back({R6(q.x()), R6(q.y()), R6(q.z())});
  }
  return a;
}

// Tool poses of a curve mapped by T (B → target frame) as [x, y, z, qw, qx, qy, qz].
nlohmann::json Poses(const InkCurve& c, const Eigen::Isometry3d& T) {
  nlohmann::json poses = nlohmann::json::array();
  for (std::size_t i = 0; i < c.points.size(); ++i) {
    const Eigen::Isometry3d P = T * ToolPoseB(c, i);
    const Eigen::Quaterniond q(P.linear());
    const Eigen::Vector3d& p = P.translation();
    poses.push_back({R4(p.x()), R4(p.y()), R4(p.z()), R6(q.w()), R6(q.x()), R6(q.y()), R6(q.z())});
  }
  return poses;
}

// Diagnostic positions (for people and the preview, not for motion): 0.1 µm is plenty.
nlohmann::json Point(const Eigen::Vector3d& p) { return {R4(p.x()), R4(p.y()), R4(p.z())}; }

// The self-check: every uncovered stretch in B (where the planner measured it) and in S (where
// an operator finds it on the scan).
nlohmann::json CoverageJson(const PlanCoverage& c, double min_plan_coverage,
                            const Eigen::Isometry3d& T_S_B) {
  auto stretches = [&](const std::vector<UncoveredStretch>& list) {
    nlohmann::json out = nlohmann::json::array();
    for (const UncoveredStretch& u : list) {
      out.push_back({{"kind", u.kind},
                     {"length_mm", u.length_mm},
                     {"start_B", Point(u.start)},
                     {"end_B", Point(u.end)},
                     {"centre_B", Point(u.centre)},
                     {"start_S", Point(T_S_B * u.start)},
                     {"end_S", Point(T_S_B * u.end)},
                     {"centre_S", Point(T_S_B * u.centre)}});
    }
    return out;
  };
  return {{"fraction", c.fraction},
          {"covered_length_mm", c.covered_length_mm},
          {"uncovered_length_mm", c.uncovered_length_mm},
          {"min_plan_coverage", min_plan_coverage},
          {"uncovered", stretches(c.uncovered)},
          {"detached", stretches(c.detached)}};
}

}  // namespace

nlohmann::json PlanArtifactJson(const PlanScan& scan, const PlanResult& plan,
                                const std::optional<HandEyeResult>& calibration,
                                double min_plan_coverage) {
  const Eigen::Isometry3d& T_S_B = scan.T_S_B;
  nlohmann::json j;
  j["schema"] = kPlanSchema;
  j["units"] = "mm";
  j["frame"] = "scan";
  j["sphere"] = {{"center", ToJson(scan.center_S)}, {"radius", scan.radius_mm}};
  j["T_S_B"] = ToJson(T_S_B);
  j["slicer"] = plan.slicer;
  if (calibration) {
    j["T_W_S"] = ToJson(calibration->T_W_S);
    j["calibration"] = {{"rms_mm", calibration->rms_mm},
                        {"residual_mm", calibration->residual_mm},
                        {"rejected", calibration->rejected}};
  }
  nlohmann::json curves = nlohmann::json::array();
  for (const InkCurve& c : plan.curves) {
    nlohmann::json jc = {{"name", c.name},
                         {"closed", c.closed},
                         {"length_mm", c.length_mm},
                         {"path_points", c.nodes},
                         {"points", Points(c.points, T_S_B)},
                         {"normals", Directions(c.normals, T_S_B.linear())},
                         {"tangents", Directions(c.tangents, T_S_B.linear())}};
    jc["poses_B"] = Poses(c, Eigen::Isometry3d::Identity());
    if (calibration) jc["poses_W"] = Poses(c, calibration->T_W_S * T_S_B);
    curves.push_back(std::move(jc));
  }
  j["curves"] = std::move(curves);
  nlohmann::json transitions = nlohmann::json::array();
  for (const Transition& t : plan.transitions) {
    transitions.push_back({{"from", t.from},
                           {"to", t.to},
                           {"kind", TransitionKindName(t.kind)},
                           {"length_mm", t.length_mm},
                           {"points", Points(t.points, T_S_B)},
                           {"normals", Directions(t.normals, T_S_B.linear())},
                           {"speed_factor", t.speed_factor}});
  }
  j["transitions"] = std::move(transitions);
  j["coverage"] = CoverageJson(plan.coverage, min_plan_coverage, T_S_B);
  j["complete"] = plan.complete;
  if (!plan.complete) j["incomplete_reason"] = IncompletePlanReason(plan, min_plan_coverage, T_S_B);
  nlohmann::json junctions = nlohmann::json::array();
  for (const Junction& x : plan.junctions) {
    junctions.push_back({{"position_B", Point(x.position)},
                         {"position_S", Point(T_S_B * x.position)},
                         {"grooves", x.grooves},
                         {"resolution", x.resolution}});
  }
  j["junctions"] = std::move(junctions);
  const PlanStats& s = plan.stats;
  j["stats"] = {{"layers", s.layers},
                {"layers_with_points", s.layers_with_points},
                {"groove_points", s.groove_points},
                {"segments", s.segments},
                {"split_segments", s.split_segments},
                {"path_points", s.path_points},
                {"crossing_points", s.crossing_points},
                {"links", s.links},
                {"joins", s.joins},
                {"dropped_chains", s.dropped_chains},
                {"curves", plan.curves.size()},
                {"inked_length_mm", s.inked_length_mm},
                {"transition_length_mm", s.transition_length_mm}};
  const PlanTimings& t = plan.timings;
  j["timings_ms"] = {{"slice_and_path_points", t.slice_ms},
                     {"topology", t.topology_ms},
                     {"spline", t.spline_ms},
                     {"order_and_transitions", t.order_ms},
                     {"plan_total", t.total_ms},
                     {"scan_total", scan.scan_total_ms}};
  return j;
}

absl::Status WritePlanArtifact(const std::string& path, const nlohmann::json& plan) {
  if (!plan.is_object() || !plan.contains("schema") || plan["schema"] != kPlanSchema) {
    return absl::InvalidArgumentError(absl::StrCat("plan document for ", path,
                                                   " has no \"schema\": \"", kPlanSchema,
                                                   "\" (build it with PlanArtifactJson)"));
  }
  return WriteFileAtomic(path, plan.dump() + "\n");
}

}  // namespace inkcell::planning
