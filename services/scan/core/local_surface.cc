#include "services/scan/core/local_surface.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "Eigen/Dense"
#include "absl/strings/str_cat.h"
#include "common/grid_key.h"
#include "common/spatial_grid.h"

namespace inkcell::scan {
namespace {
using Vector6 = Eigen::Matrix<double, 6, 1>;
using Matrix6 = Eigen::Matrix<double, 6, 6>;
// Per neighbour of a panel fit: the 21 products x_i·x_j (i ≤ j) of its monomials, then x_i·h.
constexpr int kSurfaceTerms = 21 + 6;
}  // namespace

absl::Status LocalSurfaceOptions::Validate() const {
  if (!(cell_mm > 0.2 && cell_mm <= 20) || !(radius_mm >= cell_mm && radius_mm <= 50) ||
      !(tolerance_mm > 0 && tolerance_mm < 5) || !(start_quantile > 0 && start_quantile < 1) ||
      iterations < 1 || min_points < 3) {
    return absl::InvalidArgumentError(absl::StrCat(
        "local surface options: need 0.2 < cell_mm (", cell_mm, ") ≤ 20, cell_mm ≤ radius_mm (",
        radius_mm, ") ≤ 50, 0 < tolerance_mm (", tolerance_mm, ") < 5, 0 < start_quantile (",
        start_quantile, ") < 1, iterations ≥ 1, min_points ≥ 3"));
  }
  return absl::OkStatus();
}

LocalSurface::LocalSurface(const std::vector<Eigen::Vector3f>& pts, double radius_mm,
                           const LocalSurfaceOptions& o)
    : radius_(radius_mm), inv_cell_(1.0 / o.cell_mm) {
  // Cell centres.
  absl::flat_hash_map<std::uint64_t, std::pair<Eigen::Vector3d, int>> sums;
  for (const Eigen::Vector3f& p : pts) {
    auto& s = sums[CellKey(p, inv_cell_)];
    if (s.second == 0) s.first.setZero();
    s.first += p.cast<double>();
    ++s.second;
  }
  const SpatialGrid grid(pts, static_cast<float>(o.radius_mm));
  std::vector<Eigen::Vector3d> local;  // (x, y, h)
  std::vector<double> hs;
  std::vector<Vector6> xs;
  std::vector<double> products;
  for (const auto& [key, s] : sums) {
    const Eigen::Vector3d centre = s.first / s.second;
    const Eigen::Vector3d n = centre.normalized();
    const Eigen::Vector3d a =
        std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
    const Eigen::Vector3d e1 = n.cross(a).normalized(), e2 = n.cross(e1);
    local.clear();
    // Every other neighbour is plenty for six coefficients (~50 of ~110 at a 1.5 mm voxel grid).
    std::size_t seen = 0;
    grid.ForEachWithin(centre.cast<float>(), static_cast<float>(o.radius_mm),
                       [&](std::uint32_t i, float) {
                         if (seen++ % 2 != 0) return;
                         const Eigen::Vector3d q = pts[i].cast<double>();
                         const Eigen::Vector3d d = q - centre;
                         local.emplace_back(d.dot(e1), d.dot(e2), q.norm() - radius_mm);
                       });
    if (local.size() < o.min_points) {
      ++unfitted_;
      continue;
    }
    hs.clear();
    for (const auto& l : local) hs.push_back(l.z());
    const std::size_t k = static_cast<std::size_t>(o.start_quantile * (hs.size() - 1));
    std::nth_element(hs.begin(), hs.begin() + k, hs.end());
    // h = c0 + c1·x + c2·y + c3·x² + c4·x·y + c5·y²: a quadric, so a panel that rounds into
    // the groove (pillowed) or a ridge beside it is followed, not cut by a plane.
    // Each neighbour's monomials x = (1, x, y, x², xy, y²), the upper triangle of x·xᵀ and x·h,
    // once for all iterations: an iteration only chooses which neighbours count, and sums the
    // same products in the same order as accumulating x·xᵀ and x·h point by point.
    xs.resize(local.size());
    products.resize(local.size() * kSurfaceTerms);
    for (std::size_t j = 0; j < local.size(); ++j) {
      const Eigen::Vector3d& l = local[j];
      Vector6& x = xs[j];
      x << 1, l.x(), l.y(), l.x() * l.x(), l.x() * l.y(), l.y() * l.y();
      double* t = &products[j * kSurfaceTerms];
      for (int r = 0; r < 6; ++r) {
        for (int c = r; c < 6; ++c) *t++ = x[r] * x[c];
      }
      for (int r = 0; r < 6; ++r) *t++ = x[r] * l.z();
    }
    Vector6 coef = Vector6::Zero();
    coef[0] = hs[k];
    bool ok = false;
    const double r2 = o.radius_mm * o.radius_mm;
    for (int it = 0; it < o.iterations; ++it) {
      double sum[kSurfaceTerms] = {};
      std::size_t used = 0;
      for (std::size_t j = 0; j < local.size(); ++j) {
        if (local[j].z() < coef.dot(xs[j]) - o.tolerance_mm) continue;
        const double* t = &products[j * kSurfaceTerms];
        for (int q = 0; q < kSurfaceTerms; ++q) sum[q] += t[q];
        ++used;
      }
      if (used < o.min_points) break;
      Matrix6 A;
      Vector6 b;
      const double* t = sum;
      for (int r = 0; r < 6; ++r) {
        for (int c = r; c < 6; ++c) A(r, c) = A(c, r) = *t++;
      }
      for (int r = 0; r < 6; ++r) b[r] = *t++;
      // Ridge terms keep the fit finite when the panel points lie along a strip: slopes and
      // curvatures are pulled towards a flat panel, weakly (scaled to the disc's size).
      const double lam = 1e-3 * static_cast<double>(used);
      A(1, 1) += lam;
      A(2, 2) += lam;
      for (int j = 3; j < 6; ++j) A(j, j) += lam * r2;
      coef = A.selfadjointView<Eigen::Upper>().ldlt().solve(b);
      ok = coef.allFinite();
      if (!ok) break;
    }
    if (!ok) {
      ++unfitted_;
      continue;
    }
    Fit f;
    f.origin = centre.cast<float>();
    f.e1 = e1.cast<float>();
    f.e2 = e2.cast<float>();
    for (int j = 0; j < 6; ++j) f.c[j] = static_cast<float>(coef[j]);
    max_height_ = std::max(max_height_, coef[0]);
    fits_.emplace(key, f);
  }
}

double LocalSurface::Relief(const Eigen::Vector3f& q) const {
  auto it = fits_.find(CellKey(q, inv_cell_));
  const Fit* fit = it != fits_.end() ? &it->second : nullptr;
  if (fit == nullptr) {  // a cell without a fit of its own: the nearest neighbour's
    float best = std::numeric_limits<float>::max();
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dz = -1; dz <= 1; ++dz) {
          auto n = fits_.find(CellKey(q, inv_cell_, dx, dy, dz));
          if (n == fits_.end()) continue;
          const float d2 = (n->second.origin - q).squaredNorm();
          if (d2 < best) best = d2, fit = &n->second;
        }
      }
    }
    if (fit == nullptr) return std::numeric_limits<double>::quiet_NaN();
  }
  const Fit& f = *fit;
  const Eigen::Vector3f d = q - f.origin;
  const float x = d.dot(f.e1), y = d.dot(f.e2);
  const double panel =
      f.c[0] + f.c[1] * x + f.c[2] * y + f.c[3] * x * x + f.c[4] * x * y + f.c[5] * y * y;
  return panel - (q.norm() - radius_);
}

}  // namespace inkcell::scan
