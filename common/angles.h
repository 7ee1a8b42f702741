// Angle helpers (radians).
#pragma once

#include <cmath>
#include <numbers>

namespace inkcell {

/// `a` wrapped into (−π, π] (rad).
inline double WrapAngle(double a) {
  constexpr double kTwoPi = 2.0 * std::numbers::pi;
  double w = std::remainder(a, kTwoPi);  // [−π, π]
  if (w <= -std::numbers::pi) w += kTwoPi;
  return w;
}

}  // namespace inkcell
