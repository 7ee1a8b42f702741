// Statistical outlier removal on a radius neighbourhood (seed paper §2.1.1).
//
// For every point the mean distance d̄ᵢ to its neighbours within `radius_mm` is computed; points
// with fewer than `min_neighbors` neighbours are removed, then those with d̄ᵢ > μ + α·σ (μ, σ over
// the remaining points).
//
//   inkcell::scan::OutlierOptions options;                // r = 5 mm, α = 1
//   inkcell::scan::OutlierResult r = inkcell::scan::RemoveOutliers(points, options);
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "Eigen/Core"
#include "absl/status/status.h"

namespace inkcell::scan {

struct OutlierOptions {
  double radius_mm = 5.0;  ///< neighbourhood radius, mm
  double alpha = 1.0;      ///< threshold μ + α·σ on the mean neighbour distance
  int min_neighbors = 8;   ///< fewer neighbours than this ⇒ outlier
  absl::Status Validate() const;
};

struct OutlierResult {
  std::vector<Eigen::Vector3f> kept;
  std::size_t removed_sparse = 0;     ///< too few neighbours
  std::size_t removed_statistic = 0;  ///< d̄ above the threshold
  /// The points the d̄ test removed (not the sparse ones), input order. On a clean scan these are
  /// mostly surface points: σ is small (≈ 0.08 mm at μ ≈ 3.4 mm for a 1.5 mm voxel grid), so
  /// μ + σ cuts ~16 % of the surface at random.
  std::vector<Eigen::Vector3f> statistic_outliers;
  double mean_distance_mm = 0;    ///< μ
  double stddev_distance_mm = 0;  ///< σ
};

OutlierResult RemoveOutliers(const std::vector<Eigen::Vector3f>& points,
                             const OutlierOptions& options);

}  // namespace inkcell::scan
