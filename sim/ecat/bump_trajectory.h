// Test helper: a short joint trajectory the simulated drives can run from their rest pose (all
// joints 0): q1 and q7 ramp out and back smoothly (0 → 0.2 rad and 0 → 0.3 rad → 0) over
// `seconds` at the 1 ms bus cycle, the valve on in the middle third. For tests of the execution
// layer and the motion service against the in-process simulator.
//
//   motion::Trajectory t = inkcell::ecat_sim::BumpTrajectory(0.3);  // 300 samples
#pragma once

#include <cmath>
#include <numbers>

#include "services/motion/core/trajectory.h"

namespace inkcell::ecat_sim {

inline motion::Trajectory BumpTrajectory(double seconds) {
  motion::Trajectory t;
  const int n = static_cast<int>(seconds * 1000);
  for (int k = 0; k < n; ++k) {
    motion::TrajectorySample s;
    s.t = k * 0.001;
    const double u = static_cast<double>(k) / (n - 1);
    const double bump = 0.5 * (1 - std::cos(2 * std::numbers::pi * u));  // 0 → 1 → 0, smooth
    s.q[0] = 0.2 * bump;
    s.q[6] = 0.3 * bump;
    s.valve = u > 1.0 / 3 && u < 2.0 / 3;
    t.samples.push_back(s);
  }
  return t;
}

}  // namespace inkcell::ecat_sim
