// How well two groove ends continue each other across a gap: the test topology joins chain ends
// with, and the curve junctions.h bridges them with (DESIGN §5.4).
//
// In a gnomonic chart about the gap (great circles are straight lines there), each end's last
// path points are fitted with a quadratic y(x): the groove's position, direction and curvature as
// it enters the gap. Two ends continue each other when both fits predict the same curve across
// the gap. A seam that runs tangentially into another has the same direction as it but not the
// same curvature, so it is told apart; a straight crossing pairs each groove with itself.
//
//   inkcell::planning::EndFit f = inkcell::planning::FitEnds(end_a, end_b);
//   if (f.ok && f.mismatch_mm < 0.5) { /* one groove */ }
#pragma once

#include <vector>

#include "Eigen/Core"

namespace inkcell::planning {

/// A gnomonic chart about the unit vector m (x along ex, y along ey, unit ≈ radians).
struct GnomonicChart {
  Eigen::Vector3d m, ex, ey;
  /// The chart about the middle of a and b, x from a towards b.
  static GnomonicChart Between(const Eigen::Vector3d& a, const Eigen::Vector3d& b);
  Eigen::Vector2d To(const Eigen::Vector3d& p) const;
  Eigen::Vector3d Direction(const Eigen::Vector2d& c) const;
};

struct EndFit {
  bool ok = false;
  GnomonicChart chart;
  Eigen::Vector3d a = Eigen::Vector3d::Zero();  ///< y = a0 + a1·x + a2·x² fitted to end A
  Eigen::Vector3d b = Eigen::Vector3d::Zero();  ///< the same for end B
  double xa = 0, xb = 0;                        ///< chart x of the two end points
  double mismatch_mm = 0;  ///< RMS of the two fits' disagreement over the gap, mm
};

/// `end_a`, `end_b`: path points (frame B, mm), each starting at the end and going inwards.
/// Needs ≥ 2 points each (3 for curvature).
EndFit FitEnds(const std::vector<Eigen::Vector3d>& end_a,
               const std::vector<Eigen::Vector3d>& end_b);

}  // namespace inkcell::planning
