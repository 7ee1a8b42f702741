// The move to the start pose, the jerk-limited double S: exact end points, at rest at both ends,
// the shortest duration that keeps the binding axis at the limit fraction (velocity-, acceleration-
// and jerk-bound cases, hand-computed), every axis within the fraction of its velocity,
// acceleration and jerk limits by finite differences of the 1 ms samples, and the re-timed
// prepend.
#include "services/motion/ethercat/start_move.h"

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

double PeakJerk(const motion::Trajectory& m, int j) {
  double r = 0;
  for (std::size_t k = 3; k < m.samples.size(); ++k) {
    const auto& q = m.samples;
    const double d3 = q[k].q[j] - 3 * q[k - 1].q[j] + 3 * q[k - 2].q[j] - q[k - 3].q[j];
    r = std::max(r, std::abs(d3) / (m.cycle_s * m.cycle_s * m.cycle_s));
  }
  return r;
}

// The double S over one radian (joint_move.h): duration v/a + a/j + 1/v with v, a the peak
// velocity and acceleration along the line, j the jerk limit's fraction.
TEST(StartMoveTest, VelocityBound) {
  // d = 1 rad, vel 1 rad/s, acc 100, jerk 1e6, f = 0.25: v = 0.25, a = 25, j = 2.5e5 (both v and a
  // reached): T = 0.01 + 1e-4 + 4 = 4.0101 s → 4012 samples at 1 ms (the quintic took 7.5 s).
  const std::array<double, kAxes> from{}, to = {1, 0, 0, 0, 0, 0, 0};
  const motion::Trajectory m = MoveBetween(from, to, Limits(1, 100), ExecutorOptions{});
  ASSERT_EQ(m.samples.size(), 4012u);
  EXPECT_EQ(m.cycle_s, 0.001);
  EXPECT_DOUBLE_EQ(m.samples.back().t, 4.011);
  EXPECT_LE(PeakVelocity(m, 0), 0.25 * (1 + 1e-9));
  EXPECT_NEAR(PeakVelocity(m, 0), 0.25, 1e-6);
  EXPECT_LE(PeakAcceleration(m, 0), 25 * (1 + 1e-6));
  // Symmetric: halfway in time, halfway along.
  EXPECT_NEAR(m.samples[2005].q[0], 0.5, 1e-3);
  for (int j = 1; j < kAxes; ++j) EXPECT_EQ(PeakVelocity(m, j), 0) << j;
}

TEST(StartMoveTest, JerkBound) {
  // d = 1 rad, jerk 1 rad/s³, f = 0.25 (vel and acc 100): a triangle of acceleration,
  // a = ∛(j²/2) = 0.31498, v = a²/j = 0.39685, T = 2·v/a + 1/v = ∛(32/j) = 5.03968 s → 5041
  // samples (the quintic took ∛(60/j) = 6.2145 s).
  const std::array<double, kAxes> from{}, to = {0, 0, 1, 0, 0, 0, 0};
  motion::AxisLimits limits = Limits(100, 100);
  limits.jerk.fill(1);
  const motion::Trajectory m = MoveBetween(from, to, limits, ExecutorOptions{});
  ASSERT_EQ(m.samples.size(), 5041u);
  EXPECT_LE(PeakJerk(m, 2), 0.25 * (1 + 1e-4));
  EXPECT_NEAR(PeakJerk(m, 2), 0.25, 1e-3);
  EXPECT_NEAR(PeakAcceleration(m, 2), std::cbrt(0.5 * 0.25 * 0.25), 1e-3);
  EXPECT_NEAR(PeakVelocity(m, 2), std::cbrt(0.25 / 4), 1e-4);
}

TEST(StartMoveTest, AccelerationBound) {
  // d = 1 rad, acc 1 rad/s², f = 0.25 (vel 100, jerk 1e6): bang-bang at a = 0.25, v = 0.5,
  // T = 4 s + a/j (1e-6) → 4002 samples (the quintic took 4.8056 s).
  const std::array<double, kAxes> from{}, to = {0, 0, 0, 0, 0, -1, 0};
  const motion::Trajectory m = MoveBetween(from, to, Limits(100, 1), ExecutorOptions{});
  ASSERT_EQ(m.samples.size(), 4002u);
  EXPECT_LE(PeakAcceleration(m, 5), 0.25 * (1 + 1e-6));
  EXPECT_NEAR(PeakAcceleration(m, 5), 0.25, 1e-4);
  EXPECT_NEAR(PeakVelocity(m, 5), 0.5, 1e-3);
}

// The default cell's limits, a move of all seven axes: by finite differences of the samples no
// axis exceeds the fraction of its velocity, acceleration or jerk limit (jerk the third
// difference over one cycle), and the binding axis reaches one of them.
TEST(StartMoveTest, EveryAxisWithinTheFractionOfItsLimitsByFiniteDifferences) {
  const motion::Cell cell = motion::DefaultCell();
  const std::array<double, kAxes> from = {0.05, -0.05, 0.02, 0, 0, 0, 0.1};
  const std::array<double, kAxes>& to = cell.park;
  ExecutorOptions opt;
  const motion::Trajectory m = MoveBetween(from, to, cell.limits, opt);
  ASSERT_GE(m.samples.size(), 3u);
  EXPECT_EQ(m.samples.front().q, from);
  EXPECT_EQ(m.samples.back().q, to);
  const double f = opt.move_limit_fraction;
  double binding = 0;
  for (int j = 0; j < kAxes; ++j) {
    const double v = PeakVelocity(m, j) / (f * cell.limits.vel[j]);
    const double a = PeakAcceleration(m, j) / (f * cell.limits.acc[j]);
    const double r = PeakJerk(m, j) / (f * cell.limits.jerk[j]);
    EXPECT_LE(v, 1 + 1e-6) << "q" << j + 1;
    EXPECT_LE(a, 1 + 1e-6) << "q" << j + 1;
    EXPECT_LE(r, 1 + 1e-4) << "q" << j + 1;
    binding = std::max({binding, v, a, r});
  }
  EXPECT_GT(binding, 0.95);
  EXPECT_TRUE(ValidateTrajectory(m, cell.limits, opt).ok());
}

TEST(StartMoveTest, AtRestAtBothEndsAndExactlyAtThePoses) {
  const std::array<double, kAxes> from = {0.1, -0.2, 0.3, 0, 0, 0, 2.0};
  const std::array<double, kAxes> to = {0.4, -0.1, 0.3, 0.2, 0, 0, 1.5};
  motion::AxisLimits limits = Limits(1, 10);
  limits.jerk.fill(50);
  const motion::Trajectory m = MoveBetween(from, to, limits, ExecutorOptions{});
  ASSERT_GE(m.samples.size(), 3u);
  EXPECT_EQ(m.samples.front().q, from);
  EXPECT_EQ(m.samples.back().q, to);
  const std::size_t n = m.samples.size();
  for (int j = 0; j < kAxes; ++j) {
    if (from[j] == to[j]) {
      EXPECT_EQ(PeakVelocity(m, j), 0) << j;
      continue;
    }
    // The double S starts and ends with a jerk phase, u ≈ j·t³/6: the first and last steps'
    // velocity is a small part of the peak, and so is the first second difference of the
    // peak acceleration.
    const double v0 = std::abs(m.samples[1].q[j] - m.samples[0].q[j]) / m.cycle_s;
    const double v1 = std::abs(m.samples[n - 1].q[j] - m.samples[n - 2].q[j]) / m.cycle_s;
    const double a0 =
        std::abs(m.samples[2].q[j] - 2 * m.samples[1].q[j] + m.samples[0].q[j]) / 1e-6;
    EXPECT_LE(v0, 1e-3 * PeakVelocity(m, j)) << j;
    EXPECT_LE(v1, 1e-3 * PeakVelocity(m, j)) << j;
    EXPECT_LE(a0, 2e-2 * PeakAcceleration(m, j)) << j;
    EXPECT_LE(PeakVelocity(m, j), 0.25 * 1 * (1 + 1e-9)) << j;
    EXPECT_LE(PeakAcceleration(m, j), 0.25 * 10 * (1 + 1e-6)) << j;
    EXPECT_LE(PeakJerk(m, j), 0.25 * 50 * (1 + 1e-4)) << j;
  }
  for (std::size_t k = 0; k < n; ++k) {
    EXPECT_FALSE(m.samples[k].valve);
    EXPECT_DOUBLE_EQ(m.samples[k].t, k * 0.001);
  }
  EXPECT_TRUE(ValidateTrajectory(m, limits, ExecutorOptions{}).ok());
}

TEST(StartMoveTest, NoDistanceIsTwoSamplesAtThePose) {
  ExecutorOptions opt;
  opt.cycle_s = 0.002;
  const std::array<double, kAxes> at = {0.5, 0, 0, 0, 0, 0, 0};
  const motion::Trajectory m = MoveBetween(at, at, Limits(1, 1), opt);
  ASSERT_EQ(m.samples.size(), 2u);
  EXPECT_EQ(m.cycle_s, 0.002);
  EXPECT_DOUBLE_EQ(m.samples[1].t, 0.002);
  for (const auto& s : m.samples) EXPECT_EQ(s.q, at);
}

TEST(StartMoveTest, PrependMoveRetimesThePath) {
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
