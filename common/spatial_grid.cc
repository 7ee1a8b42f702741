#include "common/spatial_grid.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace inkcell {

SpatialGrid::SpatialGrid(const std::vector<Eigen::Vector3f>& points, float cell_size)
    : cell_size_(cell_size), inv_cell_(1.0f / cell_size) {
  const std::size_t n = points.size();
  order_.resize(n);
  if (n == 0) return;
  // Integer cell per point and the box they span.
  std::vector<int> cx(n), cy(n), cz(n);
  int lo[3] = {std::numeric_limits<int>::max(), std::numeric_limits<int>::max(),
               std::numeric_limits<int>::max()};
  int hi[3] = {std::numeric_limits<int>::min(), std::numeric_limits<int>::min(),
               std::numeric_limits<int>::min()};
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f& p = points[i];
    cx[i] = Coord(p.x()), cy[i] = Coord(p.y()), cz[i] = Coord(p.z());
    lo[0] = std::min(lo[0], cx[i]), hi[0] = std::max(hi[0], cx[i]);
    lo[1] = std::min(lo[1], cy[i]), hi[1] = std::max(hi[1], cy[i]);
    lo[2] = std::min(lo[2], cz[i]), hi[2] = std::max(hi[2], cz[i]);
  }
  const double sx = static_cast<double>(hi[0]) - lo[0] + 1,
               sy = static_cast<double>(hi[1]) - lo[1] + 1,
               sz = static_cast<double>(hi[2]) - lo[2] + 1;
  // The same order as sorting (PackCell key, index): x major, then y, then z, and points of one
  // cell by index, so queries visit neighbours in the same order on either path.
  if (sx * sy * sz <= 16.0 * static_cast<double>(n) + 65536.0) {
    // A box of at most a few cells per point (a ball's surface at any useful cell size): a
    // counting sort over the box, linear and allocation-light, and queries index the box.
    const auto ny = static_cast<std::size_t>(sy), nz = static_cast<std::size_t>(sz);
    const std::size_t cells = static_cast<std::size_t>(sx) * ny * nz;
    std::vector<std::uint32_t> dense(n);
    start_.assign(cells + 1, 0);
    for (std::size_t i = 0; i < n; ++i) {
      dense[i] = static_cast<std::uint32_t>(
          (static_cast<std::size_t>(cx[i] - lo[0]) * ny + static_cast<std::size_t>(cy[i] - lo[1])) *
              nz +
          static_cast<std::size_t>(cz[i] - lo[2]));
      ++start_[dense[i] + 1];
    }
    for (std::size_t c = 0; c < cells; ++c) start_[c + 1] += start_[c];
    std::vector<std::uint32_t> fill(start_.begin(), start_.end() - 1);
    for (std::size_t i = 0; i < n; ++i) order_[fill[dense[i]]++] = static_cast<std::uint32_t>(i);
    Gather(points);
    for (int a = 0; a < 3; ++a) lo_[a] = lo[a];
    size_[0] = static_cast<std::int64_t>(sx);
    size_[1] = static_cast<std::int64_t>(sy);
    size_[2] = static_cast<std::int64_t>(sz);
    return;
  }
  cells_.reserve(n / 4 + 16);
  std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed(n);
  for (std::uint32_t i = 0; i < n; ++i) keyed[i] = {Key(cx[i], cy[i], cz[i]), i};
  std::sort(keyed.begin(), keyed.end());
  std::uint32_t begin = 0;
  for (std::uint32_t k = 0; k < keyed.size(); ++k) {
    order_[k] = keyed[k].second;
    if (k + 1 == keyed.size() || keyed[k + 1].first != keyed[k].first) {
      cells_.emplace(keyed[k].first, std::make_pair(begin, k + 1));
      begin = k + 1;
    }
  }
  Gather(points);
}

void SpatialGrid::Gather(const std::vector<Eigen::Vector3f>& points) {
  x_.resize(order_.size());
  y_.resize(order_.size());
  z_.resize(order_.size());
  for (std::size_t k = 0; k < order_.size(); ++k) {
    const Eigen::Vector3f& p = points[order_[k]];
    x_[k] = p.x(), y_[k] = p.y(), z_[k] = p.z();
  }
}

}  // namespace inkcell
