// The planning stage (DESIGN.md §5): groove points in the ball frame → ordered ink curves with
// tool poses and the transitions between them.
//
// Stages, each swappable and tested on its own: slicing (slicer.h) → path points on the groove
// centreline (path_points.h) → topology (topology.h) → cubic B-spline per curve (bspline.h) →
// order (ring-1 from the +X pole point, ring-2, then the loops, chosen from the curves found) →
// transitions.
//
//   inkcell::planning::PlannerOptions options = inkcell::planning::PlannerOptions::ForRecipe(r);
//   absl::StatusOr<inkcell::planning::PlanResult> plan =
//       inkcell::planning::PlanInkPath(scan.groove_B, scan.sphere.radius_mm, options);
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/recipe.h"
#include "services/planning/core/bspline.h"
#include "services/planning/core/junctions.h"
#include "services/planning/core/path_points.h"
#include "services/planning/core/plan.h"
#include "services/planning/core/topology.h"

namespace inkcell::planning {

struct PlannerOptions {
  std::string slicer = "conical";  ///< "conical" (the paper's) or "planar" (for comparison)
  double slice_step_deg = 3.6;     ///< conical step; must divide 180°
  int planar_layers = 50;          ///< planar slab count (same count as the conical default)
  PathPointOptions path;
  TopologyOptions topology;
  JunctionOptions junctions;
  /// Smoothing 3e-5 (ℓ ≈ 7.4 mm; bspline.h): the path points are already denoised by their
  /// cross-section fits, and ℓ = 10 mm flattened the classic ball's curved seams (lateral RMS
  /// over 3 seeds: classic8-gap 0.08 → 0.05 mm, classic8 0.11 → 0.09). Less smoothing still
  /// (1e-5, ℓ ≈ 5.6 mm: classic8-gap 0.04) leaves enough tangent noise that a paper ball's
  /// trajectory at 300 mm/s cannot be kept within the wrist's acceleration limit.
  BSplineOptions spline = {.smoothing = 3e-5};
  double resample_mm = 0.5;              ///< spacing of the output points (≤ 1 mm)
  double continue_distance_mm = 1.0;     ///< next start this close to the end: pen stays down
  double blend_distance_mm = 60.0;       ///< closer than this: lifted G1 blend; else retract/travel
  double safe_height_mm = 10.0;          ///< retract height above the groove bottom
  double blend_lift_mm = 3.0;            ///< pen lift at the middle of a blend
  double transition_speed_factor = 0.5;  ///< on blends, retracts and approaches
  double corner_speed_factor = 0.3;      ///< where the pen stays down between two curves
  double travel_speed_factor = 1.0;      ///< on the travel part of a retract
  /// Self-check: a plan whose coverage fraction is below this is incomplete (recipe
  /// `min_plan_coverage`); an incomplete plan must not be inked.
  double min_plan_coverage = 0.99;
  /// Self-check: a groove-floor point counts as covered when an ink curve passes within this of
  /// the floor band (the band's half-width, a quarter of the groove width, is added).
  double coverage_tolerance_mm = 0.5;

  /// Defaults with the recipe's groove width.
  static PlannerOptions ForRecipe(const Recipe& recipe);
  absl::Status Validate() const;
};

struct PlanStats {
  int layers = 0;
  int layers_with_points = 0;
  std::size_t groove_points = 0;
  std::size_t segments = 0;
  std::size_t split_segments = 0;
  std::size_t path_points = 0;
  std::size_t crossing_points = 0;
  std::size_t links = 0;
  std::size_t joins = 0;
  std::size_t dropped_chains = 0;
  double inked_length_mm = 0;
  double transition_length_mm = 0;
};

struct PlanTimings {
  double slice_ms = 0, topology_ms = 0, spline_ms = 0, order_ms = 0, total_ms = 0;
};

struct PlanResult {
  std::string slicer;
  std::vector<InkCurve> curves;         ///< in ink order, frame B
  std::vector<Transition> transitions;  ///< transitions[i] goes from curves[i] to curves[i+1]
  std::vector<LayerNode> nodes;         ///< every path point (diagnostics, previews)
  std::vector<int> groove_layer;        ///< layer of every input groove point
  PlanStats stats;
  PlanTimings timings;
  PlanCoverage coverage;            ///< the self-check: what of the detected network is inked
  std::vector<Junction> junctions;  ///< where grooves meet and how each was resolved
  bool complete = true;  ///< coverage.fraction ≥ options.min_plan_coverage and nothing uncovered
                         ///< beyond noise: only a complete plan may be inked
};

/// One line for an incomplete plan: its coverage against the minimum and the largest uncovered
/// stretch, with its position in frame B and, through T_S_B, in the scan frame S.
std::string IncompletePlanReason(const PlanResult& plan, double min_plan_coverage,
                                 const Eigen::Isometry3d& T_S_B);

/// FAILED_PRECONDITION when no groove curve can be formed; INVALID_ARGUMENT for bad options or
/// input. An incomplete plan (see PlanResult::complete) is returned OK: the caller refuses it
/// (FAILED_PRECONDITION with IncompletePlanReason) unless told to keep it for diagnosis.
absl::StatusOr<PlanResult> PlanInkPath(const std::vector<Eigen::Vector3f>& groove_B,
                                       double radius_mm, const PlannerOptions& options);

}  // namespace inkcell::planning
