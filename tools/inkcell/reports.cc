#include "tools/inkcell/reports.h"

#include <cmath>

#include "common/json_util.h"

namespace inkcell::cli {
namespace {

nlohmann::json Candidate(const scan::FrameCandidate& f) {
  Eigen::Isometry3d R = Eigen::Isometry3d::Identity();
  R.linear() = f.R_S_B;
  nlohmann::json j = {{"method", scan::FrameMethodName(f.method)},
                      {"valid", f.valid},
                      {"ring_points", {f.ring_points[0], f.ring_points[1]}},
                      {"x_axis", ToJson(Eigen::Vector3d(f.R_S_B.col(0)))}};
  // JSON has no infinity: an invalid frame's residual is null.
  j["residual_mm"] =
      std::isfinite(f.residual_mm) ? nlohmann::json(f.residual_mm) : nlohmann::json();
  return j;
}

}  // namespace

nlohmann::json ScanReport(const scan::ScanResult& r) {
  const scan::SphereFit& s = r.sphere;
  nlohmann::json j;
  j["units"] = "mm";
  j["frame"] = "scan";
  j["units_detected"] = scan::UnitsName(r.units_detected);
  j["units_reason"] = r.units_reason;
  j["sphere"] = {{"center", ToJson(s.center)},
                 {"radius", s.radius_mm},
                 {"inlier_ratio", s.inlier_ratio},
                 {"rms_residual_mm", s.rms_residual_mm},
                 {"ransac_iterations", s.ransac_iterations},
                 {"ransac_center", ToJson(s.ransac_center)},
                 {"ransac_radius", s.ransac_radius_mm},
                 {"refined_points", s.refined_points}};
  j["T_S_B"] = ToJson(r.T_S_B);
  j["frame_fit"] = {{"method", scan::FrameMethodName(r.frame.chosen.method)},
                    {"residual_mm", r.frame.chosen.residual_mm},
                    {"ring_angle_deg", r.frame.ring_angle_deg},
                    {"pca", Candidate(r.frame.pca)},
                    {"rings", Candidate(r.frame.rings)}};
  const scan::ScanCounts& c = r.counts;
  j["counts"] = {{"input", c.input},
                 {"after_voxel", c.after_voxel},
                 {"after_outliers", c.after_outliers},
                 {"removed_sparse", c.removed_sparse},
                 {"removed_statistic", c.removed_statistic},
                 {"sphere_inliers", c.sphere_inliers},
                 {"groove_candidates", c.groove_candidates},
                 {"groove_points", c.groove_points},
                 {"groove_clusters", c.groove_clusters},
                 {"dense_groove_points", c.dense_groove_points}};
  const scan::ScanTimings& t = r.timings;
  j["timings_ms"] = {{"units", t.units_ms},   {"voxel", t.voxel_ms},   {"outliers", t.outliers_ms},
                     {"sphere", t.sphere_ms}, {"groove", t.groove_ms}, {"frame", t.frame_ms},
                     {"total", t.total_ms}};
  return j;
}

}  // namespace inkcell::cli

namespace inkcell::cli {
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
nlohmann::json Poses(const planning::InkCurve& c, const Eigen::Isometry3d& T) {
  nlohmann::json poses = nlohmann::json::array();
  for (std::size_t i = 0; i < c.points.size(); ++i) {
    const Eigen::Isometry3d P = T * planning::ToolPoseB(c, i);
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
nlohmann::json CoverageJson(const planning::PlanCoverage& c, double min_plan_coverage,
                            const Eigen::Isometry3d& T_S_B) {
  nlohmann::json uncovered = nlohmann::json::array();
  for (const planning::UncoveredStretch& u : c.uncovered) {
    uncovered.push_back({{"kind", u.kind},
                         {"length_mm", u.length_mm},
                         {"start_B", Point(u.start)},
                         {"end_B", Point(u.end)},
                         {"centre_B", Point(u.centre)},
                         {"start_S", Point(T_S_B * u.start)},
                         {"end_S", Point(T_S_B * u.end)},
                         {"centre_S", Point(T_S_B * u.centre)}});
  }
  return {{"fraction", c.fraction},
          {"covered_length_mm", c.covered_length_mm},
          {"uncovered_length_mm", c.uncovered_length_mm},
          {"min_plan_coverage", min_plan_coverage},
          {"uncovered", std::move(uncovered)}};
}

}  // namespace

nlohmann::json PlanReport(const scan::ScanResult& scan, const planning::PlanResult& plan,
                          const std::optional<planning::HandEyeResult>& calibration,
                          double min_plan_coverage) {
  const Eigen::Isometry3d& T_S_B = scan.T_S_B;
  nlohmann::json j;
  j["units"] = "mm";
  j["frame"] = "scan";
  j["sphere"] = {{"center", ToJson(scan.sphere.center)}, {"radius", scan.sphere.radius_mm}};
  j["T_S_B"] = ToJson(T_S_B);
  j["slicer"] = plan.slicer;
  if (calibration) {
    j["T_W_S"] = ToJson(calibration->T_W_S);
    j["calibration"] = {{"rms_mm", calibration->rms_mm},
                        {"residual_mm", calibration->residual_mm},
                        {"rejected", calibration->rejected}};
  }
  nlohmann::json curves = nlohmann::json::array();
  for (const planning::InkCurve& c : plan.curves) {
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
  for (const planning::Transition& t : plan.transitions) {
    transitions.push_back({{"from", t.from},
                           {"to", t.to},
                           {"kind", planning::TransitionKindName(t.kind)},
                           {"length_mm", t.length_mm},
                           {"points", Points(t.points, T_S_B)},
                           {"normals", Directions(t.normals, T_S_B.linear())},
                           {"speed_factor", t.speed_factor}});
  }
  j["transitions"] = std::move(transitions);
  j["coverage"] = CoverageJson(plan.coverage, min_plan_coverage, T_S_B);
  j["complete"] = plan.complete;
  if (!plan.complete) {
    j["incomplete_reason"] = planning::IncompletePlanReason(plan, min_plan_coverage, T_S_B);
  }
  nlohmann::json junctions = nlohmann::json::array();
  for (const planning::Junction& x : plan.junctions) {
    junctions.push_back({{"position_B", Point(x.position)},
                         {"position_S", Point(T_S_B * x.position)},
                         {"grooves", x.grooves},
                         {"resolution", x.resolution}});
  }
  j["junctions"] = std::move(junctions);
  const planning::PlanStats& s = plan.stats;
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
  const planning::PlanTimings& t = plan.timings;
  j["timings_ms"] = {{"slice_and_path_points", t.slice_ms},
                     {"topology", t.topology_ms},
                     {"spline", t.spline_ms},
                     {"order_and_transitions", t.order_ms},
                     {"plan_total", t.total_ms},
                     {"scan_total", scan.timings.total_ms}};
  return j;
}

}  // namespace inkcell::cli
