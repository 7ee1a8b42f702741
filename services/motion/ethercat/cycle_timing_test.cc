// Cycle-period statistics against hand-computed values.
#include "services/motion/ethercat/cycle_timing.h"

#include "gtest/gtest.h"

namespace inkcell::ethercat {
namespace {

TEST(CycleTimingTest, FourPeriods) {
  // Periods 1000, 1000.5, 999.5 and 1600 µs at a 1 ms cycle: deviations 0, 0.5, 0.5, 600 µs.
  // Sorted, p50 is index ⌊0.5 · 3 + 0.5⌋ = 2 → 0.5; p99 is index ⌊0.99 · 3 + 0.5⌋ = 3 → 600.
  // One period is longer than 1.5 cycles.
  const CycleTiming t =
      ComputeCycleTiming({0, 1'000'000, 2'000'500, 3'000'000, 4'600'000}, 1'000'000);
  EXPECT_EQ(t.periods, 4);
  EXPECT_DOUBLE_EQ(t.p50_us, 0.5);
  EXPECT_DOUBLE_EQ(t.p99_us, 600);
  EXPECT_DOUBLE_EQ(t.max_us, 600);
  EXPECT_EQ(t.late_cycles, 1);
}

TEST(CycleTimingTest, HundredPeriods) {
  // Period k is the cycle + k µs (k = 1..100), in a shuffled order: deviations 1..100 µs;
  // sorted index ⌊q · 99 + 0.5⌋: p50 = index 50 → 51 µs, p99 = index 98 → 99 µs (not the
  // maximum, 100 µs); none late (< 500 µs).
  std::vector<std::int64_t> wake = {0};
  for (int i = 0; i < 100; ++i) {
    const int k = 1 + (i * 37) % 100;
    wake.push_back(wake.back() + 1'000'000 + k * 1000);
  }
  const CycleTiming t = ComputeCycleTiming(wake, 1'000'000);
  EXPECT_EQ(t.periods, 100);
  EXPECT_DOUBLE_EQ(t.p50_us, 51);
  EXPECT_DOUBLE_EQ(t.p99_us, 99);
  EXPECT_DOUBLE_EQ(t.max_us, 100);
  EXPECT_EQ(t.late_cycles, 0);
}

TEST(CycleTimingTest, EarlyWakeUpsCountAsDeviationNotAsLate) {
  // Exactly 1.5 cycles is not late; 0.5 cycles early is a 500 µs deviation.
  const CycleTiming t = ComputeCycleTiming({0, 1'500'000, 2'000'000}, 1'000'000);
  EXPECT_EQ(t.late_cycles, 0);
  EXPECT_DOUBLE_EQ(t.max_us, 500);
  EXPECT_DOUBLE_EQ(t.p50_us, 500);  // index round(0.5) = 1 of {500, 500}
}

TEST(CycleTimingTest, FewerThanTwoWakeUpsAreNoPeriods) {
  for (const std::vector<std::int64_t>& w :
       {std::vector<std::int64_t>{}, std::vector<std::int64_t>{42}}) {
    const CycleTiming t = ComputeCycleTiming(w, 1'000'000);
    EXPECT_EQ(t.periods, 0);
    EXPECT_EQ(t.p50_us, 0);
    EXPECT_EQ(t.max_us, 0);
    EXPECT_EQ(t.late_cycles, 0);
  }
}

}  // namespace
}  // namespace inkcell::ethercat
