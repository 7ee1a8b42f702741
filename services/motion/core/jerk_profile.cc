#include "services/motion/core/jerk_profile.h"

#include <algorithm>
#include <cmath>

namespace inkcell::motion {

SmoothedPathProfile::SmoothedPathProfile(std::vector<AccelPiece> raw, SmoothingOptions options)
    : pieces_(std::move(raw)), window_s_(std::max(options.window_s, 1e-9)) {
  const std::size_t n = pieces_.size();
  start_t_.assign(n + 1, 0.0);
  start_s_.assign(n + 1, 0.0);
  start_v_.assign(n + 1, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    const double d = std::max(0.0, pieces_[i].duration_s), a = pieces_[i].accel_mm_s2;
    const double s0 = start_s_[i], v0 = start_v_[i];
    start_t_[i + 1] = start_t_[i] + d;
    start_s_[i + 1] = s0 + v0 * d + 0.5 * a * d * d;
    start_v_[i + 1] = v0 + a * d;
  }
}

std::size_t SmoothedPathProfile::PieceAt(double t_s) const {
  // The last piece whose start is ≤ t (pieces of zero duration are skipped by upper_bound).
  const auto it = std::upper_bound(start_t_.begin(), start_t_.end() - 1, t_s);
  return it == start_t_.begin() ? 0 : static_cast<std::size_t>(it - start_t_.begin()) - 1;
}

PathState SmoothedPathProfile::Raw(double t_s) const {
  if (pieces_.empty() || t_s <= 0) return {};
  if (t_s >= raw_duration_s()) return {length_mm(), 0, 0, 0};
  const std::size_t i = PieceAt(t_s);
  const double tau = t_s - start_t_[i], a = pieces_[i].accel_mm_s2;
  return {start_s_[i] + start_v_[i] * tau + 0.5 * a * tau * tau, start_v_[i] + a * tau, a, 0};
}

double SmoothedPathProfile::IntegralAbove(double a_s, double b_s, double s_ref_mm) const {
  // Piece by piece, each relative to s_ref: the result has the rounding of the window's own
  // numbers, not of the whole profile's integral.
  double sum = 0;
  const double T = raw_duration_s();
  if (a_s < 0) {
    sum += (std::min(b_s, 0.0) - a_s) * (0.0 - s_ref_mm);
    a_s = 0;
  }
  if (b_s > T) {
    sum += (b_s - std::max(a_s, T)) * (length_mm() - s_ref_mm);
    b_s = T;
  }
  if (pieces_.empty() || a_s >= b_s) return sum;
  for (std::size_t i = PieceAt(a_s); i < pieces_.size() && start_t_[i] < b_s; ++i) {
    const double t0 = std::max(a_s, start_t_[i]), t1 = std::min(b_s, start_t_[i + 1]);
    if (t1 <= t0) continue;
    const double acc = pieces_[i].accel_mm_s2, u0 = t0 - start_t_[i];
    const double s0 = start_s_[i] + start_v_[i] * u0 + 0.5 * acc * u0 * u0 - s_ref_mm;
    const double v0 = start_v_[i] + acc * u0, d = t1 - t0;
    sum += s0 * d + 0.5 * v0 * d * d + acc * d * d * d / 6.0;
  }
  return sum;
}

PathState SmoothedPathProfile::At(double t_s) const {
  const double t = std::clamp(t_s, 0.0, duration_s()), w = window_s_;
  const PathState now = Raw(t), then = Raw(t - w);
  // Averaging relative to s at the window's start keeps the difference of two large integrals
  // out of the result's rounding.
  const double mean = then.s_mm + IntegralAbove(t - w, t, then.s_mm) / w;
  PathState out;
  out.s_mm = std::clamp(mean, 0.0, length_mm());
  out.v_mm_s = (now.s_mm - then.s_mm) / w;
  out.a_mm_s2 = (now.v_mm_s - then.v_mm_s) / w;
  out.jerk_mm_s3 = (now.a_mm_s2 - then.a_mm_s2) / w;
  return out;
}

double SmoothedPathProfile::TimeAt(double s_mm) const {
  if (s_mm <= 0) return 0;
  double lo = 0, hi = duration_s();
  if (s_mm >= length_mm()) {
    // The first time the end is reached: the smoothed profile can reach it before duration_s()
    // only if the raw one ends with a dwell; search it like any other point.
    s_mm = length_mm();
  }
  while (hi - lo > 1e-10) {
    const double mid = 0.5 * (lo + hi);
    (At(mid).s_mm < s_mm ? lo : hi) = mid;
  }
  return hi;
}

}  // namespace inkcell::motion
