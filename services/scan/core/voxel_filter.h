// Voxel downsampling: one centroid per occupied cubic voxel (seed paper §2.1.1, Eq. A1–A2).
//
//   inkcell::scan::VoxelOptions options;                   // leaf 1.5 mm
//   std::vector<Eigen::Vector3f> out = inkcell::scan::VoxelDownsample(points, options);
#pragma once

#include <cstdint>
#include <vector>

#include "Eigen/Core"
#include "absl/status/status.h"

namespace inkcell::scan {

struct VoxelOptions {
  double leaf_mm = 1.5;  ///< voxel edge length, mm
  absl::Status Validate() const;
};

/// The input points voxel by voxel: voxel v (the v-th centroid) holds points[order[k]] for k in
/// [start[v], start[v + 1]). Every point of a voxel lies within leaf_mm·√3 of its centroid.
struct VoxelMembers {
  std::vector<std::uint32_t> order;
  std::vector<std::uint32_t> start;  // one more than there are voxels
};

/// Returns the centroid of the points in every occupied voxel, ordered by voxel (deterministic).
/// Accumulates in double so large coordinates keep sub-micrometre precision. With `members`,
/// also which points each voxel holds (left empty for a far-flung cloud, whose voxels are
/// hashed).
std::vector<Eigen::Vector3f> VoxelDownsample(const std::vector<Eigen::Vector3f>& points,
                                             const VoxelOptions& options,
                                             VoxelMembers* members = nullptr);

}  // namespace inkcell::scan
