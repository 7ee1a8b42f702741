// Euclidean clustering: connected components of the graph "distance ≤ tolerance".
//
//   std::vector<std::size_t> sizes;
//   std::vector<int> label = inkcell::EuclideanClusters(points, 3.0, &sizes);
//   // label[i] = 0 for the largest cluster, 1 for the next, ...
#pragma once

#include <cstddef>
#include <vector>

#include "Eigen/Core"

namespace inkcell {

/// Returns one label per point (0-based, clusters numbered by decreasing size, ties by first
/// point) and, when `sizes` is given, the size of every cluster. `tolerance_mm` > 0.
std::vector<int> EuclideanClusters(const std::vector<Eigen::Vector3f>& points, double tolerance_mm,
                                   std::vector<std::size_t>* sizes);

}  // namespace inkcell
