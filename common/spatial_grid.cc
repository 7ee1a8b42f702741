#include "common/spatial_grid.h"

#include <algorithm>
#include <cmath>

namespace inkcell {

SpatialGrid::SpatialGrid(const std::vector<Eigen::Vector3f>& points, float cell_size)
    : points_(points), cell_size_(cell_size), inv_cell_(1.0f / cell_size) {
  std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed(points.size());
  for (std::uint32_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3f& p = points[i];
    keyed[i] = {Key(Coord(p.x()), Coord(p.y()), Coord(p.z())), i};
  }
  std::sort(keyed.begin(), keyed.end());
  order_.resize(points.size());
  cells_.reserve(points.size() / 4 + 16);
  std::uint32_t begin = 0;
  for (std::uint32_t k = 0; k < keyed.size(); ++k) {
    order_[k] = keyed[k].second;
    if (k + 1 == keyed.size() || keyed[k + 1].first != keyed[k].first) {
      cells_.emplace(keyed[k].first, std::make_pair(begin, k + 1));
      begin = k + 1;
    }
  }
}

}  // namespace inkcell
