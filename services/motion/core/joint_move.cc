#include "services/motion/core/joint_move.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

#include "services/motion/core/jerk_profile.h"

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

namespace {

// The time-optimal rest-to-rest double S over length 1 under v_max, a_max, j_max, as the raw
// trapezoid (accelerate at a for v/a, cruise, decelerate) and the averaging window a/j that
// SmoothedPathProfile turns into it. Its duration v/a + a/j + 1/v is the shortest when the
// peak speed v and acceleration a are the largest the length allows:
//  - both limits reached when the ramps (v/a + a/j each) leave room for a cruise;
//  - else a at a_max and v from 1 = v·(v/a + a/j) when v still reaches a²/j;
//  - else a triangle of acceleration: a = ∛(j²/2), v = a²/j.
// Each raw ramp lasts v/a ≥ a/j and the raw cruise 1/v − v/a ≥ a/j, so the averaged pieces
// do not overlap: acceleration within ±a, jerk within ±j.
SmoothedPathProfile ShortestDoubleS(double v_max, double a_max, double j_max) {
  double a = std::min(a_max, std::sqrt(v_max * j_max));
  double v = v_max;
  if (v * (v / a + a / j_max) > 1.0) {
    a = a_max;
    const double w = a / j_max;
    v = 0.5 * a * (std::sqrt(w * w + 4.0 / a) - w);
    if (v < a * a / j_max) {
      a = std::cbrt(0.5 * j_max * j_max);
      v = a * a / j_max;
    }
  }
  const double ramp = v / a, cruise = std::max(0.0, 1.0 / v - ramp);
  return SmoothedPathProfile({{ramp, a}, {cruise, 0.0}, {ramp, -a}},
                             {.window_s = std::isfinite(j_max) ? a / j_max : 0.0});
}

}  // namespace

Trajectory JerkLimitedJointMove(const std::array<double, kAxes>& from,
                                const std::array<double, kAxes>& to, const AxisLimits& limits,
                                double limit_fraction, double cycle_s) {
  // The line's parameter u ∈ [0, 1] moves axis j by d_j·u: its limits are the tightest of
  // f·limit / d_j.
  constexpr double kInf = std::numeric_limits<double>::infinity();
  double v_max = kInf, a_max = kInf, j_max = kInf;
  const double f = limit_fraction;
  for (int j = 0; j < kAxes; ++j) {
    const double d = std::abs(to[j] - from[j]);
    if (d == 0) continue;
    v_max = std::min(v_max, f * limits.vel[j] / d);
    a_max = std::min(a_max, f * limits.acc[j] / d);
    if (limits.jerk[j] > 0) j_max = std::min(j_max, f * limits.jerk[j] / d);
  }
  Trajectory m;
  m.cycle_s = cycle_s;
  if (!std::isfinite(v_max)) {  // no distance
    m.samples.resize(2);
    m.samples[0].q = m.samples[1].q = to;
    m.samples[1].t = cycle_s;
    return m;
  }
  const SmoothedPathProfile u(ShortestDoubleS(v_max, a_max, j_max));
  const auto n = static_cast<std::size_t>(std::ceil(u.duration_s() / cycle_s - 1e-9)) + 1;
  m.samples.resize(std::max<std::size_t>(n, 2));
  for (std::size_t k = 0; k < m.samples.size(); ++k) {
    const double t = k * cycle_s;
    const double h = std::clamp(u.At(t).s_mm / u.length_mm(), 0.0, 1.0);
    m.samples[k].t = t;
    for (int j = 0; j < kAxes; ++j) m.samples[k].q[j] = from[j] + (to[j] - from[j]) * h;
  }
  m.samples.front().q = from;
  m.samples.back().q = to;
  return m;
}

}  // namespace inkcell::motion
