// A uniform grid over a point array, for fixed-radius neighbour queries: a box of cells indexed
// directly, or hashed cells when the points are far-flung.
//
// Cheaper than a k-d tree for the clouds we see (near-uniform density on a sphere, query radius
// close to the cell size): building is one sort, a query visits the cells its bounding box
// touches. The grid keeps its own copy of the points, sorted by cell (12 bytes a point), so a
// query reads memory in a row instead of gathering through an index.
//
//   inkcell::SpatialGrid grid(cloud.points, /*cell_size=*/5.0f);
//   grid.ForEachWithin(q, 5.0f, [&](std::uint32_t i, float d2) { ... });
#pragma once

#include <algorithm>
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
  /// when it is one of the points; squared_distance = dx² + dy² + dz² in float, in that order)
  /// in the grid's cell order. Any radius ≥ 0; a query visits the cells its bounding box touches,
  /// about (2·radius / cell_size + 1)³ of them.
  template <typename Fn>
  void ForEachWithin(const Eigen::Vector3f& q, float radius, Fn&& fn) const {
    const float r2 = radius * radius;
    // A run of points in chunks: the distances and the list of those within the radius first,
    // branch-free (whether a point is near is a coin toss the branch predictor loses), then
    // the calls.
    ForEachRun(q, radius, [&](std::uint32_t begin, std::uint32_t end) {
      constexpr std::uint32_t kChunk = 64;
      float d2[kChunk];
      std::uint32_t hit[kChunk];
      for (std::uint32_t k0 = begin; k0 < end; k0 += kChunk) {
        const std::uint32_t m = std::min(kChunk, end - k0);
        Distances(q, k0, m, d2);
        std::uint32_t hits = 0;
        for (std::uint32_t j = 0; j < m; ++j) {
          hit[hits] = j;
          hits += d2[j] <= r2 ? 1u : 0u;
        }
        for (std::uint32_t h = 0; h < hits; ++h) fn(order_[k0 + hit[h]], d2[hit[h]]);
      }
      return false;
    });
  }

  /// Whether any point lies within `radius` of `q`; stops at the first run holding one.
  bool AnyWithin(const Eigen::Vector3f& q, float radius) const {
    const float r2 = radius * radius;
    return ForEachRun(q, radius, [&](std::uint32_t begin, std::uint32_t end) {
      constexpr std::uint32_t kChunk = 64;
      float d2[kChunk];
      for (std::uint32_t k0 = begin; k0 < end; k0 += kChunk) {
        const std::uint32_t m = std::min(kChunk, end - k0);
        Distances(q, k0, m, d2);
        bool any = false;
        for (std::uint32_t j = 0; j < m; ++j) any |= d2[j] <= r2;
        if (any) return true;
      }
      return false;
    });
  }

  float cell_size() const { return cell_size_; }

 private:
  // Calls run(begin, end) for the runs of sorted points in the cells the box of `radius` about
  // q touches, in the grid's order (x major, then y, then z): the same points in the same order
  // for any cell size, fewer cells for a small radius. Stops when run returns true, and says so.
  template <typename Run>
  bool ForEachRun(const Eigen::Vector3f& q, float radius, Run&& run) const {
    const int x0 = Coord(q.x() - radius), x1 = Coord(q.x() + radius);
    const int y0 = Coord(q.y() - radius), y1 = Coord(q.y() + radius);
    const int z0 = Coord(q.z() - radius), z1 = Coord(q.z() + radius);
    if (!start_.empty()) {
      // Dense box: the cells along z of one (x, y) are one run of the sorted points.
      const std::int64_t zl = std::max<std::int64_t>(std::int64_t{z0} - lo_[2], 0),
                         zh = std::min<std::int64_t>(std::int64_t{z1} - lo_[2], size_[2] - 1);
      if (zl > zh) return false;
      const std::int64_t xl = std::max<std::int64_t>(std::int64_t{x0} - lo_[0], 0),
                         xh = std::min<std::int64_t>(std::int64_t{x1} - lo_[0], size_[0] - 1);
      const std::int64_t yl = std::max<std::int64_t>(std::int64_t{y0} - lo_[1], 0),
                         yh = std::min<std::int64_t>(std::int64_t{y1} - lo_[1], size_[1] - 1);
      for (std::int64_t x = xl; x <= xh; ++x) {
        for (std::int64_t y = yl; y <= yh; ++y) {
          const std::size_t base = static_cast<std::size_t>((x * size_[1] + y) * size_[2]);
          if (run(start_[base + static_cast<std::size_t>(zl)],
                  start_[base + static_cast<std::size_t>(zh) + 1])) {
            return true;
          }
        }
      }
      return false;
    }
    for (int x = x0; x <= x1; ++x) {
      for (int y = y0; y <= y1; ++y) {
        for (int z = z0; z <= z1; ++z) {
          auto it = cells_.find(Key(x, y, z));
          if (it != cells_.end() && run(it->second.first, it->second.second)) return true;
        }
      }
    }
    return false;
  }
  // Squared distances from q of the m sorted points from k0 (dx² + dy² + dz², in that order).
  void Distances(const Eigen::Vector3f& q, std::uint32_t k0, std::uint32_t m, float* d2) const {
    const float* __restrict x = &x_[k0];
    const float* __restrict y = &y_[k0];
    const float* __restrict z = &z_[k0];
    for (std::uint32_t j = 0; j < m; ++j) {
      const float dx = x[j] - q.x(), dy = y[j] - q.y(), dz = z[j] - q.z();
      d2[j] = dx * dx + dy * dy + dz * dz;
    }
  }
  int Coord(float v) const {  // floor, without a libm call
    const float f = v * inv_cell_;
    const int t = static_cast<int>(f);
    return t - (static_cast<float>(t) > f ? 1 : 0);
  }
  static std::uint64_t Key(int x, int y, int z) { return PackCell(x, y, z); }
  void Gather(const std::vector<Eigen::Vector3f>& points);  // x_, y_, z_ from order_

  float cell_size_;
  float inv_cell_;
  std::vector<std::uint32_t> order_;  // point indices sorted by cell
  // The points in that order, one array a coordinate: a query reads them in a row, and its
  // distances vectorise.
  std::vector<float> x_, y_, z_;
  // A box of few cells per point: start_[c]..start_[c + 1] are cell c's points (x major, then y,
  // then z, over the box lo_ + [0, size_)), and cells_ stays empty. Otherwise start_ is empty.
  std::vector<std::uint32_t> start_;
  std::int64_t lo_[3] = {0, 0, 0}, size_[3] = {0, 0, 0};
  absl::flat_hash_map<std::uint64_t, std::pair<std::uint32_t, std::uint32_t>> cells_;
};

}  // namespace inkcell
