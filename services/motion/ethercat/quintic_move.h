// The executor's move to the start pose (ExecutorOptions::move_to_start): motion::QuinticJointMove
// (services/motion/core/joint_move.h), a joint-space quintic
// h(u) = 10u³ − 15u⁴ + 6u⁵ from one pose to another, at rest at both ends (h' = h'' = 0 at
// u = 0 and 1), its duration T the shortest that keeps every axis within a fraction f of its
// limits: peak velocity 1.875·d/T ≤ f·vel, peak acceleration 5.7735·d/T² ≤ f·acc, peak jerk
// 60·d/T³ ≤ f·jerk (d = |to − from| per axis), and at least 50 ms. Sampled at the bus cycle,
// valve off. Units: rad, s.
//
//   motion::Trajectory m = MoveBetween(actual_rad, traj.samples.front().q, cell.limits, opt);
//   motion::Trajectory run = PrependMove(m, traj, opt.cycle_s);   // m then traj, re-timed
#pragma once

#include <array>

#include "services/motion/core/cell.h"
#include "services/motion/core/trajectory.h"
#include "services/motion/ethercat/executor_options.h"

namespace inkcell::ethercat {

/// A slow joint-space move (quintic, at rest at both ends) from `from` to `to` within
/// options.move_limit_fraction of the velocity, acceleration and jerk limits, sampled at the cycle,
/// valve off. At least 2 samples; the last equals `to`.
motion::Trajectory MoveBetween(const std::array<double, kAxes>& from,
                               const std::array<double, kAxes>& to,
                               const motion::AxisLimits& limits, const ExecutorOptions& options);

/// `move` followed by every sample of `path`, re-timed to one sample per `cycle_s` (the move's
/// last sample and the path's first, equal, both kept: one cycle at rest between them).
motion::Trajectory PrependMove(motion::Trajectory move, const motion::Trajectory& path,
                               double cycle_s);

}  // namespace inkcell::ethercat
