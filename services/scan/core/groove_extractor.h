// Groove points, then Euclidean clustering so only the connected groove network is kept.
//
// Input points are centred on the fitted sphere (origin = centre). With a LocalSurface (the
// default in the scan stage) a point is a groove candidate when it lies between
// relief_threshold_mm and max_depth_mm below the panel surface around it: a valley at the groove's
// width scale, whatever the panels do (pillowed, out of round). Without one, the seed paper's
// test (§2.1.3): R − max_depth_mm < ‖p‖ < R − depth_threshold_mm. Candidates are clustered with
// `cluster_tolerance_mm`; clusters smaller than `min_cluster_fraction` of the largest (or than
// `min_cluster_points`) are dropped: isolated noise under the surface, not grooves.
//
//   inkcell::scan::GrooveOptions options;                       // δ = 0.5 mm
//   inkcell::scan::GrooveResult g = inkcell::scan::ExtractGrooves(centred, radius, options);
#pragma once

#include <cstddef>
#include <vector>

#include "Eigen/Core"
#include "absl/status/status.h"
#include "services/scan/core/local_surface.h"

namespace inkcell::scan {

struct GrooveOptions {
  double depth_threshold_mm = 0.5;      ///< δ: candidates lie deeper than this below the sphere
  double relief_threshold_mm = 0.3;     ///< with a LocalSurface: this far below the panels
  double max_depth_mm = 6.0;            ///< deeper than this is not a groove (interior junk)
  double cluster_tolerance_mm = 3.0;    ///< Euclidean clustering distance
  double min_cluster_fraction = 0.01;   ///< keep clusters ≥ this share of the largest one
  std::size_t min_cluster_points = 10;  ///< and with at least this many points
  /// Isolated candidates (fewer than `min_neighbors` others in their cubic cell of edge
  /// `neighbor_cell_mm`) are dropped before clustering: stray returns below the surface, not
  /// groove. 0 disables.
  int min_neighbors = 0;
  double neighbor_cell_mm = 1.5;
  absl::Status Validate() const;
};

struct GrooveResult {
  std::vector<Eigen::Vector3f> points;  ///< kept groove points, same frame as the input
  std::size_t candidates = 0;           ///< points passing the radial test
  std::size_t link_candidates = 0;      ///< `link_only` points passing it
  std::size_t clusters_found = 0;       ///< clusters holding at least one candidate
  std::size_t clusters_kept = 0;
  std::size_t largest_cluster = 0;  ///< candidates (not link points) of the largest
};

/// Full-resolution groove points: the points of `points` (scan frame, not centred) that pass the
/// groove test (relief below `surface`, or the radial window without one) and lie in or next
/// to a cell (edge `cell_mm`) holding one of `groove_seed` (centred groove points from the
/// cleaned voxel cloud, which already passed outlier removal and clustering). Returns them
/// centred. About 7× denser than the voxel-level result at 1.5 mm, for the centreline fit.
std::vector<Eigen::Vector3f> DenseGroovePoints(const std::vector<Eigen::Vector3f>& points,
                                               const Eigen::Vector3f& center, double radius_mm,
                                               const std::vector<Eigen::Vector3f>& groove_seed,
                                               double cell_mm, const GrooveOptions& options,
                                               const LocalSurface* surface = nullptr);

/// `centred` are points with the sphere centre at the origin; `radius_mm` the fitted radius;
/// `surface` (optional) the panel surface of the same points. `link_only` (optional, same frame):
/// points that pass the same groove test join clusters (connect candidates, count for nothing)
/// but are never returned: surface points an outlier test removed, which must not cut the groove
/// network into pieces too small to keep.
GrooveResult ExtractGrooves(const std::vector<Eigen::Vector3f>& centred, double radius_mm,
                            const GrooveOptions& options, const LocalSurface* surface = nullptr,
                            const std::vector<Eigen::Vector3f>* link_only = nullptr);

}  // namespace inkcell::scan
