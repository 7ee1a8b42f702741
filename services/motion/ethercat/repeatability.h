// Path repeatability as in the paper's §3.9 / Table 1: the same path run N times, the pen tip
// position of each run at each path point computed by forward kinematics from the drives'
// recorded ACTUAL joint positions, then per point the standard deviations σx, σy, σz over the
// runs and the spatial repeatability sqrt(σx² + σy² + σz²), reported at the start, middle and
// end points and over all points.
//
//   std::vector<std::vector<std::array<double, motion::kAxes>>> runs;  // runs[r][k] = actual q at
//   sample k absl::StatusOr<RepeatabilityReport> rep = ComputeRepeatability(runs, cell);
//   std::printf("%.4f mm\n", rep->end.spatial_mm);
#pragma once

#include <array>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "absl/status/statusor.h"
#include "services/motion/core/cell.h"

namespace inkcell::ethercat {

/// Repeatability at one path point, mm (robot base frame W).
struct PointRepeatability {
  std::size_t sample = 0;                                 ///< index of the path point
  Eigen::Vector3d mean_mm{0, 0, 0};                       ///< mean pen tip position over the runs
  double sigma_x_mm = 0, sigma_y_mm = 0, sigma_z_mm = 0;  ///< sample standard deviations
  double spatial_mm = 0;                                  ///< sqrt(σx² + σy² + σz²)
};

struct RepeatabilityReport {
  int runs = 0;
  std::size_t points = 0;
  PointRepeatability start, middle, end;
  /// Over all points: the means of σx, σy, σz and of the spatial repeatability, and its maximum.
  double mean_sigma_x_mm = 0, mean_sigma_y_mm = 0, mean_sigma_z_mm = 0;
  double mean_spatial_mm = 0, max_spatial_mm = 0;
  std::size_t max_spatial_sample = 0;
};

/// `runs[r][k]` holds the actual joint positions (rad, q1..q7) of run r at path point k.
/// INVALID_ARGUMENT for fewer than 2 runs, no points, or runs of different lengths. The pen tip
/// is FK(q1..q6) · T_F_P in the robot base frame (the turntable q7 does not move the pen).
absl::StatusOr<RepeatabilityReport> ComputeRepeatability(
    const std::vector<std::vector<std::array<double, motion::kAxes>>>& runs,
    const motion::Cell& cell);

}  // namespace inkcell::ethercat
