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
// FindGrooveCentre answers where the groove's centre lies by its walls instead: the offset about
// which the cross-section is most nearly mirror-symmetric. On a flat floor there is no deepest
// line and a floor valley's walls may be missing from the groove points; the centre of symmetry
// is still there.
//
//   SpatialGrid grid(groove_B, FloorGridCell(w));
//   std::optional<Eigen::Vector3d> f = FindOwnFloor(p, t, groove_B, grid, w, 0.6);
//   std::optional<double> c = FindGrooveCentre(p, t, groove_B, grid, w, 1.5);
#pragma once

#include <cmath>
#include <cstdint>
#include <functional>
#include <optional>
#include <vector>

#include "Eigen/Core"
#include "common/spatial_grid.h"

namespace inkcell::planning {

/// The radius of FindOwnFloor's query, mm: the cross-section 2 mm along and a width aside.
inline float FloorReach(double groove_width_mm) {
  return static_cast<float>(std::hypot(groove_width_mm, 2.0) + 0.1);
}

/// The cell size of a SpatialGrid over the groove points for FindOwnFloor and FindGrooveCentre,
/// mm: half the reach, so a query visits about half the volume it would with cells of the reach
/// (any cell size gives the same points).
inline float FloorGridCell(double groove_width_mm) { return 0.5f * FloorReach(groove_width_mm); }

/// `groove`: groove points (frame B, mm) indexed by `grid` (FloorGridCell(w) is a good cell); `t`
/// the groove direction at p (any length); `w` the groove width, mm. `neighbour_mm` (optional): the
/// lateral distance from the floor found to the nearest other valley of the cross-section (a
/// second groove in a merged channel, a ridge between them), +inf when there is none, mm.
std::optional<Eigen::Vector3d> FindOwnFloor(const Eigen::Vector3d& p, const Eigen::Vector3d& t,
                                            const std::vector<Eigen::Vector3f>& groove,
                                            const SpatialGrid& grid, double w, double max_shift,
                                            double* neighbour_mm = nullptr);

/// The lateral offset (mm, along n × t, n = p/‖p‖) from p of the groove's centre of symmetry:
/// the c within ±`search_mm` that minimises the residual of an even profile r = f(|d − c|) (f a
/// cubic) fitted to the groove points within 1.5 mm along t and 0.45 w of c across (a window
/// symmetric about c, so only the walls' symmetry decides, not the floor's lowest point).
/// Nothing when the cross-section has too few points on either side to judge. `keep` (optional)
/// says which groove points (by index) belong to this groove's cross-section: near a crossing the
/// other groove's points are left out.
std::optional<double> FindGrooveCentre(const Eigen::Vector3d& p, const Eigen::Vector3d& t,
                                       const std::vector<Eigen::Vector3f>& groove,
                                       const SpatialGrid& grid, double w, double search_mm,
                                       const std::function<bool(std::uint32_t)>& keep = nullptr);

}  // namespace inkcell::planning
