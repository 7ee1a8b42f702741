// The smoothed path profile against what a moving average must give: the length kept, the
// duration one window longer, a cruise speed kept exactly, rest at both ends and at an inner
// dwell, acceleration within the raw range and jerk within Δa / window — checked by finite
// differences of the positions, not by trusting the profile's own derivatives.
#include "services/motion/core/jerk_profile.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "gtest/gtest.h"

namespace inkcell::motion {
namespace {

// Trapezoid 0 → 100 mm/s at 1000 mm/s², 1 s cruise, back to 0; then a dwell; then a triangle.
std::vector<AccelPiece> TwoMoves(double dwell_s) {
  return {{0.1, 1000}, {1.0, 0}, {0.1, -1000}, {dwell_s, 0}, {0.05, 2000}, {0.05, -2000}};
}

TEST(SmoothedPathProfile, KeepsLengthAddsOneWindowAndStartsAndEndsAtRest) {
  const SmoothedPathProfile p(TwoMoves(0.04), {.window_s = 0.04});
  // 5 + 100 + 5 mm, then 2.5 + 2.5 mm.
  EXPECT_NEAR(p.length_mm(), 115.0, 1e-9);
  EXPECT_NEAR(p.raw_duration_s(), 1.34, 1e-12);
  EXPECT_NEAR(p.duration_s(), 1.38, 1e-12);
  for (double t : {0.0, p.duration_s()}) {
    const PathState st = p.At(t);
    EXPECT_NEAR(st.v_mm_s, 0, 1e-9) << t;
    EXPECT_NEAR(st.a_mm_s2, 0, 1e-9) << t;
  }
  EXPECT_NEAR(p.At(0).s_mm, 0, 1e-12);
  EXPECT_NEAR(p.At(p.duration_s()).s_mm, 115.0, 1e-9);
}

TEST(SmoothedPathProfile, CruiseSpeedIsKeptExactlyAwayFromTheRamps) {
  const SmoothedPathProfile p(TwoMoves(0.04), {.window_s = 0.04});
  // The raw cruise is [0.1, 1.1] s; the smoothed one [0.14, 1.1] s.
  for (double t = 0.14; t <= 1.1; t += 0.01) {
    EXPECT_NEAR(p.At(t).v_mm_s, 100.0, 1e-9) << t;
    EXPECT_NEAR(p.At(t).a_mm_s2, 0.0, 1e-6) << t;
  }
  // Inside the ramp it is below the cruise: the average of a rising speed lags it.
  EXPECT_LT(p.At(0.12).v_mm_s, 100.0 - 1.0);
}

TEST(SmoothedPathProfile, AnInnerDwellOfOneWindowIsAStopAtRest) {
  const double w = 0.04;
  const SmoothedPathProfile p(TwoMoves(w), {.window_s = w});
  // The dwell is raw [1.2, 1.24] s: the smoothed window lies inside it exactly at t = 1.24 s.
  const PathState st = p.At(1.24);
  EXPECT_NEAR(st.s_mm, 110.0, 1e-9);
  EXPECT_NEAR(st.v_mm_s, 0.0, 1e-9);
  EXPECT_NEAR(st.a_mm_s2, 0.0, 1e-6);
  // Never backwards, anywhere.
  double last = 0;
  for (double t = 0; t <= p.duration_s(); t += 1e-4) {
    const double s = p.At(t).s_mm;
    EXPECT_GE(s, last - 1e-12) << t;
    last = s;
  }
}

TEST(SmoothedPathProfile, FiniteDifferencesStayWithinTheAccelerationAndJerkBounds) {
  const double w = 0.04, dt = 1e-3;
  const SmoothedPathProfile p(TwoMoves(w), {.window_s = w});
  std::vector<double> s;
  for (double t = 0; t <= p.duration_s() + 1e-12; t += dt) s.push_back(p.At(t).s_mm);
  double a_max = 0, j_max = 0;
  for (std::size_t k = 1; k + 2 < s.size(); ++k) {
    a_max = std::max(a_max, std::abs(s[k + 1] - 2 * s[k] + s[k - 1]) / (dt * dt));
    j_max =
        std::max(j_max, std::abs(s[k + 2] - 3 * s[k + 1] + 3 * s[k] - s[k - 1]) / (dt * dt * dt));
  }
  // Raw s̈ ∈ [−2000, 2000]: the average stays inside; jerk ≤ 4000 / 0.04 = 1e5 (the triangle's
  // reversal), the trapezoid's ramps 1000 / 0.04.
  EXPECT_LE(a_max, 2000.0 * (1 + 1e-6));
  EXPECT_LE(j_max, 1e5 * (1 + 1e-6));
  EXPECT_GT(j_max, 0.5e5);  // the bound is reached, not merely respected by a slow profile
  // The raw profile itself steps its acceleration: over one cycle that is a jerk of 1000 / dt.
  std::vector<double> r;
  for (double t = 0; t <= p.raw_duration_s(); t += dt) r.push_back(p.Raw(t).s_mm);
  double rj = 0;
  for (std::size_t k = 1; k + 2 < r.size(); ++k) {
    rj = std::max(rj, std::abs(r[k + 2] - 3 * r[k + 1] + 3 * r[k] - r[k - 1]) / (dt * dt * dt));
  }
  EXPECT_GT(rj, 5e5);
}

TEST(SmoothedPathProfile, DerivativesAgreeWithTheirFiniteDifferences) {
  const SmoothedPathProfile p(TwoMoves(0.03), {.window_s = 0.05});
  const double h = 1e-6;
  for (double t = 0.01; t < p.duration_s() - 0.01; t += 0.0137) {
    const PathState a = p.At(t - h), b = p.At(t + h), c = p.At(t);
    EXPECT_NEAR((b.s_mm - a.s_mm) / (2 * h), c.v_mm_s, 1e-3) << t;
    EXPECT_NEAR((b.v_mm_s - a.v_mm_s) / (2 * h), c.a_mm_s2, 0.2) << t;
  }
}

TEST(SmoothedPathProfile, TimeAtInvertsThePosition) {
  const SmoothedPathProfile p(TwoMoves(0.04), {.window_s = 0.04});
  for (double s : {0.5, 5.0, 57.0, 109.9, 112.5, 114.99}) {
    const double t = p.TimeAt(s);
    EXPECT_NEAR(p.At(t).s_mm, s, 1e-6) << s;
  }
  EXPECT_EQ(p.TimeAt(-1), 0);
}

TEST(SmoothedPathProfile, EmptyProfileIsAtRestAtZero) {
  const SmoothedPathProfile p({}, {.window_s = 0.02});
  EXPECT_EQ(p.length_mm(), 0);
  EXPECT_EQ(p.At(0.01).s_mm, 0);
  EXPECT_NEAR(p.duration_s(), 0.02, 1e-15);
}

}  // namespace
}  // namespace inkcell::motion
