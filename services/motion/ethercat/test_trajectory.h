// Test-only: a smooth joint trajectory out and back, for the master's tests against the
// simulator: axis j moves 0 → amplitude[j] → 0 rad along a raised cosine over `seconds` at the
// 1 ms bus cycle, starting at the drives' rest pose, the valve on between 10 % and 90 % of the
// time.
//
//   motion::Trajectory t = OutAndBack(0.6, {0.2, -0.16, 0.2, -0.16, 0.2, -0.16, 0.2});
#pragma once

#include <array>
#include <cmath>
#include <numbers>

#include "services/motion/core/trajectory.h"

namespace inkcell::ethercat {

inline motion::Trajectory OutAndBack(double seconds, const std::array<double, 7>& amplitude_rad) {
  motion::Trajectory t;
  t.cycle_s = 0.001;
  const int n = static_cast<int>(seconds / t.cycle_s) + 1;
  for (int k = 0; k < n; ++k) {
    motion::TrajectorySample s;
    s.t = k * t.cycle_s;
    const double u = s.t / seconds;
    for (int j = 0; j < 7; ++j) {
      s.q[j] = amplitude_rad[j] * 0.5 * (1 - std::cos(2 * std::numbers::pi * u));
    }
    s.valve = u >= 0.1 && u < 0.9;
    t.samples.push_back(s);
  }
  return t;
}

}  // namespace inkcell::ethercat
