// The turntable turns without end (ExecutorOptions::wrap_turntable): the same motion one or more
// full turns away is the same motion of the ball. Before a move to the start, the trajectory is
// shifted by the whole number of turns k = round((actual q7 − first q7) / 2π) that brings its
// start nearest to where the table stands, instead of unwinding the table first (the previous
// ball may have left it many turns away). Only q7 changes, by exactly k·2π rad; the shift is
// taken only when the shifted trajectory still passes ValidateTrajectory (preflight.h).
//
//   std::optional<motion::Trajectory> w = WrapTurntable(traj, actual_rad[6], cell.limits, opt);
//   const motion::Trajectory& run = w ? *w : traj;
#pragma once

#include <optional>

#include "services/motion/core/cell.h"
#include "services/motion/core/trajectory.h"
#include "services/motion/ethercat/executor_options.h"

namespace inkcell::ethercat {

/// Whole turns (as a double) from `traj`'s first q7 to the turn nearest `actual_table_rad`.
double NearestTableTurns(const motion::Trajectory& traj, double actual_table_rad);

/// `traj` with q7 shifted by NearestTableTurns turns; nullopt when that is zero turns or the
/// shifted trajectory is outside the limits (then `traj` runs as it is).
std::optional<motion::Trajectory> WrapTurntable(const motion::Trajectory& traj,
                                                double actual_table_rad,
                                                const motion::AxisLimits& limits,
                                                const ExecutorOptions& options);

}  // namespace inkcell::ethercat
