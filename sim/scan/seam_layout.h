// Groove layouts of real balls as centrelines on the unit sphere, and fast distance queries to
// them (for the scan simulator and the renderer).
//
// A seam is a polyline of unit vectors in the ball frame B (spacing ≤ 0.5 mm on the ball), open
// or closed; it need not be a circle. The classic 8-panel ball, for one, has two curved seams
// that run tangentially into the equator where the meridian crosses it.
//
//   std::vector<inkcell::sim::Seam> seams = inkcell::sim::LayoutSeams(layout, 12.0);
//   inkcell::sim::SeamField field(seams, /*reach_rad=*/0.05);
//   double d = field.Distance(u);  // angle (rad) from unit vector u to the nearest centreline,
//                                  // or reach_rad when nothing is nearer
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "absl/container/flat_hash_map.h"

namespace inkcell::sim {

/// One groove centreline, frame B.
struct Seam {
  std::string name;
  bool closed = true;
  std::vector<Eigen::Vector3d> dirs;  ///< unit vectors; closed: the last joins the first
};

/// Samples a closed curve f(t), t ∈ [0, 1), with unit vectors `spacing_rad` apart along it.
/// f must be continuous and f(1) = f(0).
template <typename F>
std::vector<Eigen::Vector3d> SampleClosedCurve(F&& f, double spacing_rad) {
  constexpr int kFine = 200'000;
  std::vector<Eigen::Vector3d> out;
  Eigen::Vector3d prev = f(0.0).normalized();
  out.push_back(prev);
  double run = 0;
  for (int i = 1; i < kFine; ++i) {
    const Eigen::Vector3d p = f(static_cast<double>(i) / kFine).normalized();
    run += (p - prev).norm();
    if (run >= spacing_rad) {
      out.push_back(p);
      run = 0;
    }
    prev = p;
  }
  return out;
}

/// Nearest-centreline distances on the unit sphere.
class SeamField {
 public:
  /// `reach_rad`: the farthest distance Distance() resolves (larger distances return reach_rad).
  SeamField(const std::vector<Seam>& seams, double reach_rad);

  /// Angle (rad) from the unit vector u to the nearest centreline, capped at reach_rad.
  double Distance(const Eigen::Vector3d& u) const;
  /// Angle (rad) to the nearest centreline, uncapped (slower: for panel centres and logos).
  double Clearance(const Eigen::Vector3d& u) const;

 private:
  std::uint64_t Key(const Eigen::Vector3d& u, int dx, int dy, int dz) const;

  double reach_;
  double inv_cell_;
  std::vector<Eigen::Vector3d> a_, b_;   // segments (chords between consecutive samples)
  std::vector<Eigen::Vector3d> coarse_;  // every few samples, for Clearance
  absl::flat_hash_map<std::uint64_t, std::vector<std::uint32_t>> cells_;
};

}  // namespace inkcell::sim
