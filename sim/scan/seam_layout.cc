#include "sim/scan/seam_layout.h"

#include <algorithm>
#include <cmath>

#include "common/grid_key.h"

namespace inkcell::sim {
namespace {

// Distance from u to the chord segment [a, b] (≈ the angle for the short chords used here: the
// error is of third order in the distance).
double SegmentDistance(const Eigen::Vector3d& u, const Eigen::Vector3d& a,
                       const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double L2 = ab.squaredNorm();
  const double t = L2 > 0 ? std::clamp((u - a).dot(ab) / L2, 0.0, 1.0) : 0.0;
  return (u - (a + t * ab)).norm();
}

}  // namespace

SeamField::SeamField(const std::vector<Seam>& seams, double reach_rad)
    : reach_(reach_rad), inv_cell_(1.0 / reach_rad) {
  for (const Seam& s : seams) {
    const std::size_t n = s.dirs.size();
    if (n < 2) continue;
    const std::size_t segs = s.closed ? n : n - 1;
    for (std::size_t i = 0; i < segs; ++i) {
      a_.push_back(s.dirs[i]);
      b_.push_back(s.dirs[(i + 1) % n]);
    }
    for (std::size_t i = 0; i < n; i += 8) coarse_.push_back(s.dirs[i]);
  }
  for (std::uint32_t k = 0; k < a_.size(); ++k) {
    cells_[Key(0.5 * (a_[k] + b_[k]), 0, 0, 0)].push_back(k);
  }
}

std::uint64_t SeamField::Key(const Eigen::Vector3d& u, int dx, int dy, int dz) const {
  return PackCell(static_cast<int>(std::floor(u.x() * inv_cell_)) + dx,
                  static_cast<int>(std::floor(u.y() * inv_cell_)) + dy,
                  static_cast<int>(std::floor(u.z() * inv_cell_)) + dz);
}

double SeamField::Distance(const Eigen::Vector3d& u) const {
  double best = reach_;
  for (int dx = -1; dx <= 1; ++dx) {
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dz = -1; dz <= 1; ++dz) {
        auto it = cells_.find(Key(u, dx, dy, dz));
        if (it == cells_.end()) continue;
        for (std::uint32_t k : it->second) best = std::min(best, SegmentDistance(u, a_[k], b_[k]));
      }
    }
  }
  return best;
}

double SeamField::Clearance(const Eigen::Vector3d& u) const {
  double best = 4.0;
  for (const Eigen::Vector3d& c : coarse_) best = std::min(best, (u - c).squaredNorm());
  const double chord = std::sqrt(best);
  if (chord < 0.5 * reach_) return std::min(Distance(u), 2.0 * std::asin(0.5 * chord));
  return 2.0 * std::asin(std::min(1.0, 0.5 * chord));
}

}  // namespace inkcell::sim
