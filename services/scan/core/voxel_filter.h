// Voxel downsampling: one centroid per occupied cubic voxel (seed paper §2.1.1, Eq. A1–A2).
//
//   inkcell::scan::VoxelOptions options;                   // leaf 1.5 mm
//   std::vector<Eigen::Vector3f> out = inkcell::scan::VoxelDownsample(points, options);
#pragma once

#include <vector>

#include "Eigen/Core"
#include "absl/status/status.h"

namespace inkcell::scan {

struct VoxelOptions {
  double leaf_mm = 1.5;  ///< voxel edge length, mm
  absl::Status Validate() const;
};

/// Returns the centroid of the points in every occupied voxel, ordered by voxel (deterministic).
/// Accumulates in double so large coordinates keep sub-micrometre precision.
std::vector<Eigen::Vector3f> VoxelDownsample(const std::vector<Eigen::Vector3f>& points,
                                             const VoxelOptions& options);

}  // namespace inkcell::scan
