// A joint-space move of the cell's axes between two poses, at rest at both ends: the quintic
// h(u) = 10u³ − 15u⁴ + 6u⁵ (h' = h'' = 0 at u = 0 and 1), its duration T the shortest that keeps
// every axis within a fraction f of its limits — peak velocity 1.875·d/T ≤ f·vel, peak
// acceleration 5.7735·d/T² ≤ f·acc, peak jerk 60·d/T³ ≤ f·jerk (d = |to − from| per axis) — and
// at least 50 ms; sampled at `cycle_s`, valve off. The planner's moves from and to the park pose
// and the executor's move to the start use it. Units: rad, s.
//
//   Trajectory m = QuinticJointMove(cell.park, traj.samples.front().q, cell.limits, 0.9, 0.001);
#pragma once

#include <array>

#include "services/motion/core/axes.h"
#include "services/motion/core/cell.h"
#include "services/motion/core/trajectory.h"

namespace inkcell::motion {

/// The move (see the file comment); at least 2 samples, t from 0, the last sample equal to `to`.
/// `limit_fraction` in (0, 1].
Trajectory QuinticJointMove(const std::array<double, kAxes>& from,
                            const std::array<double, kAxes>& to, const AxisLimits& limits,
                            double limit_fraction, double cycle_s);

}  // namespace inkcell::motion
