#include "sim/scan/path_truth.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <numbers>

#include "common/spatial_grid.h"

namespace inkcell::sim {
namespace {

constexpr float kCap = 3.0f;

// Point-to-polyline distance through a grid over the polyline vertices.
class PolylineDistance {
 public:
  PolylineDistance(const std::vector<std::vector<Eigen::Vector3d>>& lines,
                   const std::vector<bool>& closed)
      : lines_(lines), closed_(closed) {
    for (int l = 0; l < static_cast<int>(lines.size()); ++l) {
      for (int i = 0; i < static_cast<int>(lines[l].size()); ++i) {
        pts_.push_back(lines[l][i].cast<float>());
        owner_.push_back({l, i});
      }
    }
    grid_ = std::make_unique<SpatialGrid>(pts_, kCap);
  }

  double operator()(const Eigen::Vector3d& q, int* line, Eigen::Vector3d* nearest = nullptr) const {
    double best = kCap;
    int best_line = -1;
    Eigen::Vector3d best_point = q;
    grid_->ForEachWithin(q.cast<float>(), kCap, [&](std::uint32_t k, float) {
      const auto [l, i] = owner_[k];
      const auto& L = lines_[l];
      const int n = static_cast<int>(L.size());
      for (int j : {i - 1, i}) {
        if (!closed_[l] && (j < 0 || j + 1 >= n)) continue;
        const Eigen::Vector3d a = L[(j + n) % n], b = L[(j + 1 + n) % n];
        const Eigen::Vector3d ab = b - a;
        const double t = std::clamp((q - a).dot(ab) / std::max(ab.squaredNorm(), 1e-12), 0.0, 1.0);
        const double d = (a + t * ab - q).norm();
        if (d < best) {
          best = d;
          best_line = l;
          best_point = a + t * ab;
        }
      }
      if (n == 1) {
        const double d = (L[0] - q).norm();
        if (d < best) {
          best = d;
          best_line = l;
          best_point = L[0];
        }
      }
    });
    if (line != nullptr) *line = best_line;
    if (nearest != nullptr) *nearest = best_point;
    return best;
  }

 private:
  const std::vector<std::vector<Eigen::Vector3d>>& lines_;
  const std::vector<bool>& closed_;
  std::vector<Eigen::Vector3f> pts_;
  std::vector<std::pair<int, int>> owner_;
  std::unique_ptr<SpatialGrid> grid_;
};

}  // namespace

PathScore ScorePath(const std::vector<std::vector<Eigen::Vector3d>>& curves,
                    const std::vector<bool>& closed, const ScanTruth& truth, double cover_mm) {
  PathScore sc;
  std::vector<std::vector<Eigen::Vector3d>> lines;
  std::vector<bool> lines_closed;
  for (const auto& c : truth.centrelines) {
    lines.push_back(c.points);
    lines_closed.push_back(c.closed);
  }
  sc.grooves = static_cast<int>(lines.size());
  sc.curves = static_cast<int>(curves.size());
  const PolylineDistance to_truth(lines, lines_closed);
  const Eigen::Vector3d x_S = truth.T_S_B.linear().col(0);
  const double cos30 = std::cos(30.0 * std::numbers::pi / 180.0);
  double ss = 0, ss_polar = 0, ss_lat = 0;
  std::size_t n = 0, n_polar = 0;
  std::vector<char> followed(lines.size(), 0);
  for (std::size_t k = 0; k < curves.size(); ++k) {
    std::vector<int> votes(lines.size(), 0);
    for (const Eigen::Vector3d& p : curves[k]) {
      int line = -1;
      Eigen::Vector3d q;
      const double d = to_truth(p, &line, &q);
      if (line >= 0) ++votes[line];
      ss += d * d;
      // Lateral: the offset in the surface's tangent plane at the true point (depth removed).
      const Eigen::Vector3d nrm = (q - truth.center_mm).normalized();
      const Eigen::Vector3d v = p - q;
      const double lat = line >= 0 ? (v - v.dot(nrm) * nrm).norm() : d;
      ss_lat += lat * lat;
      sc.lateral_max_mm = std::max(sc.lateral_max_mm, lat);
      ++n;
      sc.max_mm = std::max(sc.max_mm, d);
      if (std::abs((p - truth.center_mm).normalized().dot(x_S)) > cos30) {
        ss_polar += d * d;
        ++n_polar;
        sc.polar_max_mm = std::max(sc.polar_max_mm, d);
      }
    }
    if (votes.empty()) continue;
    const auto owner = std::max_element(votes.begin(), votes.end()) - votes.begin();
    if (votes[owner] == 0) continue;
    followed[owner] = 1;
    if (closed[k] == truth.centrelines[owner].closed) ++sc.closed_match;
  }
  sc.distinct_grooves = static_cast<int>(std::count(followed.begin(), followed.end(), 1));
  sc.rms_mm = n ? std::sqrt(ss / n) : 0;
  sc.lateral_rms_mm = n ? std::sqrt(ss_lat / n) : 0;
  sc.polar_rms_mm = n_polar ? std::sqrt(ss_polar / n_polar) : 0;
  const PolylineDistance to_path(curves, closed);
  double total = 0, covered = 0;
  for (const auto& line : lines) {
    for (std::size_t i = 0; i < line.size(); ++i) {
      const double seg = (line[(i + 1) % line.size()] - line[i]).norm();
      total += seg;
      if (to_path(line[i], nullptr) <= cover_mm) covered += seg;
    }
  }
  sc.covered = total > 0 ? covered / total : 0;
  return sc;
}

}  // namespace inkcell::sim
