#include "common/euclidean_clusters.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>

#include "absl/container/flat_hash_map.h"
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
  // cells where a query per point visited every neighbour.
  const double inv = std::sqrt(3.0) / (0.999 * tolerance_mm);
  std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed(n);
  for (std::uint32_t i = 0; i < n; ++i) keyed[i] = {CellKey(points[i], inv), i};
  std::sort(keyed.begin(), keyed.end());
  std::vector<Eigen::Vector3f> sorted(n);
  for (std::size_t k = 0; k < n; ++k) sorted[k] = points[keyed[k].second];
  absl::flat_hash_map<std::uint64_t, std::pair<std::uint32_t, std::uint32_t>> cells;
  for (std::uint32_t k = 0; k < n;) {
    std::uint32_t e = k;
    while (e < n && keyed[e].first == keyed[k].first) ++e;
    cells.emplace(keyed[k].first, std::make_pair(k, e));
    k = e;
  }
  Components comp(n);  // over sorted positions
  for (const auto& [key, range] : cells) {
    for (std::uint32_t k = range.first + 1; k < range.second; ++k) comp.Union(range.first, k);
  }
  for (const auto& [key, a] : cells) {
    const Eigen::Vector3f& q = sorted[a.first];
    for (int dz = 0; dz <= 2; ++dz) {
      for (int dy = dz == 0 ? 0 : -2; dy <= 2; ++dy) {
        for (int dx = dz == 0 && dy == 0 ? 1 : -2; dx <= 2; ++dx) {
          auto it = cells.find(CellKey(q, inv, dx, dy, dz));
          if (it == cells.end()) continue;
          const auto b = it->second;
          if (comp.Find(a.first) == comp.Find(b.first)) continue;
          bool joined = false;
          for (std::uint32_t i = a.first; i < a.second && !joined; ++i) {
            for (std::uint32_t j = b.first; j < b.second; ++j) {
              if ((sorted[j] - sorted[i]).squaredNorm() <= r2) {
                joined = true;
                break;
              }
            }
          }
          if (joined) comp.Union(a.first, b.first);
        }
      }
    }
  }
  // Labels as a flood fill from the first point of each cluster gives them: clusters in order
  // of their first point, then renumbered by decreasing size (stable, so ties by first point).
  std::vector<std::uint32_t> root(n);
  for (std::size_t k = 0; k < n; ++k)
    root[keyed[k].second] = comp.Find(static_cast<std::uint32_t>(k));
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
