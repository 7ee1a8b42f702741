#include "services/scan/core/outlier_filter.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "common/spatial_grid.h"

namespace inkcell::scan {

absl::Status OutlierOptions::Validate() const {
  if (!std::isfinite(radius_mm) || radius_mm <= 0.0 || radius_mm > 100.0) {
    return absl::InvalidArgumentError(
        absl::StrCat("outlier radius_mm must be in (0, 100] mm, got ", radius_mm));
  }
  if (!std::isfinite(alpha) || alpha <= 0.0) {
    return absl::InvalidArgumentError(absl::StrCat("outlier alpha must be > 0, got ", alpha));
  }
  if (min_neighbors < 0 || min_neighbors > 10000) {
    return absl::InvalidArgumentError(
        absl::StrCat("outlier min_neighbors must be in [0, 10000], got ", min_neighbors));
  }
  return absl::OkStatus();
}

namespace {

// Neighbour statistics by cell pairs: points are sorted into cubic cells of edge r (struct of
// arrays, contiguous per cell), and every pair of neighbouring cells is visited once, each pair
// of points within r adding its distance to both points. Half the distance computations of a
// per-point query, and the inner loop runs over contiguous floats.
struct CellSorted {
  std::vector<float> x, y, z;
  std::vector<std::uint32_t> index;  // original index of each sorted point
  std::vector<std::uint32_t> start;  // per cell, first sorted point; size cells + 1
  int nx = 0, ny = 0, nz = 0;
};

bool SortIntoCells(const std::vector<Eigen::Vector3f>& pts, float r, CellSorted* out) {
  Eigen::Vector3f lo = pts[0], hi = pts[0];
  for (const auto& p : pts) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const Eigen::Vector3f ext = (hi - lo) / r;
  const double cells =
      (std::floor(ext.x()) + 1.0) * (std::floor(ext.y()) + 1.0) * (std::floor(ext.z()) + 1.0);
  if (cells > 16e6) return false;  // sparse, far-flung cloud: use the hashed grid
  out->nx = static_cast<int>(ext.x()) + 1;
  out->ny = static_cast<int>(ext.y()) + 1;
  out->nz = static_cast<int>(ext.z()) + 1;
  const std::size_t nc = static_cast<std::size_t>(out->nx) * out->ny * out->nz;
  std::vector<std::uint32_t> cell(pts.size());
  out->start.assign(nc + 1, 0);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const Eigen::Vector3f q = (pts[i] - lo) / r;
    const int ix = std::min(static_cast<int>(q.x()), out->nx - 1);
    const int iy = std::min(static_cast<int>(q.y()), out->ny - 1);
    const int iz = std::min(static_cast<int>(q.z()), out->nz - 1);
    cell[i] =
        static_cast<std::uint32_t>((static_cast<std::size_t>(iz) * out->ny + iy) * out->nx + ix);
    ++out->start[cell[i] + 1];
  }
  for (std::size_t c = 0; c < nc; ++c) out->start[c + 1] += out->start[c];
  std::vector<std::uint32_t> fill(out->start.begin(), out->start.end() - 1);
  out->x.resize(pts.size());
  out->y.resize(pts.size());
  out->z.resize(pts.size());
  out->index.resize(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const std::uint32_t k = fill[cell[i]]++;
    out->x[k] = pts[i].x();
    out->y[k] = pts[i].y();
    out->z[k] = pts[i].z();
    out->index[k] = static_cast<std::uint32_t>(i);
  }
  return true;
}

// For every point i of [a0, a1) (cell-sorted arrays), the distances to the points of [b0, b1)
// (to those after i when `after`), those within r (r2 = r²) added to s and counted in c on both
// sides. The inner loop is branch-free, so it vectorises (a far pair adds exactly 0); i's own sum
// runs in eight lanes (a serial float sum is a chain of dependent adds) from `dist`, scratch of
// at least b1 − b0 floats. A block a call: a call per point cost more than its short runs.
// Not inlined: inlined, the restrict qualifiers are lost and the loop no longer vectorises.
[[gnu::noinline]] void AddBlockDistances(const float* __restrict x, const float* __restrict y,
                                         const float* __restrict z, std::uint32_t a0,
                                         std::uint32_t a1, std::uint32_t b0, std::uint32_t b1,
                                         bool after, float r2, float* __restrict s,
                                         int* __restrict c, float* __restrict dist) {
  for (std::uint32_t i = a0; i < a1; ++i) {
    const std::uint32_t j0 = after ? i + 1 : b0;
    if (j0 >= b1) continue;
    const float xi = x[i], yi = y[i], zi = z[i];
    int count = 0;
    for (std::uint32_t j = j0; j < b1; ++j) {
      const float dx = x[j] - xi, dy = y[j] - yi, dz = z[j] - zi;
      const float d2 = dx * dx + dy * dy + dz * dz;
      const int in = d2 <= r2 ? 1 : 0;
      const float d = in != 0 ? std::sqrt(d2) : 0.0f;
      dist[j - j0] = d;
      s[j] += d;
      c[j] += in;
      count += in;
    }
    constexpr std::uint32_t kLanes = 8;
    float acc[kLanes] = {};
    const std::uint32_t n = b1 - j0;
    std::uint32_t k = 0;
    for (; k + kLanes <= n; k += kLanes) {
      for (std::uint32_t l = 0; l < kLanes; ++l) acc[l] += dist[k + l];
    }
    for (std::uint32_t l = 0; k < n; ++k, ++l) acc[l] += dist[k];
    s[i] += ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    c[i] += count;
  }
}

// Sum of neighbour distances and neighbour count per point (original order).
void NeighbourStats(const std::vector<Eigen::Vector3f>& pts, float r, std::vector<double>* sum,
                    std::vector<int>* count) {
  sum->assign(pts.size(), 0.0);
  count->assign(pts.size(), 0);
  CellSorted g;
  if (!SortIntoCells(pts, r, &g)) {
    SpatialGrid grid(pts, r);
    for (std::size_t i = 0; i < pts.size(); ++i) {
      grid.ForEachWithin(pts[i], r, [&](std::uint32_t j, float d2) {
        if (j == i) return;
        (*sum)[i] += std::sqrt(d2);
        ++(*count)[i];
      });
    }
    return;
  }
  const float r2 = r * r;
  // float sums: ≤ a few hundred distances of ≤ r each, far inside float's precision here.
  std::vector<float> s(pts.size(), 0.0f);
  std::vector<int> c(pts.size(), 0);
  // Every unordered pair of neighbouring cells once: a cell with itself and its 13 "forward"
  // neighbours, which lie in four runs of the x-fastest cell order: the cell and the next along
  // x, and the rows x−1..x+1 at (y+1, z), (y−1, z+1), (y, z+1), (y+1, z+1).
  std::vector<float> dist(64);
  auto block = [&](std::uint32_t a0, std::uint32_t a1, std::uint32_t b0, std::uint32_t b1,
                   bool after) {
    if (b0 >= b1) return;
    if (dist.size() < b1 - b0) dist.resize(b1 - b0);
    AddBlockDistances(g.x.data(), g.y.data(), g.z.data(), a0, a1, b0, b1, after, r2, s.data(),
                      c.data(), dist.data());
  };
  auto cell_of = [&](int x, int y, int z) {
    return (static_cast<std::size_t>(z) * g.ny + y) * g.nx + x;
  };
  static constexpr int kRows[4][2] = {{1, 0}, {-1, 1}, {0, 1}, {1, 1}};  // (dy, dz)
  for (int iz = 0; iz < g.nz; ++iz) {
    for (int iy = 0; iy < g.ny; ++iy) {
      for (int ix = 0; ix < g.nx; ++ix) {
        const std::size_t cell = cell_of(ix, iy, iz);
        const std::uint32_t a0 = g.start[cell], a1 = g.start[cell + 1];
        if (a0 == a1) continue;
        const std::uint32_t own_end = g.start[ix + 1 < g.nx ? cell + 2 : cell + 1];
        std::uint32_t row[4][2];
        for (int k = 0; k < 4; ++k) {
          const int jy = iy + kRows[k][0], jz = iz + kRows[k][1];
          if (jy < 0 || jz < 0 || jy >= g.ny || jz >= g.nz) {
            row[k][0] = row[k][1] = 0;
            continue;
          }
          row[k][0] = g.start[cell_of(std::max(ix - 1, 0), jy, jz)];
          row[k][1] = g.start[cell_of(std::min(ix + 1, g.nx - 1), jy, jz) + 1];
        }
        block(a0, a1, a0, own_end, true);
        for (const auto& r : row) block(a0, a1, r[0], r[1], false);
      }
    }
  }
  for (std::size_t k = 0; k < pts.size(); ++k) {
    (*sum)[g.index[k]] = s[k];
    (*count)[g.index[k]] = c[k];
  }
}

}  // namespace

OutlierResult RemoveOutliers(const std::vector<Eigen::Vector3f>& points,
                             const OutlierOptions& options) {
  OutlierResult result;
  if (points.empty()) return result;
  const float r = static_cast<float>(options.radius_mm);
  std::vector<double> nsum;
  std::vector<int> ncount;
  NeighbourStats(points, r, &nsum, &ncount);
  std::vector<float> mean_d(points.size(), -1.0f);
  double sum = 0, sum2 = 0;
  std::size_t n_ok = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const int count = ncount[i];
    if (count < options.min_neighbors || count == 0) continue;
    mean_d[i] = static_cast<float>(nsum[i] / count);
    sum += mean_d[i];
    sum2 += static_cast<double>(mean_d[i]) * mean_d[i];
    ++n_ok;
  }
  result.removed_sparse = points.size() - n_ok;
  if (n_ok == 0) return result;
  const double mu = sum / n_ok;
  const double sigma = std::sqrt(std::max(0.0, sum2 / n_ok - mu * mu));
  result.mean_distance_mm = mu;
  result.stddev_distance_mm = sigma;
  const double threshold = mu + options.alpha * sigma;
  result.kept.reserve(n_ok);
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (mean_d[i] < 0) continue;
    if (mean_d[i] > threshold) {
      ++result.removed_statistic;
      result.statistic_outliers.push_back(points[i]);
      continue;
    }
    result.kept.push_back(points[i]);
  }
  return result;
}

}  // namespace inkcell::scan
