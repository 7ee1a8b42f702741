// Joint-space moves of the cell's axes between two poses, at rest at both ends, sampled at
// `cycle_s` with the valve off, all axes on one straight line in joint space (they start and
// stop together). Units: rad, s.
//
// QuinticJointMove: h(u) = 10u³ − 15u⁴ + 6u⁵ (h' = h'' = 0 at u = 0 and 1), its duration T the
// shortest that keeps every axis within a fraction f of its limits — peak velocity 1.875·d/T ≤
// f·vel, peak acceleration 5.7735·d/T² ≤ f·acc, peak jerk 60·d/T³ ≤ f·jerk (d = |to − from| per
// axis) — and at least 50 ms. The executor's move to the start uses it (a slow, smooth move
// from wherever the arm stands).
//
// JerkLimitedJointMove: the time-optimal rest-to-rest move along the same line under bounded
// velocity, acceleration and jerk (the 7-phase "double S"), for the planner's moves from and to
// the park pose. Along the line u ∈ [0, 1] each axis moves d·u, so u's limits are the tightest
// of f·limit / d over the axes; the profile is the path time law's own (jerk_profile.h): an
// acceleration-limited trapezoid averaged over a window of peak acceleration / jerk, which is
// exactly the double S when each ramp and the cruise last at least one window. A quintic needs
// 1.875× its mean speed; this one cruises at the velocity limit, so a 1.7 rad move at the
// default cell's 0.9 of its limits takes 0.84 s instead of 1.13 s.
//
//   Trajectory m = JerkLimitedJointMove(cell.park, traj.samples.front().q, cell.limits, 0.9,
//                                       cell.bus_cycle_s);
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

/// The time-optimal jerk-limited move (see the file comment) within `limit_fraction` of every
/// axis's velocity, acceleration and jerk limit (> 0; a jerk limit ≤ 0 binds nothing, as for
/// the quintic): at least 2 samples, t from 0, the first sample `from`, the last exactly `to`,
/// every sample on the line from → to. It lasts the double S's duration rounded up to whole
/// cycles (the last sample at rest at `to`); a move of no distance is `to` twice, one cycle
/// apart. `limit_fraction` in (0, 1].
Trajectory JerkLimitedJointMove(const std::array<double, kAxes>& from,
                                const std::array<double, kAxes>& to, const AxisLimits& limits,
                                double limit_fraction, double cycle_s);

}  // namespace inkcell::motion
