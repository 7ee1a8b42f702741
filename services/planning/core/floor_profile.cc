#include "services/planning/core/floor_profile.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>

#include "Eigen/Geometry"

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
  grid.ForEachWithin(p.cast<float>(), grid.cell_size(), [&](std::uint32_t i, float) {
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
      const Eigen::Vector3d c = A.ldlt().solve(rhs);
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

// Two doubles a vector (GCC/Clang vector extension, SSE2 on baseline x86-64): the even-profile
// sums of two trial centres in one pass over the cross-section.
using CentreLanes = double __attribute__((vector_size(16)));
using CentreMask = std::int64_t __attribute__((vector_size(16)));

// The normal equations of r = k0 + k1·a + k2·a² + k3·a³ (a = |d − c|) over the window |d − c| ≤ h,
// per lane. With x = (1, a, a², a³) the matrix Σ x·xᵀ has 10 distinct entries of which these 7
// differ (x0·xj = xj exactly, a·a = a², a·a² = a²·a), so each entry is the same sum, in the same
// order, as accumulating the whole outer product point by point.
struct CentreSums {
  CentreLanes s1, s2, s3, t13, t22, t23, t33;  // Σa, Σa², Σa³, Σa·a³, Σa²·a², Σa²·a³, Σa³·a³
  CentreLanes b0, b1, b2, b3, rr;  // Σr, Σa·r, Σa²·r, Σa³·r, Σr²
  CentreMask m, left, right;       // counts, as minus the sum of true masks
};

// Points outside a lane's window add +0.0, which changes no sum: every sum starts at +0.0 and a
// sum of doubles from +0.0 is never −0.0, so the sums are bit for bit those of a loop that skips
// them. Branch-free: which points fall in a window is as good as random in scan order.
CentreSums SumAboutCentres(const double* d, const double* r, const double* r2, std::size_t n,
                           CentreLanes c, double h) {
  const CentreLanes hv = {h, h}, lo = {-0.4 * h, -0.4 * h}, hi = {0.4 * h, 0.4 * h},
                    zero = {0.0, 0.0};
  const CentreMask abs_bits = {0x7fffffffffffffff, 0x7fffffffffffffff};
  CentreSums s{};
  for (std::size_t i = 0; i < n; ++i) {
    const CentreLanes dv = {d[i], d[i]}, rv = {r[i], r[i]}, r2v = {r2[i], r2[i]};
    const CentreLanes e = dv - c;
    const CentreLanes a = std::bit_cast<CentreLanes>(std::bit_cast<CentreMask>(e) & abs_bits);
    const CentreMask in = ~(a > hv);
    const CentreLanes a2 = a * a, a3 = a2 * a;
    s.s1 += in ? a : zero;
    s.s2 += in ? a2 : zero;
    s.s3 += in ? a3 : zero;
    s.t13 += in ? a * a3 : zero;
    s.t22 += in ? a2 * a2 : zero;
    s.t23 += in ? a2 * a3 : zero;
    s.t33 += in ? a3 * a3 : zero;
    s.b0 += in ? rv : zero;
    s.b1 += in ? a * rv : zero;
    s.b2 += in ? a2 * rv : zero;
    s.b3 += in ? a3 * rv : zero;
    s.rr += in ? r2v : zero;
    s.m += in;
    s.left += in & (e < lo);
    s.right += in & (e > hi);
  }
  return s;
}

// Mean squared residual of the even profile in lane `l` of `s`; +inf when either side of the
// window has too few points to mirror the other.
double CentreMisfit(const CentreSums& s, int l) {
  const std::int64_t m = -s.m[l], left = -s.left[l], right = -s.right[l];
  if (m < 12 || left < 4 || right < 4) return std::numeric_limits<double>::infinity();
  Eigen::Matrix4d A;
  A << static_cast<double>(m), s.s1[l], s.s2[l], s.s3[l],  //
      s.s1[l], s.s2[l], s.s3[l], s.t13[l],                 //
      s.s2[l], s.s3[l], s.t22[l], s.t23[l],                //
      s.s3[l], s.t13[l], s.t23[l], s.t33[l];
  const Eigen::Vector4d b(s.b0[l], s.b1[l], s.b2[l], s.b3[l]);
  const Eigen::Vector4d k = A.selfadjointView<Eigen::Upper>().ldlt().solve(b);
  const double ss = s.rr[l] - k.dot(b);
  return std::isfinite(ss) ? std::max(0.0, ss) / static_cast<double>(m)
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
  constexpr double kHalfLen = 1.5, kCoarse = 0.1;
  const double h = 0.45 * w, r0 = p.norm();
  // The cross-section as (lateral offset d, radius − r0, its square), in the grid's order.
  std::vector<double> ds, rs, r2s;
  const float reach =
      std::min(static_cast<float>(std::hypot(kHalfLen, search_mm + h)), grid.cell_size());
  grid.ForEachWithin(p.cast<float>(), reach, [&](std::uint32_t i, float) {
    const Eigen::Vector3d q = groove[i].cast<double>();
    const Eigen::Vector3d v = q - p;
    if (std::abs(v.dot(tan)) > kHalfLen) return;
    const double d = v.dot(lat);
    if (std::abs(d) > search_mm + h || (keep && !keep(i))) return;
    const double r = q.norm() - r0;
    ds.push_back(d);
    rs.push_back(r);
    r2s.push_back(r * r);
  });
  // Misfits of the even profile about two centres at once (mean squared residual over the
  // window |d − c| ≤ h; +inf when either side has too few points to mirror the other).
  auto misfit2 = [&](double c0, double c1, double* f0, double* f1) {
    const CentreSums s =
        SumAboutCentres(ds.data(), rs.data(), r2s.data(), ds.size(), CentreLanes{c0, c1}, h);
    *f0 = CentreMisfit(s, 0);
    if (f1 != nullptr) *f1 = CentreMisfit(s, 1);
  };
  auto misfit = [&](double c) {
    double f;
    misfit2(c, c, &f, nullptr);
    return f;
  };
  // Coarse steps over the whole search (the misfit has local minima a wall apart), then a
  // golden-section search about the best step.
  double best_c = 0, best = std::numeric_limits<double>::infinity();
  const int steps = static_cast<int>(std::floor(search_mm / kCoarse));
  for (int i = -steps; i <= steps; i += 2) {
    double f[2];
    const bool pair = i + 1 <= steps;
    misfit2(i * kCoarse, (pair ? i + 1 : i) * kCoarse, &f[0], pair ? &f[1] : nullptr);
    for (int j = 0; j < (pair ? 2 : 1); ++j) {
      if (f[j] < best) best = f[j], best_c = (i + j) * kCoarse;
    }
  }
  if (!std::isfinite(best)) return std::nullopt;
  const double g = 0.5 * (std::sqrt(5.0) - 1);
  double lo = best_c - kCoarse, hi = best_c + kCoarse;
  double x1 = hi - g * (hi - lo), x2 = lo + g * (hi - lo);
  double f1, f2;
  misfit2(x1, x2, &f1, &f2);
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
