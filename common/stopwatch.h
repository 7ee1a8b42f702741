// Wall-clock timing for the per-step "timings_ms" every stage reports.
//
//   const inkcell::Clock::time_point t0 = inkcell::Clock::now();
//   ...
//   double ms = inkcell::MillisecondsSince(t0);   // or MillisecondsBetween(t0, t1)
#pragma once

#include <chrono>

namespace inkcell {

using Clock = std::chrono::steady_clock;

/// Elapsed time from a to b, ms.
inline double MillisecondsBetween(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

/// Elapsed time since t, ms.
inline double MillisecondsSince(Clock::time_point t) {
  return MillisecondsBetween(t, Clock::now());
}

}  // namespace inkcell
