#include "services/scan/core/groove_extractor.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "common/euclidean_clusters.h"
#include "common/spatial_grid.h"

namespace inkcell::scan {

absl::Status GrooveOptions::Validate() const {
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
    return absl::InvalidArgumentError(absl::StrCat(
        "groove min_cluster_fraction must be in [0, 1], got ", min_cluster_fraction));
  }
  return absl::OkStatus();
}

GrooveResult ExtractGrooves(const std::vector<Eigen::Vector3f>& centred, double radius_mm,
                            const GrooveOptions& options) {
  GrooveResult result;
  const double r_hi = radius_mm - options.depth_threshold_mm;
  const double r_lo = radius_mm - options.max_depth_mm;
  const double hi2 = r_hi * r_hi, lo2 = r_lo * r_lo;
  std::vector<Eigen::Vector3f> cand;
  for (const Eigen::Vector3f& p : centred) {
    const double d2 = p.squaredNorm();
    if (d2 < hi2 && d2 > lo2) cand.push_back(p);
  }
  if (options.min_neighbors > 0 && !cand.empty()) {
    const float r = static_cast<float>(options.neighbor_radius_mm);
    SpatialGrid grid(cand, r);
    std::vector<Eigen::Vector3f> dense;
    dense.reserve(cand.size());
    for (const Eigen::Vector3f& p : cand) {
      int count = -1;  // the point itself is found too
      grid.ForEachWithin(p, r, [&](std::uint32_t, float) { ++count; });
      if (count >= options.min_neighbors) dense.push_back(p);
    }
    cand.swap(dense);
  }
  result.candidates = cand.size();
  if (cand.empty()) return result;
  std::vector<std::size_t> sizes;
  const std::vector<int> label = EuclideanClusters(cand, options.cluster_tolerance_mm, &sizes);
  result.clusters_found = sizes.size();
  result.largest_cluster = sizes.empty() ? 0 : sizes[0];
  const std::size_t floor = std::max<std::size_t>(
      options.min_cluster_points,
      static_cast<std::size_t>(std::ceil(options.min_cluster_fraction * result.largest_cluster)));
  std::size_t kept_clusters = 0;
  for (std::size_t s : sizes) kept_clusters += s >= floor ? 1 : 0;
  result.clusters_kept = kept_clusters;
  result.points.reserve(cand.size());
  for (std::size_t i = 0; i < cand.size(); ++i) {
    if (sizes[label[i]] >= floor) result.points.push_back(cand[i]);
  }
  return result;
}

}  // namespace inkcell::scan
