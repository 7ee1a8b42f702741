// The cell's axes, counted once: the six robot joints q1..q6 and the turntable q7, in that order
// in every joint array (trajectories, limits, drive feedback), rad.
//
//   std::array<double, motion::kAxes> q{};   // q[0..5] robot, q[motion::kTurntableAxis] table
#pragma once

namespace inkcell::motion {

inline constexpr int kRobotJoints = 6;               ///< q1..q6
inline constexpr int kTurntableAxis = kRobotJoints;  ///< index of q7 in a joint array
inline constexpr int kAxes = kRobotJoints + 1;       ///< robot joints + turntable

}  // namespace inkcell::motion
