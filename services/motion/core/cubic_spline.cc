#include "services/motion/core/cubic_spline.h"

#include <algorithm>

namespace inkcell::motion {

CubicSpline::CubicSpline(std::vector<double> x, std::vector<double> y, double slope_begin,
                         double slope_end)
    : x_(std::move(x)), y_(std::move(y)), m_(x_.size(), 0.0) {
  const std::size_t n = x_.size();
  if (n < 2) return;
  // The tridiagonal system for the second derivatives (clamped ends), by the Thomas algorithm:
  //   h[i−1]·m[i−1] + 2(h[i−1] + h[i])·m[i] + h[i]·m[i+1] = 6(d[i] − d[i−1]),
  // with d[i] the slope of interval i and 2h·m0 + h·m1 = 6(d0 − slope_begin) at the first knot.
  std::vector<double> c(n, 0.0), r(n, 0.0);
  auto h = [&](std::size_t i) { return x_[i + 1] - x_[i]; };
  auto d = [&](std::size_t i) { return (y_[i + 1] - y_[i]) / h(i); };
  double diag = 2 * h(0);
  c[0] = h(0) / diag;
  r[0] = 6 * (d(0) - slope_begin) / diag;
  for (std::size_t i = 1; i < n; ++i) {
    const double lower = h(i - 1);
    const double upper = i + 1 < n ? h(i) : 0.0;
    const double rhs = i + 1 < n ? 6 * (d(i) - d(i - 1)) : 6 * (slope_end - d(i - 1));
    diag = (i + 1 < n ? 2 * (h(i - 1) + h(i)) : 2 * h(i - 1)) - lower * c[i - 1];
    c[i] = upper / diag;
    r[i] = (rhs - lower * r[i - 1]) / diag;
  }
  m_[n - 1] = r[n - 1];
  for (std::size_t i = n - 1; i-- > 0;) m_[i] = r[i] - c[i] * m_[i + 1];
}

double CubicSpline::At(double x, std::size_t* hint) const {
  const std::size_t n = x_.size();
  if (n == 0) return 0;
  if (n == 1) return y_[0];
  x = std::clamp(x, x_.front(), x_.back());
  std::size_t i = hint != nullptr ? std::min(*hint, n - 2) : 0;
  if (x < x_[i] || x > x_[i + 1]) {
    i = static_cast<std::size_t>(std::upper_bound(x_.begin(), x_.end(), x) - x_.begin());
    i = std::clamp<std::size_t>(i, 1, n - 1) - 1;
  }
  if (hint != nullptr) *hint = i;
  const double hi = x_[i + 1] - x_[i];
  const double a = (x_[i + 1] - x) / hi, b = (x - x_[i]) / hi;
  return a * y_[i] + b * y_[i + 1] +
         ((a * a * a - a) * m_[i] + (b * b * b - b) * m_[i + 1]) * hi * hi / 6.0;
}

}  // namespace inkcell::motion
