// The move to the start pose: exact end points, at rest at both ends (velocity and acceleration
// zero at u = 0 and 1), the shortest duration that keeps the binding axis at the limit fraction
// (velocity-bound and acceleration-bound cases, hand-computed), and the re-timed prepend.
#include "services/motion/ethercat/quintic_move.h"

#include <algorithm>
#include <cmath>

#include "gtest/gtest.h"
#include "services/motion/ethercat/preflight.h"

namespace inkcell::ethercat {
namespace {

motion::AxisLimits Limits(double vel, double acc) {
  motion::AxisLimits l;
  l.pos_min.fill(-10);
  l.pos_max.fill(10);
  l.vel.fill(vel);
  l.acc.fill(acc);
  l.jerk.fill(1e6);
  return l;
}

// Largest |finite-difference velocity| and |acceleration| of axis j over the whole move.
double PeakVelocity(const motion::Trajectory& m, int j) {
  double v = 0;
  for (std::size_t k = 1; k < m.samples.size(); ++k) {
    v = std::max(v, std::abs(m.samples[k].q[j] - m.samples[k - 1].q[j]) / m.cycle_s);
  }
  return v;
}
double PeakAcceleration(const motion::Trajectory& m, int j) {
  double a = 0;
  for (std::size_t k = 2; k < m.samples.size(); ++k) {
    const double d2 = m.samples[k].q[j] - 2 * m.samples[k - 1].q[j] + m.samples[k - 2].q[j];
    a = std::max(a, std::abs(d2) / (m.cycle_s * m.cycle_s));
  }
  return a;
}

TEST(QuinticMoveTest, VelocityBound) {
  // d = 1 rad, vel 1 rad/s, f = 0.25: T = 1.875 · 1 / 0.25 = 7.5 s (the acceleration bound,
  // sqrt(5.7735 / 25) = 0.48 s, is shorter): 7501 samples at 1 ms; peak velocity f · vel.
  const std::array<double, kAxes> from{}, to = {1, 0, 0, 0, 0, 0, 0};
  const motion::Trajectory m = MoveBetween(from, to, Limits(1, 100), ExecutorOptions{});
  ASSERT_EQ(m.samples.size(), 7501u);
  EXPECT_EQ(m.cycle_s, 0.001);
  EXPECT_DOUBLE_EQ(m.samples.back().t, 7.5);
  EXPECT_NEAR(PeakVelocity(m, 0), 0.25, 1e-6);
  EXPECT_LE(PeakVelocity(m, 0), 0.25);
  // Peak acceleration of the quintic 5.7735 d / T² = 0.10264 rad/s².
  EXPECT_NEAR(PeakAcceleration(m, 0), 5.7735 / (7.5 * 7.5), 1e-5);
  // Midway h(1/2) = 1/2.
  EXPECT_NEAR(m.samples[3750].q[0], 0.5, 1e-12);
  for (int j = 1; j < kAxes; ++j) EXPECT_EQ(PeakVelocity(m, j), 0) << j;
}

double PeakJerk(const motion::Trajectory& m, int j) {
  double r = 0;
  for (std::size_t k = 3; k < m.samples.size(); ++k) {
    const auto& q = m.samples;
    const double d3 = q[k].q[j] - 3 * q[k - 1].q[j] + 3 * q[k - 2].q[j] - q[k - 3].q[j];
    r = std::max(r, std::abs(d3) / (m.cycle_s * m.cycle_s * m.cycle_s));
  }
  return r;
}

TEST(QuinticMoveTest, JerkBound) {
  // d = 1 rad, jerk 1 rad/s³, f = 0.25: T = cbrt(60 · 1 / 0.25) = 6.2145 s → 6216 samples (the
  // velocity and acceleration bounds, 0.075 s and 0.48 s, are shorter). Before, the move took
  // 0.48 s and its jerk, 60 / 0.48³ ≈ 540 rad/s³, was 2 000 times the limit's fraction.
  const std::array<double, kAxes> from{}, to = {0, 0, 1, 0, 0, 0, 0};
  motion::AxisLimits limits = Limits(100, 100);
  limits.jerk.fill(1);
  const motion::Trajectory m = MoveBetween(from, to, limits, ExecutorOptions{});
  ASSERT_EQ(m.samples.size(), 6216u);
  EXPECT_LE(PeakJerk(m, 2), 0.25);
  EXPECT_NEAR(PeakJerk(m, 2), 0.25, 1e-3);
}

TEST(QuinticMoveTest, AccelerationBound) {
  // d = 1 rad, acc 1 rad/s², f = 0.25: T = sqrt(5.7735 / 0.25) = 4.8056 s → 4807 samples.
  const std::array<double, kAxes> from{}, to = {0, 0, 0, 0, 0, -1, 0};
  const motion::Trajectory m = MoveBetween(from, to, Limits(100, 1), ExecutorOptions{});
  ASSERT_EQ(m.samples.size(), 4807u);
  EXPECT_LE(PeakAcceleration(m, 5), 0.25);
  EXPECT_NEAR(PeakAcceleration(m, 5), 0.25, 1e-4);
  EXPECT_NEAR(PeakVelocity(m, 5), 1.875 / 4.8056, 1e-3);
}

TEST(QuinticMoveTest, AtRestAtBothEndsAndExactlyAtThePoses) {
  const std::array<double, kAxes> from = {0.1, -0.2, 0.3, 0, 0, 0, 2.0};
  const std::array<double, kAxes> to = {0.4, -0.1, 0.3, 0.2, 0, 0, 1.5};
  const motion::Trajectory m = MoveBetween(from, to, Limits(1, 10), ExecutorOptions{});
  ASSERT_GE(m.samples.size(), 3u);
  EXPECT_EQ(m.samples.front().q, from);
  EXPECT_EQ(m.samples.back().q, to);
  const std::size_t n = m.samples.size();
  for (int j = 0; j < kAxes; ++j) {
    // h(u) ≈ 10u³ near 0 (u = 1/3750 here): the first and last steps' velocity is ~1e-6 of the
    // peak, the first second difference ~1e-3 of the peak acceleration.
    const double v0 = std::abs(m.samples[1].q[j] - m.samples[0].q[j]) / m.cycle_s;
    const double v1 = std::abs(m.samples[n - 1].q[j] - m.samples[n - 2].q[j]) / m.cycle_s;
    const double a0 =
        std::abs(m.samples[2].q[j] - 2 * m.samples[1].q[j] + m.samples[0].q[j]) / 1e-6;
    EXPECT_LE(v0, 1e-5 * PeakVelocity(m, j)) << j;
    EXPECT_LE(v1, 1e-5 * PeakVelocity(m, j)) << j;
    EXPECT_LE(a0, 1e-2 * PeakAcceleration(m, j)) << j;
    EXPECT_LE(PeakVelocity(m, j), 0.25 * 1) << j;
    EXPECT_LE(PeakAcceleration(m, j), 0.25 * 10) << j;
  }
  for (std::size_t k = 0; k < n; ++k) {
    EXPECT_FALSE(m.samples[k].valve);
    EXPECT_DOUBLE_EQ(m.samples[k].t, k * 0.001);
  }
  EXPECT_TRUE(ValidateTrajectory(m, Limits(1, 10), ExecutorOptions{}).ok());
}

TEST(QuinticMoveTest, NoDistanceIsTheShortestMove) {
  ExecutorOptions opt;
  opt.cycle_s = 0.002;
  const std::array<double, kAxes> at = {0.5, 0, 0, 0, 0, 0, 0};
  const motion::Trajectory m = MoveBetween(at, at, Limits(1, 1), opt);
  ASSERT_EQ(m.samples.size(), 26u);  // 50 ms at 2 ms, both ends
  EXPECT_EQ(m.cycle_s, 0.002);
  for (const auto& s : m.samples) EXPECT_EQ(s.q, at);
}

TEST(QuinticMoveTest, PrependMoveRetimesThePath) {
  const std::array<double, kAxes> from{}, to = {0.01, 0, 0, 0, 0, 0, 0};
  const motion::Trajectory move = MoveBetween(from, to, Limits(1, 10), ExecutorOptions{});
  motion::Trajectory path;
  for (int k = 0; k < 5; ++k) {
    motion::TrajectorySample s;
    s.t = 100 + k * 0.001;  // whatever its own times, it is re-timed
    s.q = to;
    s.q[0] += 0.0001 * k;
    s.valve = k >= 2;
    path.samples.push_back(s);
  }
  const motion::Trajectory run = PrependMove(move, path, 0.001);
  ASSERT_EQ(run.samples.size(), move.samples.size() + 5);
  for (std::size_t k = 0; k < run.samples.size(); ++k) {
    EXPECT_DOUBLE_EQ(run.samples[k].t, k * 0.001) << k;
  }
  const std::size_t m = move.samples.size();
  EXPECT_EQ(run.samples[m - 1].q, to);  // the move's end and the path's start, both kept
  for (int k = 0; k < 5; ++k) {
    EXPECT_EQ(run.samples[m + k].q, path.samples[k].q);
    EXPECT_EQ(run.samples[m + k].valve, k >= 2);
  }
}

}  // namespace
}  // namespace inkcell::ethercat
