// The executor's options, its bus configuration and the count conversion: the defaults validate,
// a bad field is named with its value; the drives' settings in counts, hand-computed.
#include "services/motion/ethercat/executor_options.h"

#include <string>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "services/motion/core/cell.h"
#include "services/motion/ethercat/counts.h"
#include "services/motion/ethercat/executor_bus_config.h"

namespace inkcell::ethercat {
namespace {

using ::testing::HasSubstr;

TEST(ExecutorOptionsTest, DefaultsValidate) { EXPECT_TRUE(ExecutorOptions{}.Validate().ok()); }

TEST(ExecutorOptionsTest, ABadFieldIsNamedWithItsValue) {
  struct Case {
    void (*set)(ExecutorOptions&);
    std::string want;
  };
  const Case cases[] = {
      {[](ExecutorOptions& o) { o.cycle_s = 0.2; }, "executor.cycle_s: 0.2 is outside"},
      {[](ExecutorOptions& o) { o.start_tolerance_rad = 0; }, "executor.start_tolerance_rad: 0"},
      {[](ExecutorOptions& o) { o.counts_per_rad[3] = -1; },
       "executor.counts_per_rad[3]: -1 must be positive"},
      {[](ExecutorOptions& o) { o.following_error_window_rad = 1e-9; },
       "executor.following_error_window_rad: 1e-09 gives"},
      {[](ExecutorOptions& o) { o.following_error_timeout_ms = 0; },
       "executor.following_error_timeout_ms: 0"},
      {[](ExecutorOptions& o) { o.quick_stop_budget_cycles = 1001; },
       "executor.quick_stop_budget_cycles: 1001"},
      {[](ExecutorOptions& o) { o.wkc_error_tolerance = -1; }, "executor.wkc_error_tolerance"},
      {[](ExecutorOptions& o) { o.overrun_stop_cycles = 0.5; },
       "executor.overrun_stop_cycles: 0.5 must exceed late_threshold_cycles"},
      {[](ExecutorOptions& o) { o.reply_timeout_cycles = 60; },
       "executor.reply_timeout_cycles: 60 is outside (0, overrun_stop_cycles = 50)"},
      {[](ExecutorOptions& o) { o.enable_timeout_cycles = 0; }, "executor.enable_timeout_cycles"},
      {[](ExecutorOptions& o) { o.settle_max_cycles = -1; }, "executor.settle_max_cycles"},
      {[](ExecutorOptions& o) { o.settle_tolerance_rad = 0; }, "executor.settle_tolerance_rad"},
      {[](ExecutorOptions& o) { o.stationary_counts = -1; }, "executor.stationary_counts"},
      {[](ExecutorOptions& o) { o.disable_cycles = 0; }, "executor.disable_cycles"},
      {[](ExecutorOptions& o) { o.move_limit_fraction = 1.5; },
       "executor.move_limit_fraction: 1.5"},
      {[](ExecutorOptions& o) { o.io_slaves = 0; }, "executor.io_slaves: 0"},
      {[](ExecutorOptions& o) { o.rt_priority = 100; }, "executor.rt_priority: 100"},
  };
  for (const Case& c : cases) {
    ExecutorOptions o;
    c.set(o);
    const absl::Status s = o.Validate();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << c.want;
    EXPECT_THAT(s.message(), HasSubstr(c.want));
  }
}

TEST(CountsTest, RoundsAndClampsToTheDrivesRange) {
  EXPECT_EQ(ToCounts(0.5, kDefaultCountsPerRad), 83443);  // 0.5 · 2^20 / 2π = 83443.03
  EXPECT_EQ(ToCounts(-0.5, kDefaultCountsPerRad), -83443);
  EXPECT_EQ(ToCounts(2.5, 1.0), 3);  // half away from zero
  EXPECT_EQ(ToCounts(1e6, kDefaultCountsPerRad), 2147483647);
  EXPECT_EQ(ToCounts(-1e6, kDefaultCountsPerRad), -2147483647);
}

TEST(ExecutorBusConfigTest, TheDrivesSettingsInCounts) {
  motion::Cell cell = motion::DefaultCell();
  cell.limits.pos_min[0] = -1;
  cell.limits.pos_max[0] = 1;
  ExecutorOptions opt;
  opt.io_slaves = 2;
  opt.following_error_timeout_ms = 7;
  opt.quick_stop_option = 6;
  const BusConfig cfg = MakeBusConfig(cell, opt);
  EXPECT_EQ(cfg.drives, 7);
  EXPECT_EQ(cfg.io_slaves, 2);
  EXPECT_EQ(cfg.cycle_ns, 1'000'000u);
  EXPECT_EQ(cfg.clock, nullptr);
  ASSERT_EQ(cfg.drive_settings.size(), 7u);
  for (int j = 0; j < 7; ++j) {
    const DriveSettings& d = cfg.drive_settings[j];
    EXPECT_EQ(d.axis_name, absl::StrCat("q", j + 1));
    EXPECT_EQ(d.following_error_window_counts, 5007u);  // 0.03 rad · 2^20 / 2π = 5006.58
    EXPECT_EQ(d.following_error_timeout_ms, 7);
    EXPECT_EQ(d.quick_stop_option, 6);
  }
  // q1 in [−1, 1] rad: 1 % of the 2 rad range beyond, ±1.02 rad = ±170224 counts.
  EXPECT_EQ(cfg.drive_settings[0].min_position_counts, -170224);
  EXPECT_EQ(cfg.drive_settings[0].max_position_counts, 170224);
  // The turntable's ±1000 rad: ±1020 rad = ±170223774.68 counts.
  EXPECT_EQ(cfg.drive_settings[6].max_position_counts, 170223775);
  EXPECT_EQ(cfg.drive_settings[6].min_position_counts, -170223775);
  EXPECT_TRUE(cfg.Validate().ok()) << cfg.Validate();
}

}  // namespace
}  // namespace inkcell::ethercat
