#include "services/scan/core/groove_extractor.h"

#include <algorithm>
#include <cmath>

#include "absl/container/flat_hash_map.h"
#include "absl/container/flat_hash_set.h"
#include "absl/strings/str_cat.h"
#include "common/euclidean_clusters.h"
#include "common/grid_key.h"
#include "common/spatial_grid.h"

namespace inkcell::scan {

absl::Status GrooveOptions::Validate() const {
  if (!(relief_threshold_mm > 0) || !(max_depth_mm > relief_threshold_mm)) {
    return absl::InvalidArgumentError(absl::StrCat("groove relief window (", relief_threshold_mm,
                                                   ", ", max_depth_mm, ") mm is not valid"));
  }
  if (!(depth_threshold_mm > 0) || !(max_depth_mm > depth_threshold_mm) ||
      !std::isfinite(max_depth_mm)) {
    return absl::InvalidArgumentError(absl::StrCat("groove depth window (", depth_threshold_mm,
                                                   ", ", max_depth_mm, ") mm is not valid"));
  }
  if (!(cluster_tolerance_mm > 0) || cluster_tolerance_mm > 50) {
    return absl::InvalidArgumentError(absl::StrCat(
        "groove cluster_tolerance_mm must be in (0, 50] mm, got ", cluster_tolerance_mm));
  }
  if (!(min_cluster_fraction >= 0 && min_cluster_fraction <= 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("groove min_cluster_fraction must be in [0, 1], got ", min_cluster_fraction));
  }
  return absl::OkStatus();
}

namespace {

// Drops points with fewer than `min_neighbors` others in their cubic cell of edge `cell`: a
// stray return sits alone in its cell, groove points share theirs with several others. (A cell
// count, not a radius search: one hash insert and lookup a point.)
void DropIsolated(std::vector<Eigen::Vector3f>* pts, int min_neighbors, double cell) {
  if (min_neighbors <= 0 || pts->empty()) return;
  const double inv = 1.0 / cell;
  absl::flat_hash_map<std::uint64_t, int> count;
  count.reserve(pts->size());
  for (const Eigen::Vector3f& p : *pts) ++count[CellKey(p, inv)];
  std::vector<Eigen::Vector3f> dense;
  dense.reserve(pts->size());
  for (const Eigen::Vector3f& p : *pts) {
    if (count[CellKey(p, inv)] - 1 >= min_neighbors) dense.push_back(p);
  }
  pts->swap(dense);
}

// The cells of edge 1 / inv around seed points (each seed's cell and its 26 neighbours) as a bit
// per cell over the box they span: ~60 kB for a ball at 3 mm, so the membership test run on every
// point of the scan stays in cache (a hash set of the same cells missed it on most points).
// Contains(q) is exactly "CellKey(q, inv) is a seed cell or a neighbour of one".
class SeedCells {
 public:
  SeedCells(const std::vector<Eigen::Vector3f>& seeds, double inv) : inv_(inv) {
    if (seeds.empty()) return;
    std::int64_t lo[3], hi[3];
    for (int a = 0; a < 3; ++a) lo[a] = hi[a] = FloorToInt64(seeds[0][a] * inv);
    for (const Eigen::Vector3f& g : seeds) {
      for (int a = 0; a < 3; ++a) {
        const std::int64_t c = FloorToInt64(g[a] * inv);
        lo[a] = std::min(lo[a], c), hi[a] = std::max(hi[a], c);
      }
    }
    double cells = 1;
    for (int a = 0; a < 3; ++a) {
      lo_[a] = lo[a] - 1;
      n_[a] = hi[a] - lo[a] + 3;
      cells *= static_cast<double>(n_[a]);
    }
    if (cells > 64e6) {  // far-flung seeds (not a ball): the hash set
      hashed_.reserve(seeds.size() * 27);
      for (const Eigen::Vector3f& g : seeds) {
        for (int dx = -1; dx <= 1; ++dx) {
          for (int dy = -1; dy <= 1; ++dy) {
            for (int dz = -1; dz <= 1; ++dz) hashed_.insert(CellKey(g, inv, dx, dy, dz));
          }
        }
      }
      use_hash_ = true;
      return;
    }
    bits_.assign(static_cast<std::size_t>(cells) / 64 + 1, 0);
    for (const Eigen::Vector3f& g : seeds) {
      const std::int64_t x = FloorToInt64(g.x() * inv) - lo_[0],
                         y = FloorToInt64(g.y() * inv) - lo_[1],
                         z = FloorToInt64(g.z() * inv) - lo_[2];
      for (int dx = -1; dx <= 1; ++dx) {
        for (int dy = -1; dy <= 1; ++dy) {
          for (int dz = -1; dz <= 1; ++dz) {
            const std::size_t k = Index(x + dx, y + dy, z + dz);
            bits_[k >> 6] |= std::uint64_t{1} << (k & 63);
          }
        }
      }
    }
  }

  bool Contains(const Eigen::Vector3f& q) const {
    if (use_hash_) return hashed_.contains(CellKey(q, inv_));
    if (bits_.empty()) return false;
    const std::int64_t x = FloorToInt64(q.x() * inv_) - lo_[0],
                       y = FloorToInt64(q.y() * inv_) - lo_[1],
                       z = FloorToInt64(q.z() * inv_) - lo_[2];
    // Branch-free: outside the box reads cell 0 and masks the answer (most points of a scan
    // are tested, and which are near a seed is as good as random to the branch predictor).
    const bool inside = static_cast<std::uint64_t>(x) < static_cast<std::uint64_t>(n_[0]) &&
                        static_cast<std::uint64_t>(y) < static_cast<std::uint64_t>(n_[1]) &&
                        static_cast<std::uint64_t>(z) < static_cast<std::uint64_t>(n_[2]);
    const std::size_t k = inside ? Index(x, y, z) : 0;
    return inside & static_cast<bool>((bits_[k >> 6] >> (k & 63)) & 1);
  }

 private:
  std::size_t Index(std::int64_t x, std::int64_t y, std::int64_t z) const {
    return static_cast<std::size_t>((z * n_[1] + y) * n_[0] + x);
  }
  double inv_;
  std::int64_t lo_[3] = {0, 0, 0}, n_[3] = {0, 0, 0};
  std::vector<std::uint64_t> bits_;
  bool use_hash_ = false;
  absl::flat_hash_set<std::uint64_t> hashed_;
};

}  // namespace

std::vector<Eigen::Vector3f> DenseGroovePoints(const std::vector<Eigen::Vector3f>& points,
                                               const Eigen::Vector3f& center, double radius_mm,
                                               const std::vector<Eigen::Vector3f>& groove_seed,
                                               double cell_mm, const GrooveOptions& options,
                                               const LocalSurface* surface) {
  const SeedCells cells(groove_seed, 1.0 / cell_mm);
  const double r_hi = radius_mm - options.depth_threshold_mm;
  const double r_lo = radius_mm - options.max_depth_mm;
  const float hi2 = static_cast<float>(r_hi * r_hi), lo2 = static_cast<float>(r_lo * r_lo);
  // A groove point lies relief_threshold below its panel, and no panel lies higher than the
  // highest fit (plus a margin for the fits' slopes): points above that are panel, skipped
  // before any lookup.
  const double r_wide = surface != nullptr ? radius_mm + surface->max_panel_height() -
                                                 options.relief_threshold_mm + 0.3
                                           : radius_mm;
  const float wide_hi2 = static_cast<float>(r_wide * r_wide);
  std::vector<Eigen::Vector3f> out;
  out.reserve(groove_seed.size() * 8);
  // In chunks: first which points are in the radial band and near a seed, branch-free, into a
  // list; then the relief of those (a groove lies within a few mm of the sphere).
  const float band_hi2 = surface != nullptr ? wide_hi2 : hi2;
  constexpr std::size_t kChunk = 1024;
  std::uint32_t near[kChunk];
  for (std::size_t c0 = 0; c0 < points.size(); c0 += kChunk) {
    const std::size_t m = std::min(kChunk, points.size() - c0);
    std::uint32_t n_near = 0;
    for (std::size_t j = 0; j < m; ++j) {
      const Eigen::Vector3f q = points[c0 + j] - center;
      const float d2 = q.squaredNorm();
      near[n_near] = static_cast<std::uint32_t>(j);
      n_near += (d2 < band_hi2) & (d2 > lo2) & cells.Contains(q) ? 1 : 0;
    }
    for (std::uint32_t k = 0; k < n_near; ++k) {
      const Eigen::Vector3f q = points[c0 + near[k]] - center;
      if (surface == nullptr) {
        out.push_back(q);
        continue;
      }
      const double relief = surface->Relief(q);
      if (relief > options.relief_threshold_mm && relief < options.max_depth_mm) out.push_back(q);
    }
  }
  DropIsolated(&out, options.min_neighbors, options.neighbor_cell_mm);
  return out;
}

GrooveResult ExtractGrooves(const std::vector<Eigen::Vector3f>& centred, double radius_mm,
                            const GrooveOptions& options, const LocalSurface* surface,
                            const std::vector<Eigen::Vector3f>* link_only) {
  GrooveResult result;
  const double r_hi = radius_mm - options.depth_threshold_mm;
  const double r_lo = radius_mm - options.max_depth_mm;
  const double hi2 = r_hi * r_hi, lo2 = r_lo * r_lo;
  auto is_candidate = [&](const Eigen::Vector3f& p) {
    if (surface != nullptr) {
      const double relief = surface->Relief(p);
      return relief > options.relief_threshold_mm && relief < options.max_depth_mm;
    }
    const double d2 = p.squaredNorm();
    return d2 < hi2 && d2 > lo2;
  };
  std::vector<Eigen::Vector3f> cand;
  for (const Eigen::Vector3f& p : centred) {
    if (is_candidate(p)) cand.push_back(p);
  }
  DropIsolated(&cand, options.min_neighbors, options.neighbor_cell_mm);
  result.candidates = cand.size();
  if (cand.empty()) return result;
  const std::size_t own = cand.size();
  if (link_only != nullptr) {
    for (const Eigen::Vector3f& p : *link_only) {
      if (is_candidate(p)) cand.push_back(p);
    }
    result.link_candidates = cand.size() - own;
  }
  std::vector<std::size_t> sizes;
  const std::vector<int> label = EuclideanClusters(cand, options.cluster_tolerance_mm, &sizes);
  // A cluster's size is its candidates: link points connect, they do not make a groove.
  std::vector<std::size_t> members(sizes.size(), 0);
  for (std::size_t i = 0; i < own; ++i) ++members[label[i]];
  for (std::size_t m : members) {
    result.clusters_found += m > 0 ? 1 : 0;
    result.largest_cluster = std::max(result.largest_cluster, m);
  }
  const std::size_t floor = std::max<std::size_t>(
      options.min_cluster_points,
      static_cast<std::size_t>(std::ceil(options.min_cluster_fraction * result.largest_cluster)));
  for (std::size_t m : members) result.clusters_kept += m > 0 && m >= floor ? 1 : 0;
  result.points.reserve(own);
  for (std::size_t i = 0; i < own; ++i) {
    if (members[label[i]] >= floor) result.points.push_back(cand[i]);
  }
  return result;
}

}  // namespace inkcell::scan
