#include "services/planning/core/floor_profile.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "Eigen/Geometry"
#include "common/spd_solve.h"
#include "services/planning/core/cross_section.h"

namespace inkcell::planning {

std::optional<Eigen::Vector3d> FindOwnFloor(const Eigen::Vector3d& p, const Eigen::Vector3d& t,
                                            const std::vector<Eigen::Vector3f>& groove,
                                            const SpatialGrid& grid, double w, double max_shift,
                                            double* neighbour_mm) {
  if (neighbour_mm != nullptr) *neighbour_mm = std::numeric_limits<double>::infinity();
  const Eigen::Vector3d n = p.normalized();
  const Eigen::Vector3d tan = (t - t.dot(n) * n).normalized();
  const Eigen::Vector3d lat = n.cross(tan);
  // The profile at 0.2 mm steps, each the kernel-weighted mean radius of the points around it
  // (triangular kernel, half-width 0.4 mm): a scan gives a few points per square millimetre, so
  // fixed 0.4 mm bins were often empty and a floor with an empty bin beside it was no floor (a
  // track into a tangent junction ended at its first step, bridged 0.6 mm off).
  constexpr double kStep = 0.2, kKernel = 0.4, kHalfLen = 2.0;
  const int nb = static_cast<int>(std::ceil(2 * w / kStep)) + 1;
  std::vector<double> sum(nb, 0.0), wsum(nb, 0.0);
  struct Sample {
    double d, r;
  };
  std::vector<Sample> near;
  grid.ForEachWithin(p.cast<float>(), FloorReach(w), [&](std::uint32_t i, float) {
    const Eigen::Vector3d q = groove[i].cast<double>();
    const Eigen::Vector3d v = q - p;
    if (std::abs(v.dot(tan)) > kHalfLen) return;
    const double d = v.dot(lat);
    if (std::abs(d) > w + kKernel) return;
    const double r = q.norm();
    near.push_back({d, r});
    const int lo = std::max(0, static_cast<int>(std::ceil((d - kKernel + w) / kStep)));
    const int hi = std::min(nb - 1, static_cast<int>(std::floor((d + kKernel + w) / kStep)));
    for (int b = lo; b <= hi; ++b) {
      const double k = 1.0 - std::abs(-w + b * kStep - d) / kKernel;
      if (k <= 0) continue;
      sum[b] += k * r;
      wsum[b] += k;
    }
  });
  std::vector<double> r(nb, std::numeric_limits<double>::quiet_NaN());
  for (int b = 0; b < nb; ++b) {
    if (wsum[b] >= 2.0) r[b] = sum[b] / wsum[b];
  }
  auto centre = [&](int b) { return -w + b * kStep; };
  int best = -1;
  for (int b = 1; b + 1 < nb; ++b) {
    if (!std::isfinite(r[b - 1]) || !std::isfinite(r[b]) || !std::isfinite(r[b + 1])) continue;
    if (!(r[b] <= r[b - 1] && r[b] <= r[b + 1])) continue;
    if (std::abs(centre(b)) > max_shift + kStep) continue;
    if (best < 0 || std::abs(centre(b)) < std::abs(centre(best))) best = b;
  }
  if (best < 0) return std::nullopt;
  // The vertex of a parabola through the raw points within 0.6 mm of that minimum (the kernel's
  // mean is flattened at the floor; the points are not).
  double d = centre(best), bottom = r[best];
  {
    Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
    Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
    int m = 0;
    for (const Sample& s : near) {
      const double x = s.d - d;
      if (std::abs(x) > 0.6) continue;
      const Eigen::Vector3d f(1, x, x * x);
      A += f * f.transpose();
      rhs += f * s.r;
      ++m;
    }
    if (m >= 8) {
      const std::optional<Eigen::Vector3d> fast = SolveSpd(A, rhs);
      const Eigen::Vector3d c = fast ? *fast : Eigen::Vector3d(A.ldlt().solve(rhs));
      if (c.allFinite() && c[2] > 1e-3) {
        const double off = -c[1] / (2 * c[2]);
        if (std::abs(off) <= kStep) {
          d += off;
          bottom = c[0] - c[1] * c[1] / (4 * c[2]);
        }
      }
    }
  }
  if (std::abs(d) > max_shift) return std::nullopt;
  // The walls: both sides must rise clearly within 0.8–1.6 mm of the floor.
  for (int side : {-1, 1}) {
    double top = -1e300;
    for (int b = 0; b < nb; ++b) {
      const double dd = (centre(b) - d) * side;
      if (dd >= 0.8 && dd <= 1.6 && std::isfinite(r[b])) top = std::max(top, r[b]);
    }
    if (!(top >= bottom + 0.12)) return std::nullopt;
  }
  // The nearest other valley: a local minimum with a ridge between it and this floor.
  if (neighbour_mm != nullptr) {
    for (int b = 1; b + 1 < nb; ++b) {
      if (b == best || !std::isfinite(r[b - 1]) || !std::isfinite(r[b]) ||
          !std::isfinite(r[b + 1]) || !(r[b] <= r[b - 1] && r[b] <= r[b + 1])) {
        continue;
      }
      double ridge = -1e300;
      bool complete = true;
      for (int k = std::min(b, best); k <= std::max(b, best); ++k) {
        if (!std::isfinite(r[k]))
          complete = false;
        else
          ridge = std::max(ridge, r[k]);
      }
      if (!complete || ridge < std::max(r[b], bottom) + 0.08) continue;
      *neighbour_mm = std::min(*neighbour_mm, std::abs(centre(b) - d));
    }
  }
  return (p + d * lat).normalized() * bottom;
}

}  // namespace inkcell::planning

namespace inkcell::planning {

namespace {

// Mean squared residual of the even profile over a window; +inf when either side of the window
// has too few points to mirror the other.
double CentreMisfit(const CrossSection::Sums& s) {
  if (s.m < 12 || s.left < 4 || s.right < 4) return std::numeric_limits<double>::infinity();
  const double ss = FitEvenProfile(s).residual;
  return std::isfinite(ss) ? std::max(0.0, ss) / static_cast<double>(s.m)
                           : std::numeric_limits<double>::infinity();
}

}  // namespace

std::optional<double> FindGrooveCentre(const Eigen::Vector3d& p, const Eigen::Vector3d& t,
                                       const std::vector<Eigen::Vector3f>& groove,
                                       const SpatialGrid& grid, double w, double search_mm,
                                       const std::function<bool(std::uint32_t)>& keep) {
  const Eigen::Vector3d n = p.normalized();
  const Eigen::Vector3d tan = (t - t.dot(n) * n).normalized();
  const Eigen::Vector3d lat = n.cross(tan);
  // 1.5 mm along: about 60 points of a 500 k-point scan on each side of a 6 mm groove, and a
  // curvature bias κh²/6 of 0.005 mm on the tightest seams.
  constexpr double kHalfLen = 1.5, kCoarse = 0.2;
  const double h = 0.45 * w, r0 = p.norm();
  // The cross-section as (lateral offset d, radius − r0).
  std::vector<std::pair<double, double>> dr;
  // The window's corner: the query reaches the whole window (any radius on the grid).
  const float reach = static_cast<float>(std::hypot(kHalfLen, search_mm + h));
  grid.ForEachWithin(p.cast<float>(), reach, [&](std::uint32_t i, float) {
    const Eigen::Vector3d q = groove[i].cast<double>();
    const Eigen::Vector3d v = q - p;
    if (std::abs(v.dot(tan)) > kHalfLen) return;
    const double d = v.dot(lat);
    if (std::abs(d) > search_mm + h || (keep && !keep(i))) return;
    dr.emplace_back(d, q.norm() - r0);
  });
  const CrossSection section(std::move(dr));
  auto misfit = [&](double c) { return CentreMisfit(section.About(c, h)); };
  // Coarse steps over the whole search (the misfit has local minima a wall apart), then a
  // golden-section search about the best step.
  double best_c = 0, best = std::numeric_limits<double>::infinity();
  const int steps = static_cast<int>(std::floor(search_mm / kCoarse));
  for (int i = -steps; i <= steps; ++i) {
    const double f = misfit(i * kCoarse);
    if (f < best) best = f, best_c = i * kCoarse;
  }
  if (!std::isfinite(best)) return std::nullopt;
  const double g = 0.5 * (std::sqrt(5.0) - 1);
  double lo = best_c - kCoarse, hi = best_c + kCoarse;
  double x1 = hi - g * (hi - lo), x2 = lo + g * (hi - lo);
  double f1 = misfit(x1), f2 = misfit(x2);
  while (hi - lo > 0.005) {
    if (f1 < f2) {
      hi = x2, x2 = x1, f2 = f1, x1 = hi - g * (hi - lo), f1 = misfit(x1);
    } else {
      lo = x1, x1 = x2, f1 = f2, x2 = lo + g * (hi - lo), f2 = misfit(x2);
    }
  }
  const double c = 0.5 * (lo + hi);
  return misfit(c) <= best ? c : best_c;
}

}  // namespace inkcell::planning
