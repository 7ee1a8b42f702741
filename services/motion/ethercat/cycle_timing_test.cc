// Cycle-period statistics against hand-computed values.
#include "services/motion/ethercat/cycle_timing.h"

#include "gtest/gtest.h"

namespace inkcell::ethercat {
namespace {

// Every field of `t` against the expected values.
void ExpectTiming(const CycleTiming& t, std::int64_t periods, double p50_us, double p99_us,
                  double max_us, std::int64_t late_cycles) {
  EXPECT_EQ(t.periods, periods);
  EXPECT_DOUBLE_EQ(t.p50_us, p50_us);
  EXPECT_DOUBLE_EQ(t.p99_us, p99_us);
  EXPECT_DOUBLE_EQ(t.max_us, max_us);
  EXPECT_EQ(t.late_cycles, late_cycles);
}

TEST(CycleTimingTest, FourPeriods) {
  // Periods 1000, 1000.5, 999.5 and 1600 µs at a 1 ms cycle: deviations 0, 0.5, 0.5, 600 µs.
  // Sorted, p50 is index ⌊0.5 · 3 + 0.5⌋ = 2 → 0.5; p99 is index ⌊0.99 · 3 + 0.5⌋ = 3 → 600.
  // One period is longer than 1.5 cycles.
  const CycleTiming t =
      ComputeCycleTiming({0, 1'000'000, 2'000'500, 3'000'000, 4'600'000}, 1'000'000);
  ExpectTiming(t, 4, 0.5, 600, 600, 1);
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
  ExpectTiming(t, 100, 51, 99, 100, 0);
}

TEST(CycleTimingTest, EarlyWakeUpsCountAsDeviationNotAsLate) {
  // Exactly 1.5 cycles is not late; 0.5 cycles early is a 500 µs deviation.
  // p50 and p99 are index 1 of {500, 500}.
  ExpectTiming(ComputeCycleTiming({0, 1'500'000, 2'000'000}, 1'000'000), 2, 500, 500, 500, 0);
}

TEST(CycleTimingTest, FewerThanTwoWakeUpsAreNoPeriods) {
  for (const std::vector<std::int64_t>& w :
       {std::vector<std::int64_t>{}, std::vector<std::int64_t>{42}}) {
    ExpectTiming(ComputeCycleTiming(w, 1'000'000), 0, 0, 0, 0, 0);
  }
}

}  // namespace
}  // namespace inkcell::ethercat
