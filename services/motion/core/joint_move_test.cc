// The jerk-limited joint move against the limits it must keep, by finite differences of its 1 ms
// samples (not its own profile's numbers): velocity, acceleration and jerk within the fraction of
// every axis's limits and the binding one reached (time-optimal, not merely safe), the
// hand-computed double-S durations in each of its regimes, one straight line in joint space with
// every axis starting and stopping together, exact end poses at rest, and never slower than the
// quintic.
#include "services/motion/core/joint_move.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "gtest/gtest.h"

namespace inkcell::motion {
namespace {

AxisLimits CellLikeLimits() {  // the default cell's: joints 3.14 / 15 / 500, table 6.28 / 20 / 500
  AxisLimits l;
  l.pos_min.fill(-100);
  l.pos_max.fill(100);
  l.vel.fill(3.14);
  l.acc.fill(15.0);
  l.jerk.fill(500.0);
  l.vel[kTurntableAxis] = 6.28;
  l.acc[kTurntableAxis] = 20.0;
  return l;
}

// Per axis the largest |first, second, third difference| of the samples over one cycle each.
struct MovePeaks {
  std::array<double, kAxes> vel{}, acc{}, jerk{};
};
MovePeaks PeaksOf(const Trajectory& m) {
  MovePeaks p;
  const auto& s = m.samples;
  const double dt = m.cycle_s;
  for (std::size_t k = 1; k < s.size(); ++k) {
    for (int j = 0; j < kAxes; ++j) {
      p.vel[j] = std::max(p.vel[j], std::abs(s[k].q[j] - s[k - 1].q[j]) / dt);
      if (k >= 2) {
        const double d2 = s[k].q[j] - 2 * s[k - 1].q[j] + s[k - 2].q[j];
        p.acc[j] = std::max(p.acc[j], std::abs(d2) / (dt * dt));
      }
      if (k >= 3) {
        const double d3 = s[k].q[j] - 3 * s[k - 1].q[j] + 3 * s[k - 2].q[j] - s[k - 3].q[j];
        p.jerk[j] = std::max(p.jerk[j], std::abs(d3) / (dt * dt * dt));
      }
    }
  }
  return p;
}

// The samples extended by `rest` copies of the end pose at each end: the move's finite
// differences across its start and end (it leaves and reaches rest within the limits too).
Trajectory AtRestAround(const Trajectory& m, int rest = 3) {
  Trajectory out;
  out.cycle_s = m.cycle_s;
  for (int i = 0; i < rest; ++i) out.samples.push_back(m.samples.front());
  out.samples.insert(out.samples.end(), m.samples.begin(), m.samples.end());
  for (int i = 0; i < rest; ++i) out.samples.push_back(m.samples.back());
  return out;
}

TEST(JerkLimitedJointMove, HandComputedDurationsInEachRegime) {
  const AxisLimits l = CellLikeLimits();
  const std::array<double, kAxes> from{};
  struct Case {
    double d_rad, vel;
    std::size_t samples;  // ceil(T / 1 ms) + 1
  };
  // V = 0.9·vel/d, A = 0.9·15/d, J = 0.9·500/d (u over [0, 1]); T = v/a + a/J + 1/v:
  //  1 rad: both reached, T = 0.20933 + 0.03 + 0.35386 = 0.59319 s;
  //  0.2 rad: A reached, V not: v = 1.4531 rad/s, T = 0.27527 s;
  //  0.001 rad: a triangle of acceleration, a = ∛(J²/2): T = 4·∛(d / (2·450)) = 0.04143 s;
  //  1 rad at vel 0.3: V·J < A², a = √(V·J) = 11.02 rad/s², T = 3.75269 s.
  for (const Case& c :
       {Case{1.0, 3.14, 595}, Case{0.2, 3.14, 277}, Case{0.001, 3.14, 43}, Case{1.0, 0.3, 3754}}) {
    AxisLimits lc = l;
    lc.vel.fill(c.vel);
    std::array<double, kAxes> to{};
    to[1] = -c.d_rad;
    const Trajectory m = JerkLimitedJointMove(from, to, lc, 0.9, 0.001);
    EXPECT_EQ(m.samples.size(), c.samples) << c.d_rad << " rad at " << c.vel << " rad/s";
  }
}

TEST(JerkLimitedJointMove, RandomMovesKeepEveryLimitAndReachTheBindingOne) {
  const AxisLimits l = CellLikeLimits();
  std::mt19937 rng(15);
  std::uniform_real_distribution<double> pose(-3.0, 3.0);
  for (int trial = 0; trial < 40; ++trial) {
    std::array<double, kAxes> from, to;
    for (int j = 0; j < kAxes; ++j) {
      from[j] = pose(rng);
      // Some moves short (jerk- and acceleration-bound), some long (velocity-bound).
      to[j] = from[j] + pose(rng) * (trial % 3 == 0 ? 0.01 : trial % 3 == 1 ? 0.15 : 1.0);
    }
    const double f = trial % 2 == 0 ? 0.9 : 0.5;
    const Trajectory m = JerkLimitedJointMove(from, to, l, f, 0.001);
    ASSERT_GE(m.samples.size(), 2u);
    EXPECT_EQ(m.samples.front().q, from);
    EXPECT_EQ(m.samples.back().q, to);
    const MovePeaks p = PeaksOf(AtRestAround(m));
    double binding = 0;  // the largest share of a limit fraction any axis uses
    for (int j = 0; j < kAxes; ++j) {
      EXPECT_LE(p.vel[j], f * l.vel[j] * (1 + 1e-9)) << "trial " << trial << " q" << j + 1;
      EXPECT_LE(p.acc[j], f * l.acc[j] * (1 + 1e-6)) << "trial " << trial << " q" << j + 1;
      EXPECT_LE(p.jerk[j], f * l.jerk[j] * (1 + 1e-4)) << "trial " << trial << " q" << j + 1;
      binding = std::max({binding, p.vel[j] / (f * l.vel[j]), p.acc[j] / (f * l.acc[j]),
                          p.jerk[j] / (f * l.jerk[j])});
    }
    // The axis with the most to do uses its whole jerk fraction on the ramps (constant jerk for
    // a window of at least a few cycles at these limits), so the move is as short as the limits
    // allow, not just within them.
    EXPECT_GT(binding, 0.99) << "trial " << trial;
    for (std::size_t k = 0; k < m.samples.size(); ++k) {
      EXPECT_DOUBLE_EQ(m.samples[k].t, k * 0.001);
      EXPECT_FALSE(m.samples[k].valve);
    }
  }
}

TEST(JerkLimitedJointMove, OneStraightLineAllAxesTogether) {
  const std::array<double, kAxes> from = {0.2, -2.0, -1.2, 1.6, -1.57, 0.0, 0.0};
  const std::array<double, kAxes> to = {0.9, -1.4, -1.9, 1.0, -1.2, 0.3, -2.5};
  const Trajectory m = JerkLimitedJointMove(from, to, CellLikeLimits(), 0.9, 0.001);
  ASSERT_GT(m.samples.size(), 100u);
  for (const TrajectorySample& s : m.samples) {
    const double u = (s.q[0] - from[0]) / (to[0] - from[0]);
    EXPECT_GE(u, 0.0);
    EXPECT_LE(u, 1.0);
    for (int j = 1; j < kAxes; ++j) {
      EXPECT_NEAR(s.q[j], from[j] + u * (to[j] - from[j]), 1e-12) << "t " << s.t << " q" << j + 1;
    }
  }
  // Never backwards along the line.
  for (std::size_t k = 1; k < m.samples.size(); ++k) {
    EXPECT_GE(m.samples[k].q[0], m.samples[k - 1].q[0] - 1e-15) << k;
  }
  // It moves from the first cycle (no dwell at the start).
  EXPECT_NE(m.samples[1].q[0], from[0]);
}

TEST(JerkLimitedJointMove, TheTurntableBindsWhenItsShareIsTheLargest) {
  // q1 0.5 rad at 3.14 rad/s, the table 3 rad at 6.28 rad/s: the table's 3 / 6.28 s per unit
  // speed is the larger, so it runs at its 0.9 of 6.28 rad/s and q1 at 0.5 / 3 of that.
  const std::array<double, kAxes> from{}, to = {0.5, 0, 0, 0, 0, 0, 3.0};
  const AxisLimits l = CellLikeLimits();
  const MovePeaks p = PeaksOf(JerkLimitedJointMove(from, to, l, 0.9, 0.001));
  EXPECT_NEAR(p.vel[kTurntableAxis], 0.9 * 6.28, 1e-6);
  EXPECT_NEAR(p.vel[0], 0.9 * 6.28 * 0.5 / 3.0, 1e-6);
  EXPECT_LE(p.acc[kTurntableAxis], 0.9 * 20 * (1 + 1e-6));
}

TEST(JerkLimitedJointMove, NeverSlowerThanTheQuinticAndMuchFasterOnLongMoves) {
  const AxisLimits l = CellLikeLimits();
  for (double d : {0.0005, 0.01, 0.1, 0.5, 1.0, 1.7, 3.0}) {
    const std::array<double, kAxes> from{}, to = {0, 0, d, 0, 0, 0, 0};
    const std::size_t s = JerkLimitedJointMove(from, to, l, 0.9, 0.001).samples.size();
    const std::size_t q = QuinticJointMove(from, to, l, 0.9, 0.001).samples.size();
    EXPECT_LE(s, q) << d;
    // 1.7 rad (the joint file comment's example): 0.841 s against the quintic's 1.128 s.
    if (d == 1.7) {
      EXPECT_EQ(s, 842u);
      EXPECT_EQ(q, 1129u);
    }
  }
}

TEST(JerkLimitedJointMove, NoDistanceIsThePoseTwice) {
  const std::array<double, kAxes> at = {0.5, 0, 0, 0, 0, 0, 1.0};
  const Trajectory m = JerkLimitedJointMove(at, at, CellLikeLimits(), 0.9, 0.002);
  ASSERT_EQ(m.samples.size(), 2u);
  EXPECT_EQ(m.cycle_s, 0.002);
  EXPECT_EQ(m.samples[0].q, at);
  EXPECT_EQ(m.samples[1].q, at);
  EXPECT_DOUBLE_EQ(m.samples[1].t, 0.002);
}

}  // namespace
}  // namespace inkcell::motion
