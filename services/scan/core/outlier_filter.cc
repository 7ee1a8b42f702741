#include "services/scan/core/outlier_filter.h"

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

OutlierResult RemoveOutliers(const std::vector<Eigen::Vector3f>& points,
                             const OutlierOptions& options) {
  OutlierResult result;
  const float r = static_cast<float>(options.radius_mm);
  SpatialGrid grid(points, r);
  std::vector<float> mean_d(points.size(), -1.0f);
  double sum = 0, sum2 = 0;
  std::size_t n_ok = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    double dsum = 0;
    int count = 0;
    grid.ForEachWithin(points[i], r, [&](std::uint32_t j, float d2) {
      if (j == i) return;
      dsum += std::sqrt(d2);
      ++count;
    });
    if (count < options.min_neighbors || count == 0) continue;
    mean_d[i] = static_cast<float>(dsum / count);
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
      continue;
    }
    result.kept.push_back(points[i]);
  }
  return result;
}

}  // namespace inkcell::scan
