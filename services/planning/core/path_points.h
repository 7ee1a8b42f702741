// Path points from the layers (seed paper §2.3, improved): per layer, the groove points are split
// into segments by continuity; every segment gives a path point, which is then put back on the
// groove centreline at the groove bottom.
//
// Why not the segment centroid alone: on a curved groove the centroid lies inside the sphere
// ("geometric collapse"), and where a groove runs along a layer (tangent to a cone) the layer cuts
// the groove lengthwise, so the centroid of the part inside the layer is biased sideways. Here a
// long segment is split along its own extent (azimuth) into pieces about one layer wide, and every
// path point is moved sideways (never along the groove): first by mean shift over the groove
// points around it, from all layers, then to the vertex of a quadratic fit of the groove's
// cross-section (radius against lateral offset), which is the groove's deepest line: the centre,
// at the groove bottom. Once converged, centre and floor are refined with an even profile
// r = f(|d − d0|), f a cubic, d0 searched: a parabola's vertex wanders sideways on a flat floor
// and lies above a V's apex; the even profile fits U, V and flat-floored grooves alike. Points
// whose neighbourhood is not one band — groove crossings — are flagged, so topology can bridge them
// instead of averaging two grooves.
//
//   auto nodes = inkcell::planning::ComputePathPoints(groove_B, radius, *slicer, options);
#pragma once

#include <vector>

#include "Eigen/Core"
#include "absl/status/statusor.h"
#include "services/planning/core/plan.h"
#include "services/planning/core/slicer.h"

namespace inkcell::planning {

struct PathPointOptions {
  double groove_width_mm = 6.0;         ///< recipe groove width; sets the neighbourhood sizes
  double segment_tolerance_mm = 2.5;    ///< continuity distance within a layer
  double segment_cell_mm = 1.5;         ///< segments from one point per cell of this size (0: all)
  std::size_t min_segment_points = 3;   ///< smaller segments are noise
  double split_factor = 1.6;            ///< split segments longer than this × the layer width
  int refine_iterations = 12;           ///< mean-shift steps per path point
  double crossing_spread_factor = 2.5;  ///< lateral variance above this × the median ⇒ crossing
  double crossing_ratio = 0.3;          ///< or λ₂/λ₁ of the wide neighbourhood above this
  double crossing_sigma_factor = 2.0;   ///< or a cross-section residual above this × the median
  /// Half-length of the cross-section slab along the groove, in layer widths. Along a curved
  /// groove the slab's points are centred inwards by κ·h²/6 on average: 0.8 put the 12-panel
  /// ball's curved seams (κ ≈ 0.013 /mm) 0.055 mm inwards; 0.45 leaves 0.017 mm and still
  /// averages enough points (lateral RMS 0.02-0.03 mm on straight seams).
  double profile_half_length = 0.45;
  absl::Status Validate() const;
};

/// A path point with what topology needs.
struct PathNode {
  LayerNode node;  ///< layer, raw centroid, refined point, flags (frame B, mm)
  Eigen::Vector3d tangent =
      Eigen::Vector3d::UnitX();  ///< unit groove direction at the point (sign arbitrary)
  double bottom_radius_mm = 0;   ///< ‖point‖
  double lateral_variance = 0;   ///< of the groove points around it, mm²
  bool profile_fit = false;      ///< centre and bottom from the cross-section fit
  double profile_sigma = 0;      ///< RMS residual of that fit, mm
};

struct PathPointsResult {
  std::vector<PathNode> nodes;
  std::size_t segments = 0;        ///< segments found over all layers
  std::size_t split_segments = 0;  ///< of which were split along their extent
  std::size_t dropped = 0;         ///< path points without enough groove points around them
  double median_lateral_variance = 0;
};

/// `groove_B`: groove points in the ball frame (mm); `radius_mm`: fitted sphere radius.
/// INVALID_ARGUMENT for bad options or an empty cloud.
absl::StatusOr<PathPointsResult> ComputePathPoints(const std::vector<Eigen::Vector3f>& groove_B,
                                                   double radius_mm, const Slicer& slicer,
                                                   const PathPointOptions& options);

}  // namespace inkcell::planning
