// Scores a planned ink path against a simulated ball's true groove centrelines.
//
//   inkcell::sim::PathScore s = inkcell::sim::ScorePath(curves_S, closed, truth);
//   // s.rms_mm: path → truth lateral error; s.covered: share of the true length the path covers
//
// Distances are point-to-segment distances to the dense true polylines (frame S, mm), capped at
// 3 mm (a point farther than that from every groove counts as 3 mm).
#pragma once

#include <vector>

#include "Eigen/Core"
#include "sim/scan/scan_simulator.h"

namespace inkcell::sim {

struct PathScore {
  double rms_mm = 0;          ///< RMS distance of the path points to the nearest groove
  double max_mm = 0;          ///< largest such distance
  double lateral_rms_mm = 0;  ///< the same in the surface's tangent plane (depth error removed)
  double lateral_max_mm = 0;
  double covered = 0;       ///< share of the true groove length within `cover_mm` of the path
  double polar_rms_mm = 0;  ///< RMS over path points within 30° of the poles (±X of B)
  double polar_max_mm = 0;
  int curves = 0;            ///< planned curves
  int grooves = 0;           ///< true grooves
  int closed_match = 0;      ///< curves whose closedness matches the groove they follow
  int distinct_grooves = 0;  ///< grooves followed by at least one curve
};

/// `curves`: planned polylines in the scan frame S (mm), `closed` per curve. `cover_mm` is the
/// coverage tolerance (the 0.5 mm).
PathScore ScorePath(const std::vector<std::vector<Eigen::Vector3d>>& curves,
                    const std::vector<bool>& closed, const ScanTruth& truth, double cover_mm = 0.5);

}  // namespace inkcell::sim
