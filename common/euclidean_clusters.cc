#include "common/euclidean_clusters.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>

#include "common/grid_key.h"

namespace inkcell {
namespace {

// Union-find over point indices (union by size, path halving).
class Components {
 public:
  explicit Components(std::size_t n) : parent_(n), size_(n, 1) {
    std::iota(parent_.begin(), parent_.end(), 0u);
  }
  std::uint32_t Find(std::uint32_t i) {
    while (parent_[i] != i) i = parent_[i] = parent_[parent_[i]];
    return i;
  }
  void Union(std::uint32_t a, std::uint32_t b) {
    a = Find(a), b = Find(b);
    if (a == b) return;
    if (size_[a] < size_[b]) std::swap(a, b);
    parent_[b] = a;
    size_[a] += size_[b];
  }

 private:
  std::vector<std::uint32_t> parent_, size_;
};

}  // namespace

std::vector<int> EuclideanClusters(const std::vector<Eigen::Vector3f>& points, double tolerance_mm,
                                   std::vector<std::size_t>* sizes) {
  const std::size_t n = points.size();
  if (sizes != nullptr) sizes->clear();
  if (n == 0) return {};
  const float tol = static_cast<float>(tolerance_mm);
  const float r2 = tol * tol;
  // Cells of edge tol/√3 (a little less, for rounding): two points of one cell are within tol,
  // so a cell is connected in itself, and two cells are joined by the first pair within tol
  // found between them (cells up to two apart on each axis can hold one). One test per pair of
  // cells where a query per point visited every neighbour, and no hashing: the cells sorted in
  // (x, y, z) order are swept once per neighbour column.
  const double inv = std::sqrt(3.0) / (0.999 * tolerance_mm);
  struct Cell {
    std::int64_t x, y, z;
    std::uint32_t begin, end;  // its points in `sorted`
  };
  auto before = [](const Cell& a, std::int64_t x, std::int64_t y, std::int64_t z) {
    return a.x != x ? a.x < x : a.y != y ? a.y < y : a.z < z;
  };
  std::vector<Cell> point_cell(n);
  bool packable = true;  // every cell within PackCell's ±2^20, where its key order is (x, y, z)
  constexpr std::int64_t kPackable = (std::int64_t{1} << 20) - 4;
  for (std::uint32_t i = 0; i < n; ++i) {
    const Eigen::Vector3f& p = points[i];
    Cell& c = point_cell[i];
    c = {FloorToInt64(p.x() * inv), FloorToInt64(p.y() * inv), FloorToInt64(p.z() * inv), i, 0};
    packable &= std::abs(c.x) < kPackable && std::abs(c.y) < kPackable && std::abs(c.z) < kPackable;
  }
  std::vector<std::uint32_t> by_cell(n);
  if (packable) {  // one 64-bit key a point: a sort of contiguous pairs
    std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed(n);
    for (std::uint32_t i = 0; i < n; ++i) {
      const Cell& c = point_cell[i];
      keyed[i] = {PackCell(c.x, c.y, c.z), i};
    }
    std::sort(keyed.begin(), keyed.end());
    for (std::size_t k = 0; k < n; ++k) by_cell[k] = keyed[k].second;
  } else {
    std::iota(by_cell.begin(), by_cell.end(), 0u);
    std::sort(by_cell.begin(), by_cell.end(), [&](std::uint32_t a, std::uint32_t b) {
      const Cell& p = point_cell[a];
      const Cell& q = point_cell[b];
      return before(p, q.x, q.y, q.z) || (!before(q, p.x, p.y, p.z) && a < b);
    });
  }
  std::vector<Eigen::Vector3f> sorted(n);
  for (std::size_t k = 0; k < n; ++k) sorted[k] = points[by_cell[k]];
  std::vector<Cell> cells;  // in (x, y, z) order
  for (std::uint32_t k = 0; k < n;) {
    const Cell& c = point_cell[by_cell[k]];
    std::uint32_t e = k + 1;
    while (e < n && point_cell[by_cell[e]].x == c.x && point_cell[by_cell[e]].y == c.y &&
           point_cell[by_cell[e]].z == c.z) {
      ++e;
    }
    cells.push_back({c.x, c.y, c.z, k, e});
    k = e;
  }
  Components comp(n);  // over sorted positions
  for (const Cell& c : cells) {
    for (std::uint32_t k = c.begin + 1; k < c.end; ++k) comp.Union(c.begin, k);
  }
  // The neighbours "after" a cell in (x, y, z) order, as 13 columns (dx, dy) with a z range:
  // each is a run of `cells`, found by a pointer that only moves forward as the cell does.
  struct Column {
    int dx, dy, dz0, dz1;
  };
  std::vector<Column> columns = {{0, 0, 1, 2}, {0, 1, -2, 2}, {0, 2, -2, 2}};
  for (int dx = 1; dx <= 2; ++dx) {
    for (int dy = -2; dy <= 2; ++dy) columns.push_back({dx, dy, -2, 2});
  }
  std::vector<std::size_t> at(columns.size(), 0);
  for (const Cell& a : cells) {
    for (std::size_t c = 0; c < columns.size(); ++c) {
      const Column& col = columns[c];
      const std::int64_t x = a.x + col.dx, y = a.y + col.dy;
      std::size_t& q = at[c];
      while (q < cells.size() && before(cells[q], x, y, a.z + col.dz0)) ++q;
      for (std::size_t k = q; k < cells.size() && before(cells[k], x, y, a.z + col.dz1 + 1); ++k) {
        const Cell& b = cells[k];
        if (comp.Find(a.begin) == comp.Find(b.begin)) continue;
        bool joined = false;
        for (std::uint32_t i = a.begin; i < a.end && !joined; ++i) {
          for (std::uint32_t j = b.begin; j < b.end; ++j) {
            if ((sorted[j] - sorted[i]).squaredNorm() <= r2) {
              joined = true;
              break;
            }
          }
        }
        if (joined) comp.Union(a.begin, b.begin);
      }
    }
  }
  // Labels as a flood fill from the first point of each cluster gives them: clusters in order
  // of their first point, then renumbered by decreasing size (stable, so ties by first point).
  std::vector<std::uint32_t> root(n);
  for (std::size_t k = 0; k < n; ++k) root[by_cell[k]] = comp.Find(static_cast<std::uint32_t>(k));
  std::vector<int> raw_id(n, -1);  // per root (a sorted position): the cluster's number
  std::vector<std::size_t> raw_sizes;
  std::vector<int> label(n);
  for (std::size_t i = 0; i < n; ++i) {
    int& id = raw_id[root[i]];
    if (id < 0) {
      id = static_cast<int>(raw_sizes.size());
      raw_sizes.push_back(0);
    }
    label[i] = id;
    ++raw_sizes[id];
  }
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
