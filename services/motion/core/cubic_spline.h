// A clamped cubic spline y(x) through knots (x_i, y_i) with given end slopes: C² everywhere, so
// a joint interpolated along the path by it has a continuous second derivative in path length
// and a bounded third one — the joint's acceleration then has no steps at the path samples (a
// C¹ Hermite interpolation steps q'' at every sample, which at constant pen speed is a step of
// joint acceleration and an unbounded jerk).
//
//   inkcell::motion::CubicSpline q({0, 0.5, 1.0}, {0.1, 0.12, 0.15}, /*slope_begin=*/0.04,
//                                  /*slope_end=*/0.06);
//   double y = q.At(0.7);
//
// Units are the caller's (here: mm of path, rad).
#pragma once

#include <cstddef>
#include <vector>

namespace inkcell::motion {

class CubicSpline {
 public:
  /// x strictly increasing, y the same size (≥ 2). Slopes are dy/dx at the first and last knot.
  CubicSpline(std::vector<double> x, std::vector<double> y, double slope_begin, double slope_end);

  /// y at x, clamped to the knots' range. `hint` (optional, in/out) is the interval last used: a
  /// caller that walks x upwards pays O(1) per call.
  double At(double x, std::size_t* hint = nullptr) const;
  /// Second derivative at knot i.
  double SecondDerivativeAtKnot(std::size_t i) const { return m_[i]; }

 private:
  std::vector<double> x_, y_, m_;  // m_: second derivatives at the knots
};

}  // namespace inkcell::motion
