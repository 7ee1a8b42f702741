// A picture of a trajectory for people (`inkcell trajectory --plot traj.png`): joint positions
// and velocities over time with the limits, the valve-on spans and every limit violation marked.
// Its own library (inkcell_motion_plot), linked by the CLI, the motion service and tests, not by
// the motion core.
//
//   INKCELL_RETURN_IF_ERROR(
//       inkcell::motion::WriteTrajectoryPlot("traj.png", traj, cell.limits));
#pragma once

#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "services/motion/core/cell.h"
#include "services/motion/core/trajectory.h"

namespace inkcell::motion {

/// Size of the PNG written by WriteTrajectoryPlot, pixels.
inline constexpr int kTrajectoryPlotWidth = 1600;
inline constexpr int kTrajectoryPlotHeight = 1000;

/// A PNG a person can read: joint positions (top) and velocities (bottom) over time for all 7
/// axes, each with its limits drawn, the valve-on spans shaded, and where a limit binds marked.
///
/// Positions are in rad; when the turntable's range would stretch the shared position scale more
/// than twice, q7 gets its own small panel between the two. Velocities (rad/s) are forward finite
/// differences of the samples, drawn with ±limits.vel as dashed lines in the axis colour;
/// position limits are drawn where they fall inside the shown range. Samples beyond a velocity
/// or position limit are marked in red (dots and ticks on the panel's bottom edge) and counted in
/// a red line under the title; red appears nowhere else. The velocity scale stops at 2.5× the
/// largest velocity limit (values beyond are drawn on the edge, and the title says so), so one
/// glitch sample cannot flatten the other curves. With more samples than pixel columns
/// each column shows the min/max of its samples, so single-sample spikes stay visible.
/// INVALID_ARGUMENT for no samples, non-finite or non-increasing times, non-finite angles,
/// limits.vel not positive and finite, or pos_min > pos_max; otherwise the errors of WritePng.
absl::Status WriteTrajectoryPlot(const std::string& path, const Trajectory& traj,
                                 const AxisLimits& limits);

/// What else a plot marks.
struct TrajectoryPlotMarks {
  /// The sample of minimum clearance (MotionReport::min_clearance_sample): a dashed violet line
  /// through every panel at its time, and `min_clearance_label` (e.g. "min clearance 18.0 mm,
  /// pen / ball") under the legend. nullopt: none. Out of range: INVALID_ARGUMENT.
  std::optional<std::size_t> min_clearance_sample;
  std::string min_clearance_label;
};
absl::Status WriteTrajectoryPlot(const std::string& path, const Trajectory& traj,
                                 const AxisLimits& limits, const TrajectoryPlotMarks& marks);

/// The same picture as PNG bytes in memory (the motion service's GetTrajectoryPlot): always
/// kTrajectoryPlotWidth × kTrajectoryPlotHeight, so its size is bounded whatever the trajectory's
/// length. The input errors of WriteTrajectoryPlot; INTERNAL if the encoder fails.
absl::StatusOr<std::string> EncodeTrajectoryPlot(const Trajectory& traj, const AxisLimits& limits,
                                                 const TrajectoryPlotMarks& marks = {});

}  // namespace inkcell::motion
