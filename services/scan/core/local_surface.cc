#include "services/scan/core/local_surface.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>

#include "Eigen/Dense"
#include "absl/strings/str_cat.h"
#include "common/grid_key.h"
#include "common/kth_smallest.h"
#include "common/spatial_grid.h"
#include "common/spd_solve.h"

namespace inkcell::scan {
namespace {
using Vector6 = Eigen::Matrix<double, 6, 1>;
using Matrix6 = Eigen::Matrix<double, 6, 6>;
// The sums of a panel fit: the 15 moments x^i·y^j (i + j ≤ 4) of its neighbours, then the 6 of
// h·(1, x, y, x², xy, y²).
constexpr int kSurfaceTerms = 15 + 6;

// Adds (sign +1) or removes (−1) one neighbour's terms, in the order above.
void AddMoments(double x, double y, double h, double sign, double* sum) {
  const double x2 = x * x, xy = x * y, y2 = y * y;
  const double t[kSurfaceTerms] = {1,       x,      y,      x2,      xy,      y2,      x2 * x,
                                   x2 * y,  x * y2, y2 * y, x2 * x2, x2 * xy, x2 * y2, xy * y2,
                                   y2 * y2, h,      x * h,  y * h,   x2 * h,  xy * h,  y2 * h};
  for (int q = 0; q < kSurfaceTerms; ++q) sum[q] += sign * t[q];
}
// The first fit's sums: the neighbours at or above `floor` (the start height less the
// tolerance: the first estimate is flat), two at a time in the lanes of a vector. Marks them in
// `in`; returns how many.
std::size_t FirstSums(const std::vector<Eigen::Vector3d>& local, double floor,
                      std::vector<char>* in, double* sum) {
  using D2 = double __attribute__((vector_size(16)));
  D2 acc[kSurfaceTerms] = {};
  std::size_t used = 0, j = 0;
  for (; j + 1 < local.size(); j += 2) {
    const Eigen::Vector3d &p = local[j], &q = local[j + 1];
    const bool wp = !(p.z() < floor), wq = !(q.z() < floor);
    (*in)[j] = wp, (*in)[j + 1] = wq;
    used += wp + wq;
    const D2 w = {wp ? 1.0 : 0.0, wq ? 1.0 : 0.0};
    const D2 x = {p.x(), q.x()}, y = {p.y(), q.y()}, h = {p.z(), q.z()};
    const D2 wx = w * x, wy = w * y, wh = w * h;
    const D2 x2 = x * x, xy = x * y, y2 = y * y;
    const D2 wx2 = wx * x, wxy = wx * y, wy2 = wy * y;
    acc[0] += w, acc[1] += wx, acc[2] += wy, acc[3] += wx2, acc[4] += wxy, acc[5] += wy2;
    acc[6] += wx2 * x, acc[7] += wx2 * y, acc[8] += wxy * y, acc[9] += wy2 * y;
    acc[10] += wx2 * x2, acc[11] += wx2 * xy, acc[12] += wx2 * y2, acc[13] += wxy * y2;
    acc[14] += wy2 * y2;
    acc[15] += wh, acc[16] += wh * x, acc[17] += wh * y, acc[18] += wh * x2;
    acc[19] += wh * xy, acc[20] += wh * y2;
  }
  for (int t = 0; t < kSurfaceTerms; ++t) sum[t] = acc[t][0] + acc[t][1];
  if (j < local.size() && !(local[j].z() < floor)) {
    (*in)[j] = 1;
    ++used;
    AddMoments(local[j].x(), local[j].y(), local[j].z(), 1.0, sum);
  }
  return used;
}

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
  struct CellSum {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int n = 0;
    std::int64_t x = 0, y = 0, z = 0;
  };
  absl::flat_hash_map<std::uint64_t, CellSum> sums;
  for (const Eigen::Vector3f& p : pts) {
    const std::int64_t x = FloorToInt64(p.x() * inv_cell_), y = FloorToInt64(p.y() * inv_cell_),
                       z = FloorToInt64(p.z() * inv_cell_);
    CellSum& s = sums[PackCell(x, y, z)];
    if (s.n == 0) s.x = x, s.y = y, s.z = z;
    s.sum += p.cast<double>();
    ++s.n;
  }
  std::vector<std::array<std::int64_t, 3>> fit_cells;
  // Every neighbour counts (with every other one, which curves a pillowed ball's plan found
  // depended on the draw). Cells of half the radius: a query visits about half the volume it
  // would with cells of the radius. Heights above the sphere once a point, not once a fit.
  const SpatialGrid grid(pts, static_cast<float>(0.5 * o.radius_mm));
  std::vector<double> height(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) {
    height[i] = pts[i].cast<double>().norm() - radius_mm;
  }
  std::vector<Eigen::Vector3d> local;  // (x, y, h)
  std::vector<float> hs;
  std::vector<char> in;  // whether each neighbour counts as panel in the current fit
  for (const auto& cell : sums) {
    const CellSum& s = cell.second;
    const Eigen::Vector3d centre = s.sum / s.n;
    const Eigen::Vector3d n = centre.normalized();
    const Eigen::Vector3d a =
        std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
    const Eigen::Vector3d e1 = n.cross(a).normalized(), e2 = n.cross(e1);
    local.clear();
    grid.ForEachWithin(centre.cast<float>(), static_cast<float>(o.radius_mm),
                       [&](std::uint32_t i, float) {
                         const Eigen::Vector3d d = pts[i].cast<double>() - centre;
                         local.emplace_back(d.dot(e1), d.dot(e2), height[i]);
                       });
    if (local.size() < o.min_points) {
      ++unfitted_;
      continue;
    }
    hs.clear();
    for (const auto& l : local) hs.push_back(static_cast<float>(l.z()));
    const std::size_t k = static_cast<std::size_t>(o.start_quantile * (hs.size() - 1));
    const float start = KthSmallest(hs.data(), hs.size(), k);
    // h = c0 + c1·x + c2·y + c3·x² + c4·x·y + c5·y²: a quadric, so a panel that rounds into
    // the groove (pillowed) or a ridge beside it is followed, not cut by a plane. The normal
    // equations need the 15 moments of x, y up to degree 4 and 6 of h; an iteration only
    // changes which neighbours count, so after the first it adds and removes the few that
    // changed side instead of summing all again.
    Vector6 coef = Vector6::Zero();
    coef[0] = start;
    bool ok = false;
    const double r2 = o.radius_mm * o.radius_mm;
    double sum[kSurfaceTerms] = {};
    std::size_t used = 0;
    in.assign(local.size(), 0);
    for (int it = 0; it < o.iterations; ++it) {
      std::size_t changed = 0;
      if (it == 0) {
        used = changed = FirstSums(local, coef[0] - o.tolerance_mm, &in, sum);
      }
      for (std::size_t j = 0; it > 0 && j < local.size(); ++j) {
        const Eigen::Vector3d& l = local[j];
        const double x = l.x(), y = l.y();
        const double panel = coef[0] + coef[1] * x + coef[2] * y + coef[3] * x * x +
                             coef[4] * x * y + coef[5] * y * y;
        const char now = l.z() < panel - o.tolerance_mm ? 0 : 1;
        if (now == in[j]) continue;
        in[j] = now;
        ++changed;
        AddMoments(x, y, l.z(), now != 0 ? 1.0 : -1.0, sum);
        used += now != 0 ? 1 : std::size_t(-1);
      }
      if (used < o.min_points) break;
      if (it > 0 && changed == 0) break;  // the same neighbours: the same fit
      // x = (1, x, y, x², xy, y²): A = Σ x·xᵀ from the moments, b = Σ x·h.
      const double* m = sum;
      Matrix6 A;
      A << m[0], m[1], m[2], m[3], m[4], m[5],    //
          m[1], m[3], m[4], m[6], m[7], m[8],     //
          m[2], m[4], m[5], m[7], m[8], m[9],     //
          m[3], m[6], m[7], m[10], m[11], m[12],  //
          m[4], m[7], m[8], m[11], m[12], m[13],  //
          m[5], m[8], m[9], m[12], m[13], m[14];
      Vector6 b;
      b << m[15], m[16], m[17], m[18], m[19], m[20];
      // Ridge terms keep the fit finite when the panel points lie along a strip: slopes and
      // curvatures are pulled towards a flat panel, weakly (scaled to the disc's size).
      const double lam = 1e-3 * static_cast<double>(used);
      A(1, 1) += lam;
      A(2, 2) += lam;
      for (int j = 3; j < 6; ++j) A(j, j) += lam * r2;
      const std::optional<Vector6> fast = SolveSpd(A, b);
      coef = fast ? *fast : Vector6(A.ldlt().solve(b));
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
    fits_.push_back(f);
    fit_cells.push_back({s.x, s.y, s.z});
  }
  if (fits_.empty()) return;
  std::int64_t hi[3];
  for (int a = 0; a < 3; ++a) lo_[a] = hi[a] = fit_cells[0][a];
  for (const auto& c : fit_cells) {
    for (int a = 0; a < 3; ++a) lo_[a] = std::min(lo_[a], c[a]), hi[a] = std::max(hi[a], c[a]);
  }
  double cells = 1;
  for (int a = 0; a < 3; ++a) {
    lo_[a] -= 1;
    n_[a] = hi[a] - lo_[a] + 2;
    cells *= static_cast<double>(n_[a]);
  }
  if (cells > 8.0 * static_cast<double>(fits_.size()) + 65536.0) {  // far-flung: hashed
    for (std::size_t k = 0; k < fit_cells.size(); ++k) {
      const auto& c = fit_cells[k];
      index_.emplace(PackCell(c[0], c[1], c[2]), static_cast<std::uint32_t>(k));
    }
    return;
  }
  dense_.assign(static_cast<std::size_t>(cells), -1);
  for (std::size_t k = 0; k < fit_cells.size(); ++k) {
    const auto& c = fit_cells[k];
    dense_[static_cast<std::size_t>(((c[0] - lo_[0]) * n_[1] + (c[1] - lo_[1])) * n_[2] +
                                    (c[2] - lo_[2]))] = static_cast<std::int32_t>(k);
  }
}

const LocalSurface::Fit* LocalSurface::FitAt(std::int64_t x, std::int64_t y, std::int64_t z) const {
  if (dense_.empty()) {
    auto it = index_.find(PackCell(x, y, z));
    return it != index_.end() ? &fits_[it->second] : nullptr;
  }
  x -= lo_[0], y -= lo_[1], z -= lo_[2];
  if (x < 0 || y < 0 || z < 0 || x >= n_[0] || y >= n_[1] || z >= n_[2]) return nullptr;
  const std::int32_t k = dense_[static_cast<std::size_t>((x * n_[1] + y) * n_[2] + z)];
  return k >= 0 ? &fits_[static_cast<std::size_t>(k)] : nullptr;
}

double LocalSurface::Relief(const Eigen::Vector3f& q) const {
  const std::int64_t cx = FloorToInt64(q.x() * inv_cell_), cy = FloorToInt64(q.y() * inv_cell_),
                     cz = FloorToInt64(q.z() * inv_cell_);
  const Fit* fit = FitAt(cx, cy, cz);
  if (fit == nullptr) {  // a cell without a fit of its own: the nearest neighbour's
    float best = std::numeric_limits<float>::max();
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dz = -1; dz <= 1; ++dz) {
          const Fit* n = FitAt(cx + dx, cy + dy, cz + dz);
          if (n == nullptr) continue;
          const float d2 = (n->origin - q).squaredNorm();
          if (d2 < best) best = d2, fit = n;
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
