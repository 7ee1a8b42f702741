#include "services/planning/core/floor_profile.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "Eigen/Geometry"

namespace inkcell::planning {

std::optional<Eigen::Vector3d> FindOwnFloor(const Eigen::Vector3d& p, const Eigen::Vector3d& t,
                                            const std::vector<Eigen::Vector3f>& groove,
                                            const SpatialGrid& grid, double w, double max_shift) {
  const Eigen::Vector3d n = p.normalized();
  const Eigen::Vector3d tan = (t - t.dot(n) * n).normalized();
  const Eigen::Vector3d lat = n.cross(tan);
  constexpr double kBin = 0.4, kHalfLen = 2.0;
  const int nb = static_cast<int>(std::ceil(2 * w / kBin));
  std::vector<double> sum(nb, 0.0);
  std::vector<int> cnt(nb, 0);
  grid.ForEachWithin(p.cast<float>(), grid.cell_size(), [&](std::uint32_t i, float) {
    const Eigen::Vector3d q = groove[i].cast<double>();
    const Eigen::Vector3d v = q - p;
    if (std::abs(v.dot(tan)) > kHalfLen) return;
    const int b = static_cast<int>(std::floor((v.dot(lat) + w) / kBin));
    if (b < 0 || b >= nb) return;
    sum[b] += q.norm();
    ++cnt[b];
  });
  std::vector<double> r(nb, std::numeric_limits<double>::quiet_NaN());
  for (int b = 0; b < nb; ++b) {
    if (cnt[b] >= 3) r[b] = sum[b] / cnt[b];
  }
  auto centre = [&](int b) { return -w + (b + 0.5) * kBin; };
  int best = -1;
  for (int b = 1; b + 1 < nb; ++b) {
    if (!std::isfinite(r[b - 1]) || !std::isfinite(r[b]) || !std::isfinite(r[b + 1])) continue;
    if (!(r[b] <= r[b - 1] && r[b] <= r[b + 1])) continue;
    if (std::abs(centre(b)) > max_shift) continue;
    if (best < 0 || std::abs(centre(b)) < std::abs(centre(best))) best = b;
  }
  if (best < 0) return std::nullopt;
  // Vertex of the parabola through the three bins.
  const double ym = r[best - 1], y0 = r[best], yp = r[best + 1];
  const double den = ym - 2 * y0 + yp;
  const double off = den > 1e-9 ? std::clamp(0.5 * (ym - yp) / den, -0.5, 0.5) : 0.0;
  const double d = centre(best) + off * kBin;
  const double bottom = y0 - 0.25 * (ym - yp) * off;
  // The walls: both sides must rise clearly within 0.8–1.6 mm of the floor.
  for (int side : {-1, 1}) {
    double top = -1e300;
    for (int b = 0; b < nb; ++b) {
      const double dd = (centre(b) - d) * side;
      if (dd >= 0.8 && dd <= 1.6 && std::isfinite(r[b])) top = std::max(top, r[b]);
    }
    if (!(top >= bottom + 0.12)) return std::nullopt;
  }
  return (p + d * lat).normalized() * bottom;
}

}  // namespace inkcell::planning
