// The executor's move to the start pose (ExecutorOptions::move_to_start): motion::
// JerkLimitedJointMove (services/motion/core/joint_move.h), the time-optimal rest-to-rest move
// along the straight line in joint space from where the arm stands to the trajectory's first
// sample, under options.move_limit_fraction of every axis's velocity, acceleration and jerk
// limit (the "double S": jerk bounded, acceleration continuous, at rest at both ends) — the
// same law as the planner's park moves, so no sample the drives get has unbounded jerk. Sampled
// at the bus cycle, valve off. Units: rad, s.
//
//   motion::Trajectory m = MoveBetween(actual_rad, traj.samples.front().q, cell.limits, opt);
//   motion::Trajectory run = PrependMove(m, traj, opt.cycle_s);   // m then traj, re-timed
#pragma once

#include <array>

#include "services/motion/core/cell.h"
#include "services/motion/core/trajectory.h"
#include "services/motion/ethercat/executor_options.h"

namespace inkcell::ethercat {

/// The jerk-limited joint move from `from` to `to` within options.move_limit_fraction of the
/// velocity, acceleration and jerk limits, sampled at options.cycle_s, valve off. At least 2
/// samples; the first equals `from`, the last `to` (a move of no distance: `to` twice).
motion::Trajectory MoveBetween(const std::array<double, kAxes>& from,
                               const std::array<double, kAxes>& to,
                               const motion::AxisLimits& limits, const ExecutorOptions& options);

/// `move` followed by every sample of `path`, re-timed to one sample per `cycle_s` (the move's
/// last sample and the path's first, equal, both kept: one cycle at rest between them).
motion::Trajectory PrependMove(motion::Trajectory move, const motion::Trajectory& path,
                               double cycle_s);

}  // namespace inkcell::ethercat
