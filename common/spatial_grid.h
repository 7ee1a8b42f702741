// A uniform hashed grid over a point array, for fixed-radius neighbour queries.
//
// Cheaper than a k-d tree for the clouds we see (near-uniform density on a sphere, query radius
// close to the cell size): building is one sort, a query visits the 27 cells around the query.
// The grid keeps a pointer to the points: they must outlive it and not move.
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
            const std::uint32_t i = order_[k];
            const float d2 = (points_[i] - q).squaredNorm();
            if (d2 <= r2) fn(i, d2);
          }
        }
      }
    }
  }

  float cell_size() const { return cell_size_; }

 private:
  int Coord(float v) const { return static_cast<int>(std::floor(v * inv_cell_)); }
  static std::uint64_t Key(int x, int y, int z) { return PackCell(x, y, z); }

  const std::vector<Eigen::Vector3f>& points_;
  float cell_size_;
  float inv_cell_;
  std::vector<std::uint32_t> order_;  // point indices sorted by cell
  absl::flat_hash_map<std::uint64_t, std::pair<std::uint32_t, std::uint32_t>> cells_;
};

}  // namespace inkcell
