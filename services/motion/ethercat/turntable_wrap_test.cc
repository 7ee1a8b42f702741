// The turntable re-wrap: the nearest whole turn, only q7 shifted and by exactly k · 2π, nothing
// when that is zero turns or leaves the limits.
#include "services/motion/ethercat/turntable_wrap.h"

#include <numbers>

#include "gtest/gtest.h"
#include "services/motion/core/cell.h"

namespace inkcell::ethercat {
namespace {

constexpr double kTurn = 2 * std::numbers::pi;

// 20 samples at 1 ms, q7 from `table` at 0.5 rad/s, q1 at 0.2 rad/s, the valve on from sample 5.
motion::Trajectory TableTrajectory(double table) {
  motion::Trajectory t;
  for (int k = 0; k < 20; ++k) {
    motion::TrajectorySample s;
    s.t = k * 0.001;
    s.q[0] = 0.2 * s.t;
    s.q[6] = table + 0.5 * s.t;
    s.valve = k >= 5;
    t.samples.push_back(s);
  }
  return t;
}

TEST(TurntableWrapTest, NearestTurn) {
  const motion::Trajectory t = TableTrajectory(0.1);
  EXPECT_EQ(NearestTableTurns(t, 0.1), 0);
  EXPECT_EQ(NearestTableTurns(t, 0.1 + 2 * kTurn + 0.2), 2);
  EXPECT_EQ(NearestTableTurns(t, 0.1 + 0.51 * kTurn), 1);  // just past half a turn
  EXPECT_EQ(NearestTableTurns(t, 0.1 + 0.49 * kTurn), 0);
  EXPECT_EQ(NearestTableTurns(t, 0.1 - 3.4 * kTurn), -3);
}

TEST(TurntableWrapTest, ShiftsOnlyTheTableByWholeTurns) {
  const motion::Cell cell = motion::DefaultCell();
  const motion::Trajectory t = TableTrajectory(0.1);
  const std::optional<motion::Trajectory> w =
      WrapTurntable(t, 0.1 - 3 * kTurn + 0.05, cell.limits, ExecutorOptions{});
  ASSERT_TRUE(w.has_value());
  ASSERT_EQ(w->samples.size(), t.samples.size());
  EXPECT_EQ(w->cycle_s, t.cycle_s);
  for (std::size_t k = 0; k < t.samples.size(); ++k) {
    EXPECT_EQ(w->samples[k].t, t.samples[k].t);
    EXPECT_EQ(w->samples[k].valve, t.samples[k].valve);
    EXPECT_DOUBLE_EQ(w->samples[k].q[6], t.samples[k].q[6] - 3 * kTurn) << k;
    for (int j = 0; j < 6; ++j) EXPECT_EQ(w->samples[k].q[j], t.samples[k].q[j]) << k;
  }
}

TEST(TurntableWrapTest, NothingWhenNearOrBeyondTheLimits) {
  motion::Cell cell = motion::DefaultCell();
  const motion::Trajectory t = TableTrajectory(0.1);
  EXPECT_FALSE(WrapTurntable(t, 0.3, cell.limits, ExecutorOptions{}).has_value());
  // Two turns on would put q7 beyond a 10 rad limit: run as it is.
  cell.limits.pos_max[6] = 10;
  EXPECT_FALSE(WrapTurntable(t, 0.1 + 2 * kTurn, cell.limits, ExecutorOptions{}).has_value());
  EXPECT_TRUE(WrapTurntable(t, 0.1 + kTurn, cell.limits, ExecutorOptions{}).has_value());
}

}  // namespace
}  // namespace inkcell::ethercat
