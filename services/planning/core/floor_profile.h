// The floor of a groove under a point, from the groove points' cross-section (DESIGN §5.4):
// used to follow a groove through a junction (junctions.h) and to check that a planned path lies
// on the floor (plan_check.h).
//
// Across the groove direction t at p, the groove points within 2 mm along t are binned by their
// lateral offset (0.4 mm bins over ±w) and averaged in radius. A floor is a local minimum of that
// profile whose walls rise by ≥ 0.12 mm within 0.8–1.6 mm on both sides; the one nearest p within
// `max_shift` is returned (vertex of the parabola through its bins, at its radius). Where two
// grooves have merged into one channel their floors stay two valleys while they are apart; where
// they are not (or at a crossing, where the cross-section is all floor) there is no answer.
//
//   SpatialGrid grid(groove_B, FloorGridCell(w));
//   std::optional<Eigen::Vector3d> f = FindOwnFloor(p, t, groove_B, grid, w, 0.6);
#pragma once

#include <cmath>
#include <optional>
#include <vector>

#include "Eigen/Core"
#include "common/spatial_grid.h"

namespace inkcell::planning {

/// The cell size a SpatialGrid over the groove points needs for FindOwnFloor, mm.
inline float FloorGridCell(double groove_width_mm) {
  return static_cast<float>(std::hypot(groove_width_mm, 2.0) + 0.1);
}

/// `groove`: groove points (frame B, mm) indexed by `grid` (cell ≥ FloorGridCell(w)); `t` the
/// groove direction at p (any length); `w` the groove width, mm. `neighbour_mm` (optional): the
/// lateral distance from the floor found to the nearest other valley of the cross-section (a
/// second groove in a merged channel, a ridge between them), +inf when there is none, mm.
std::optional<Eigen::Vector3d> FindOwnFloor(const Eigen::Vector3d& p, const Eigen::Vector3d& t,
                                            const std::vector<Eigen::Vector3f>& groove,
                                            const SpatialGrid& grid, double w, double max_shift,
                                            double* neighbour_mm = nullptr);

}  // namespace inkcell::planning
