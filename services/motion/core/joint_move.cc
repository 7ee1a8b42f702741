#include "services/motion/core/joint_move.h"

#include <algorithm>
#include <cmath>
#include <cstddef>

namespace inkcell::motion {

Trajectory QuinticJointMove(const std::array<double, kAxes>& from,
                            const std::array<double, kAxes>& to, const AxisLimits& limits,
                            double limit_fraction, double cycle_s) {
  // Peak velocity 1.875 d/T, peak acceleration 5.7735 d/T², peak jerk 60 d/T³ (at both ends,
  // where the move leaves and reaches rest).
  double T = 0.05;
  const double f = limit_fraction;
  for (int j = 0; j < kAxes; ++j) {
    const double d = std::abs(to[j] - from[j]);
    T = std::max({T, 1.875 * d / (f * limits.vel[j]), std::sqrt(5.7735 * d / (f * limits.acc[j]))});
    if (limits.jerk[j] > 0) T = std::max(T, std::cbrt(60 * d / (f * limits.jerk[j])));
  }
  const auto n = static_cast<std::size_t>(std::ceil(T / cycle_s)) + 1;
  Trajectory m;
  m.cycle_s = cycle_s;
  m.samples.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const double u = static_cast<double>(k) / static_cast<double>(n - 1);
    const double h = u * u * u * (10 - 15 * u + 6 * u * u);
    m.samples[k].t = k * cycle_s;
    for (int j = 0; j < kAxes; ++j) m.samples[k].q[j] = from[j] + (to[j] - from[j]) * h;
  }
  m.samples.back().q = to;
  return m;
}

}  // namespace inkcell::motion
