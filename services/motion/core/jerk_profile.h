// A path-speed profile with bounded jerk: an acceleration-limited profile (pieces of constant
// path acceleration, from rest to rest) smoothed by a moving average of width window_s in time.
//
// Why a moving average (an FIR filter in time): the average of a speed whose acceleration stays
// within [a_min, a_max] has a continuous acceleration within the same range and a jerk of at
// most (a_max − a_min) / window_s; where the raw speed is constant for a whole window the smoothed
// speed is the same constant (the pen keeps the ink speed), and the path length is kept exactly.
// A dwell of window_s in the raw profile (at a corner of the pen path) stays a stop: the smoothed
// pen reaches it with zero speed and zero acceleration at the dwell's end time. The smoothed
// profile lasts window_s longer than the raw one.
//
//   std::vector<inkcell::motion::AccelPiece> raw = {{0.1, 1000}, {1.0, 0}, {0.1, -1000}};
//   inkcell::motion::SmoothedPathProfile p(raw, {.window_s = 0.05});
//   inkcell::motion::PathState st = p.At(0.5);  // st.s_mm, st.v_mm_s, st.a_mm_s2, st.jerk_mm_s3
//
// Units: mm along the path, s.
#pragma once

#include <vector>

namespace inkcell::motion {

/// A stretch of the raw profile with constant path acceleration.
struct AccelPiece {
  double duration_s = 0;   ///< ≥ 0
  double accel_mm_s2 = 0;  ///< s̈ over the piece
};

/// Where the pen is along the path at one instant.
struct PathState {
  double s_mm = 0;        ///< path length from the start
  double v_mm_s = 0;      ///< ṡ
  double a_mm_s2 = 0;     ///< s̈
  double jerk_mm_s3 = 0;  ///< s⃛ (of the smoothed profile; 0 for the raw one)
};

struct SmoothingOptions {
  double window_s = 0.05;  ///< width of the moving average, > 0
};

class SmoothedPathProfile {
 public:
  /// The raw profile starts at rest at s = 0 and is the pieces in order; it should end at rest
  /// (the sum of accel·duration ≈ 0), otherwise it is taken to stop dead at its end.
  SmoothedPathProfile(std::vector<AccelPiece> raw, SmoothingOptions options);

  double raw_duration_s() const { return start_t_.back(); }
  /// raw_duration_s() + window_s.
  double duration_s() const { return start_t_.back() + window_s_; }
  double length_mm() const { return start_s_.back(); }
  double window_s() const { return window_s_; }

  /// The raw profile at t (at rest at 0 before the start, at length_mm() after the end).
  PathState Raw(double t_s) const;
  /// The smoothed profile at t ∈ [0, duration_s()] (clamped outside): the raw profile averaged
  /// over [t − window_s, t].
  PathState At(double t_s) const;
  /// The first time the smoothed profile reaches `s_mm` (clamped to [0, length_mm()]), to
  /// within 1e-9 s.
  double TimeAt(double s_mm) const;

 private:
  // ∫ (s(t) − s_ref) dt over [a, b] of the raw profile, extended beyond both ends.
  double IntegralAbove(double a_s, double b_s, double s_ref_mm) const;
  std::size_t PieceAt(double t_s) const;

  std::vector<AccelPiece> pieces_;
  // Per piece start (and one past the end): time, s, v.
  std::vector<double> start_t_, start_s_, start_v_;
  double window_s_;
};

}  // namespace inkcell::motion
