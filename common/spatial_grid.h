// A uniform hashed grid over a point array, for fixed-radius neighbour queries.
//
// Cheaper than a k-d tree for the clouds we see (near-uniform density on a sphere, query radius
// close to the cell size): building is one sort, a query visits the 27 cells around the query.
// The grid keeps its own copy of the points, sorted by cell (12 bytes a point), so a query reads
// memory in a row instead of gathering through an index.
//
//   inkcell::SpatialGrid grid(cloud.points, /*cell_size=*/5.0f);
//   grid.ForEachWithin(q, 5.0f, [&](std::uint32_t i, float d2) { ... });
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "Eigen/Core"
#include "absl/container/flat_hash_map.h"
#include "common/grid_key.h"

namespace inkcell {

class SpatialGrid {
 public:
  /// Indexes `points` (units of the points, e.g. mm) with cubic cells of `cell_size` (> 0).
  SpatialGrid(const std::vector<Eigen::Vector3f>& points, float cell_size);

  /// Calls fn(index, squared_distance) for every point within `radius` of `q` (q itself included
  /// when it is one of the points). `radius` must be ≤ cell_size.
  template <typename Fn>
  void ForEachWithin(const Eigen::Vector3f& q, float radius, Fn&& fn) const {
    const float r2 = radius * radius;
    const int cx = Coord(q.x()), cy = Coord(q.y()), cz = Coord(q.z());
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dz = -1; dz <= 1; ++dz) {
          auto it = cells_.find(Key(cx + dx, cy + dy, cz + dz));
          if (it == cells_.end()) continue;
          for (std::uint32_t k = it->second.first; k < it->second.second; ++k) {
            const float d2 = (sorted_[k] - q).squaredNorm();
            if (d2 <= r2) fn(order_[k], d2);
          }
        }
      }
    }
  }

  float cell_size() const { return cell_size_; }

 private:
  int Coord(float v) const {  // floor, without a libm call
    const float f = v * inv_cell_;
    const int t = static_cast<int>(f);
    return t - (static_cast<float>(t) > f ? 1 : 0);
  }
  static std::uint64_t Key(int x, int y, int z) { return PackCell(x, y, z); }
  void Gather(const std::vector<Eigen::Vector3f>& points);  // sorted_ from order_

  float cell_size_;
  float inv_cell_;
  std::vector<std::uint32_t> order_;     // point indices sorted by cell
  std::vector<Eigen::Vector3f> sorted_;  // the points in that order: a query reads them in a row
  absl::flat_hash_map<std::uint64_t, std::pair<std::uint32_t, std::uint32_t>> cells_;
};

}  // namespace inkcell
