#include "common/euclidean_clusters.h"

#include <algorithm>
#include <cstdint>
#include <numeric>

#include "common/spatial_grid.h"

namespace inkcell {

std::vector<int> EuclideanClusters(const std::vector<Eigen::Vector3f>& points, double tolerance_mm,
                                   std::vector<std::size_t>* sizes) {
  const float tol = static_cast<float>(tolerance_mm);
  SpatialGrid grid(points, tol);
  std::vector<int> label(points.size(), -1);
  std::vector<std::size_t> raw_sizes;
  std::vector<std::uint32_t> stack;
  for (std::uint32_t seed = 0; seed < points.size(); ++seed) {
    if (label[seed] >= 0) continue;
    const int id = static_cast<int>(raw_sizes.size());
    std::size_t size = 0;
    label[seed] = id;
    stack.push_back(seed);
    while (!stack.empty()) {
      const std::uint32_t i = stack.back();
      stack.pop_back();
      ++size;
      grid.ForEachWithin(points[i], tol, [&](std::uint32_t j, float) {
        if (label[j] < 0) {
          label[j] = id;
          stack.push_back(j);
        }
      });
    }
    raw_sizes.push_back(size);
  }
  // Renumber by decreasing size (ties by first point) so labels are stable and meaningful.
  std::vector<int> order(raw_sizes.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return raw_sizes[a] > raw_sizes[b]; });
  std::vector<int> rank(raw_sizes.size());
  for (std::size_t k = 0; k < order.size(); ++k) rank[order[k]] = static_cast<int>(k);
  for (int& l : label) l = rank[l];
  if (sizes != nullptr) {
    sizes->resize(raw_sizes.size());
    for (std::size_t k = 0; k < order.size(); ++k) (*sizes)[k] = raw_sizes[order[k]];
  }
  return label;
}

}  // namespace inkcell
