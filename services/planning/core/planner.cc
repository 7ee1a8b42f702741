#include "services/planning/core/planner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <numbers>

#include "Eigen/Geometry"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/plane_fit.h"
#include "common/status_macros.h"
#include "common/stopwatch.h"
#include "services/planning/core/floor_profile.h"
#include "services/planning/core/junctions.h"
#include "services/planning/core/plan_check.h"
#include "services/planning/core/slicer.h"

namespace inkcell::planning {
namespace {

double PolylineLength(const std::vector<Eigen::Vector3d>& p, bool closed) {
  double L = 0;
  for (std::size_t i = 1; i < p.size(); ++i) L += (p[i] - p[i - 1]).norm();
  if (closed && p.size() > 2) L += (p.front() - p.back()).norm();
  return L;
}

// Rotates a closed curve so that it starts at sample k.
void RotateTo(InkCurve& c, std::size_t k) {
  std::rotate(c.points.begin(), c.points.begin() + k, c.points.end());
  std::rotate(c.normals.begin(), c.normals.begin() + k, c.normals.end());
  std::rotate(c.tangents.begin(), c.tangents.begin() + k, c.tangents.end());
}

// Reverses the ink direction. A closed curve keeps its start point.
void Reverse(InkCurve& c) {
  if (c.closed) {
    std::reverse(c.points.begin() + 1, c.points.end());
    std::reverse(c.normals.begin() + 1, c.normals.end());
    std::reverse(c.tangents.begin() + 1, c.tangents.end());
  } else {
    std::reverse(c.points.begin(), c.points.end());
    std::reverse(c.normals.begin(), c.normals.end());
    std::reverse(c.tangents.begin(), c.tangents.end());
  }
  for (auto& t : c.tangents) t = -t;
}

std::size_t Nearest(const std::vector<Eigen::Vector3d>& pts, const Eigen::Vector3d& q) {
  std::size_t k = 0;
  double best = 1e300;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const double d = (pts[i] - q).squaredNorm();
    if (d < best) {
      best = d;
      k = i;
    }
  }
  return k;
}

// The direction of travel at the end of an inked curve (a closed curve ends at its start).
Eigen::Vector3d EndTangent(const InkCurve& c) {
  return c.closed ? c.tangents.front() : c.tangents.back();
}
Eigen::Vector3d EndPoint(const InkCurve& c) {
  return c.closed ? c.points.front() : c.points.back();
}

Transition MakeTransition(const InkCurve& a, const InkCurve& b, const PlannerOptions& o) {
  Transition t;
  t.from = a.name;
  t.to = b.name;
  const Eigen::Vector3d E = EndPoint(a), S = b.points.front();
  const Eigen::Vector3d tE = EndTangent(a), tS = b.tangents.front();
  const double d = (S - E).norm();
  auto push = [&](const Eigen::Vector3d& p, double f) {
    t.points.push_back(p);
    t.normals.push_back(p.normalized());
    t.speed_factor.push_back(f);
  };
  if (d < o.continue_distance_mm) {
    t.kind = TransitionKind::kContinue;
    push(E, o.corner_speed_factor);
    push(S, o.corner_speed_factor);
  } else if (d < o.blend_distance_mm) {
    // Cubic Bézier with end tangents tE and tS (G1 with both curves), lifted off the surface by
    // blend_lift·sin²(πs), whose derivative vanishes at both ends so G1 is kept. Its middle is
    // the seed paper's transition point J.
    t.kind = TransitionKind::kBlend;
    const double a3 = std::max(d / 3.0, 2.0);
    const Eigen::Vector3d B0 = E, B1 = E + a3 * tE, B2 = S - a3 * tS, B3 = S;
    const int n = std::max(4, static_cast<int>(std::ceil(2.0 * d / o.resample_mm)));
    for (int i = 0; i <= n; ++i) {
      const double s = static_cast<double>(i) / n, u = 1 - s;
      const Eigen::Vector3d p =
          u * u * u * B0 + 3 * u * u * s * B1 + 3 * u * s * s * B2 + s * s * s * B3;
      const double lift = o.blend_lift_mm * std::pow(std::sin(std::numbers::pi * s), 2);
      push(p + lift * p.normalized(), o.transition_speed_factor);
    }
  } else {
    t.kind = TransitionKind::kRetract;
    const double h = o.safe_height_mm;
    const Eigen::Vector3d nE = E.normalized(), nS = S.normalized();
    const int nr = std::max(2, static_cast<int>(std::ceil(h / o.resample_mm)));
    for (int i = 0; i <= nr; ++i) push(E + (h * i / nr) * nE, o.transition_speed_factor);
    const double rE = E.norm() + h, rS = S.norm() + h;
    const double ang = std::acos(std::clamp(nE.dot(nS), -1.0, 1.0));
    const int nt = std::max(2, static_cast<int>(std::ceil(ang * std::max(rE, rS) / 2.0)));
    const Eigen::Quaterniond q = Eigen::Quaterniond::FromTwoVectors(nE, nS);
    for (int i = 1; i < nt; ++i) {
      const double s = static_cast<double>(i) / nt;
      const Eigen::Vector3d dir = Eigen::Quaterniond::Identity().slerp(s, q) * nE;
      push(dir.normalized() * ((1 - s) * rE + s * rS), o.travel_speed_factor);
    }
    for (int i = 0; i <= nr; ++i) push(S + (h * (nr - i) / nr) * nS, o.transition_speed_factor);
  }
  t.length_mm = PolylineLength(t.points, false);
  return t;
}

}  // namespace

std::string IncompletePlanReason(const PlanResult& plan, double min_plan_coverage,
                                 const Eigen::Isometry3d& T_S_B) {
  std::string out =
      absl::StrCat("plan covers ", absl::StrFormat("%.1f", 100 * plan.coverage.fraction),
                   " % of the detected groove network (minimum ",
                   absl::StrFormat("%.1f", 100 * min_plan_coverage), " %)");
  if (plan.coverage.uncovered.empty()) return out;
  const UncoveredStretch& u = plan.coverage.uncovered.front();
  auto xyz = [](const Eigen::Vector3d& p) {
    return absl::StrFormat("(%.1f, %.1f, %.1f)", p.x(), p.y(), p.z());
  };
  if (u.kind == "gap" && u.length_mm == 0) {
    absl::StrAppend(&out, "; a groove ends at B ", xyz(u.start), " = S ", xyz(T_S_B * u.start),
                    " without meeting another groove");
  } else {
    absl::StrAppend(&out, "; largest uncovered stretch: ", absl::StrFormat("%.1f", u.length_mm),
                    " mm ",
                    u.kind == "gap"          ? "of unscanned groove"
                    : u.kind == "off_floor"  ? "of ink beside the groove floor"
                    : u.kind == "off_centre" ? "of ink off the groove's centre"
                                             : "of groove",
                    " from B ", xyz(u.start), " to ", xyz(u.end), " (S ", xyz(T_S_B * u.start),
                    " to ", xyz(T_S_B * u.end), ")");
  }
  if (plan.coverage.uncovered.size() > 1) {
    absl::StrAppend(&out, "; ", plan.coverage.uncovered.size() - 1, " more");
  }
  return out;
}

PlannerOptions PlannerOptions::ForRecipe(const Recipe& recipe) {
  PlannerOptions o;
  o.path.groove_width_mm = recipe.groove_width_mm;
  o.min_plan_coverage = recipe.min_plan_coverage;
  return o;
}

absl::Status PlannerOptions::Validate() const {
  if (slicer != "conical" && slicer != "planar") {
    return absl::InvalidArgumentError(
        absl::StrCat("slicer must be conical or planar, got '", slicer, "'"));
  }
  if (!(resample_mm > 0.01 && resample_mm <= 1.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("resample_mm must be in (0.01, 1] mm, got ", resample_mm));
  }
  if (!(safe_height_mm > 0) || !(blend_lift_mm >= 0) || !(continue_distance_mm >= 0) ||
      !(blend_distance_mm >= continue_distance_mm)) {
    return absl::InvalidArgumentError(
        "transition options: need safe_height_mm > 0, blend_lift_mm ≥ 0 and "
        "0 ≤ continue_distance_mm ≤ blend_distance_mm");
  }
  for (double f : {transition_speed_factor, corner_speed_factor, travel_speed_factor}) {
    if (!(f > 0 && f <= 1)) {
      return absl::InvalidArgumentError(absl::StrCat("speed factors must be in (0, 1], got ", f));
    }
  }
  if (!(min_plan_coverage >= 0 && min_plan_coverage <= 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_plan_coverage must be in [0, 1], got ", min_plan_coverage));
  }
  if (!(coverage_tolerance_mm > 0 && coverage_tolerance_mm <= 10)) {
    return absl::InvalidArgumentError(
        absl::StrCat("coverage_tolerance_mm must be in (0, 10] mm, got ", coverage_tolerance_mm));
  }
  INKCELL_RETURN_IF_ERROR(path.Validate());
  INKCELL_RETURN_IF_ERROR(topology.Validate());
  INKCELL_RETURN_IF_ERROR(spline.Validate());
  return absl::OkStatus();
}

absl::StatusOr<PlanResult> PlanInkPath(const std::vector<Eigen::Vector3f>& groove_B,
                                       double radius_mm, const PlannerOptions& o) {
  INKCELL_RETURN_IF_ERROR(o.Validate());
  if (groove_B.empty()) return absl::InvalidArgumentError("no groove points to plan from");
  const auto t0 = Clock::now();
  PlanResult r;
  std::unique_ptr<Slicer> slicer;
  if (o.slicer == "conical") {
    INKCELL_ASSIGN_OR_RETURN(slicer, MakeConicalSlicer(o.slice_step_deg));
  } else {
    INKCELL_ASSIGN_OR_RETURN(slicer, MakePlanarSlicer(o.planar_layers));
  }
  r.slicer = slicer->name();
  {
    const std::vector<Layer> layers = slicer->Slice(groove_B, radius_mm);
    r.groove_layer.assign(groove_B.size(), -1);
    r.stats.layers = static_cast<int>(layers.size());
    for (const Layer& l : layers) {
      if (!l.points.empty()) ++r.stats.layers_with_points;
      for (std::uint32_t i : l.points) r.groove_layer[i] = l.index;
    }
  }
  r.stats.groove_points = groove_B.size();
  INKCELL_ASSIGN_OR_RETURN(PathPointsResult pp,
                           ComputePathPoints(groove_B, radius_mm, *slicer, o.path));
  r.stats.segments = pp.segments;
  r.stats.split_segments = pp.split_segments;
  r.stats.path_points = pp.nodes.size();
  const auto t1 = Clock::now();

  TopologyOptions topo = o.topology;
  INKCELL_ASSIGN_OR_RETURN(TopologyResult top, BuildCurves(pp.nodes, topo));
  r.stats.crossing_points = top.crossing_points;
  r.stats.links = top.links;
  r.stats.joins = top.joins;
  r.stats.dropped_chains = top.dropped_chains;
  if (top.curves.empty()) {
    return absl::FailedPreconditionError(absl::StrCat("no groove curve found: ", pp.nodes.size(),
                                                      " path points, ", top.crossing_points,
                                                      " at crossings, ", top.links, " links"));
  }
  JunctionOptions jo = o.junctions;
  jo.groove_width_mm = o.path.groove_width_mm;
  // One index of the groove points for the floor searches of the bridges and the self-check.
  const SpatialGrid floor_grid(groove_B, FloorGridCell(o.path.groove_width_mm));
  r.junctions = BridgeJunctions(&pp.nodes, &top, groove_B, &floor_grid, jo);
  for (const PathNode& n : pp.nodes) r.nodes.push_back(n.node);
  const auto t2 = Clock::now();

  // Smooth every curve.
  std::vector<InkCurve> curves;
  for (const NodeChain& chain : top.curves) {
    std::vector<Eigen::Vector3d> pts;
    for (int k : chain.nodes) pts.push_back(pp.nodes[k].node.point);
    absl::StatusOr<CubicBSpline> spline = CubicBSpline::Fit(pts, chain.closed, o.spline);
    if (!spline.ok()) {
      return absl::Status(
          spline.status().code(),
          absl::StrCat("curve with ", pts.size(), " path points: ", spline.status().message()));
    }
    InkCurve c;
    c.closed = chain.closed;
    c.nodes = pts.size();
    for (const CurveSample& s : spline->Resample(o.resample_mm)) {
      const Eigen::Vector3d n = s.point.normalized();
      c.points.push_back(s.point);
      c.normals.push_back(n);
      c.tangents.push_back((s.tangent - s.tangent.dot(n) * n).normalized());
    }
    curves.push_back(std::move(c));
  }
  const auto t3 = Clock::now();

  // Order (seed paper §3.8): ring-1 from the +X pole point towards +Y, ring-2 from the pole
  // towards +Z, then the other curves, each starting where the pen is nearest.
  const Eigen::Vector3d X = Eigen::Vector3d::UnitX();
  const double pole_tol = std::sin(8.0 * std::numbers::pi / 180.0);
  std::vector<int> rings;
  for (int i = 0; i < static_cast<int>(curves.size()); ++i) {
    const InkCurve& c = curves[i];
    if (!c.closed) continue;
    double near_plus = 1e300, near_minus = 1e300;
    for (const auto& p : c.points) {
      const Eigen::Vector3d u = p.normalized();
      near_plus = std::min(near_plus, (u - X).norm());
      near_minus = std::min(near_minus, (u + X).norm());
    }
    if (near_plus < pole_tol && near_minus < pole_tol) rings.push_back(i);
  }
  std::sort(rings.begin(), rings.end(), [&](int a, int b) {
    return std::abs(FitPlane(curves[a].points).normal.z()) >
           std::abs(FitPlane(curves[b].points).normal.z());
  });
  std::vector<char> used(curves.size(), 0);
  std::vector<InkCurve> ordered;
  for (std::size_t k = 0; k < std::min<std::size_t>(2, rings.size()); ++k) {
    InkCurve c = curves[rings[k]];
    used[rings[k]] = 1;
    RotateTo(c, Nearest(c.points, X * c.points.front().norm()));
    const Eigen::Vector3d toward = k == 0 ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitZ();
    if (c.tangents.front().dot(toward) < 0) Reverse(c);
    c.name = absl::StrCat("ring-", k + 1);
    ordered.push_back(std::move(c));
  }
  int loops = 0, opens = 0;
  Eigen::Vector3d pen = ordered.empty() ? Eigen::Vector3d(X * radius_mm) : EndPoint(ordered.back());
  Eigen::Vector3d heading = ordered.empty() ? Eigen::Vector3d::UnitY() : EndTangent(ordered.back());
  for (;;) {
    int best = -1;
    std::size_t best_k = 0;
    double best_d = 1e300;
    for (int i = 0; i < static_cast<int>(curves.size()); ++i) {
      if (used[i]) continue;
      const InkCurve& c = curves[i];
      if (c.closed) {
        const std::size_t k = Nearest(c.points, pen);
        const double d = (c.points[k] - pen).norm();
        if (d < best_d) {
          best_d = d;
          best = i;
          best_k = k;
        }
      } else {
        for (std::size_t k : {std::size_t{0}, c.points.size() - 1}) {
          const double d = (c.points[k] - pen).norm();
          if (d < best_d) {
            best_d = d;
            best = i;
            best_k = k;
          }
        }
      }
    }
    if (best < 0) break;
    used[best] = 1;
    InkCurve c = curves[best];
    if (c.closed) {
      RotateTo(c, best_k);
      if (c.tangents.front().dot(heading) < 0) Reverse(c);  // flow on in the same direction
      c.name = absl::StrCat("loop-", ++loops);
    } else {
      if (best_k != 0) Reverse(c);
      c.name = absl::StrCat("curve-", ++opens);
    }
    pen = EndPoint(c);
    heading = EndTangent(c);
    ordered.push_back(std::move(c));
  }
  for (InkCurve& c : ordered) {
    c.length_mm = PolylineLength(c.points, c.closed);
    r.stats.inked_length_mm += c.length_mm;
  }
  for (std::size_t i = 0; i + 1 < ordered.size(); ++i) {
    r.transitions.push_back(MakeTransition(ordered[i], ordered[i + 1], o));
    r.stats.transition_length_mm += r.transitions.back().length_mm;
  }
  r.curves = std::move(ordered);
  {
    CoverageOptions co;
    co.groove_width_mm = o.path.groove_width_mm;
    co.tolerance_mm = o.coverage_tolerance_mm;
    r.coverage = MeasureCoverage(groove_B, r.curves, co, &floor_grid, r.junctions);
    r.complete = CoverageComplete(r.coverage, o.min_plan_coverage);
  }
  const auto t4 = Clock::now();
  r.timings = {MillisecondsBetween(t0, t1), MillisecondsBetween(t1, t2),
               MillisecondsBetween(t2, t3), MillisecondsBetween(t3, t4),
               MillisecondsBetween(t0, t4)};
  return r;
}

}  // namespace inkcell::planning
