// The checks before anything moves: the trajectory against the cell's limits (one percent over
// each limit is refused, one percent under passes) and the bus cycle, and the start against the
// actual positions (the worst axis named in the refusal).
#include "services/motion/ethercat/preflight.h"

#include <array>
#include <cmath>
#include <string>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "services/motion/core/cell.h"

namespace inkcell::ethercat {
namespace {

using ::testing::HasSubstr;

// `n` samples at 1 ms, axis `axis` moving at `rate` rad/s from 0, every other axis at 0.
motion::Trajectory Ramp(int n, int axis, double rate) {
  motion::Trajectory t;
  for (int k = 0; k < n; ++k) {
    motion::TrajectorySample s;
    s.t = k * 0.001;
    s.q[axis] = rate * s.t;
    t.samples.push_back(s);
  }
  return t;
}

TEST(ValidateTrajectoryTest, VelocityOnePercentOverTheLimitIsRefused) {
  motion::Cell cell = motion::DefaultCell();
  cell.limits.acc[1] = 1e9;  // the first step's acceleration is not what is checked here
  const double v = cell.limits.vel[1];
  const absl::Status over = ValidateTrajectory(Ramp(100, 1, 1.01 * v), cell.limits, {});
  EXPECT_EQ(over.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(over.message(), HasSubstr("q2 velocity"));
  EXPECT_THAT(over.message(), HasSubstr("between samples 0 and 1"));
  EXPECT_TRUE(ValidateTrajectory(Ramp(100, 1, 0.99 * v), cell.limits, {}).ok());
}

TEST(ValidateTrajectoryTest, PositionOnePercentOverTheLimitIsRefused) {
  const motion::AxisLimits limits = motion::DefaultCell().limits;
  motion::Trajectory p = Ramp(200, 0, 0);
  p.samples[50].q[0] = limits.pos_max[0] * 1.01;
  const absl::Status s = ValidateTrajectory(p, limits, {});
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("q1 = "));
  EXPECT_THAT(s.message(), HasSubstr("at sample 50 (t = 0.050 s) is outside the position limits"));
  p.samples[50].q[0] = std::nan("");
  EXPECT_THAT(ValidateTrajectory(p, limits, {}).message(), HasSubstr("position limits"));
}

TEST(ValidateTrajectoryTest, AccelerationOnePercentOverTheLimitIsRefused) {
  const motion::AxisLimits limits = motion::DefaultCell().limits;
  // At rest, then a velocity step of 1.01 × acc × dt at sample 100 (second difference there).
  for (const double f : {1.01, 0.99}) {
    motion::Trajectory a = Ramp(200, 3, 0);
    const double dv = f * limits.acc[3] * 0.001;
    for (std::size_t k = 100; k < a.samples.size(); ++k) a.samples[k].q[3] = dv * (k - 99) * 0.001;
    const absl::Status s = ValidateTrajectory(a, limits, {});
    if (f > 1) {
      EXPECT_THAT(s.message(), HasSubstr("q4 acceleration"));
      EXPECT_THAT(s.message(), HasSubstr("at sample 99 (t = 0.099 s)"));
    } else {
      EXPECT_TRUE(s.ok()) << s;
    }
  }
}

TEST(ValidateTrajectoryTest, TheStepMustBeTheBusCycle) {
  const motion::AxisLimits limits = motion::DefaultCell().limits;
  motion::Trajectory c = Ramp(200, 0, 0.1);
  c.cycle_s = 0.002;
  EXPECT_THAT(ValidateTrajectory(c, limits, {}).message(),
              HasSubstr("step 0.002000 s differs from the bus cycle 0.001000 s"));
  motion::Trajectory late = Ramp(200, 0, 0.1);
  late.samples[7].t += 2e-6;
  EXPECT_THAT(ValidateTrajectory(late, limits, {}).message(),
              HasSubstr("sample 7 at t = 0.007002 s, expected 0.007000 s"));
  late.samples[7].t -= 1.5e-6;  // within 1 µs
  EXPECT_TRUE(ValidateTrajectory(late, limits, {}).ok());
}

TEST(ValidateTrajectoryTest, FewerThanTwoSamplesAndTheDrivesCountRange) {
  motion::AxisLimits limits = motion::DefaultCell().limits;
  EXPECT_THAT(ValidateTrajectory(Ramp(1, 0, 0), limits, {}).message(),
              HasSubstr("1 samples, at least 2"));
  // 2^31 counts at 2^20 counts per turn: 2048 turns, beyond the I32 range; the cell's limit
  // allowing it, the drive's range refuses.
  limits.pos_max[6] = 1e5;
  motion::Trajectory t = Ramp(2, 0, 0);
  for (auto& s : t.samples) s.q[6] = 2048.5 * 6.283185307179586;
  limits.vel[6] = limits.acc[6] = 1e9;
  EXPECT_THAT(ValidateTrajectory(t, limits, {}).message(),
              HasSubstr("q7 = 12871.105102 rad at sample 0 is beyond the drive's 32-bit"));
}

TEST(StartCheckTest, TheWorstAxisIsMeasuredAndNamed) {
  motion::Trajectory t = Ramp(2, 0, 0);
  t.samples[0].q = {0.1, 0.2, 0.3, 0, 0, 0, 1.0};
  const std::array<double, kAxes> actual = {0.1, 0.25, 0.3, 0, -0.01, 0, 0.9};
  const StartOffset off = MeasureStartOffset(t, actual);
  EXPECT_NEAR(off.error_rad, 0.1, 1e-12);  // q7: |1.0 − 0.9|
  EXPECT_EQ(off.axis, 6);
  ExecutorOptions opt;
  const absl::Status s = StartRefusal(off, t, actual, opt);
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(s.message(),
            "trajectory start is 0.1000 rad from the actual position on q7 (first sample 1.0000 "
            "rad, actual 0.9000 rad; tolerance 0.0020 rad): refused before any motion (use "
            "--move-to-start)");
  // At the start exactly: no offset, axis 0.
  const StartOffset none = MeasureStartOffset(t, t.samples[0].q);
  EXPECT_EQ(none.error_rad, 0);
  EXPECT_EQ(none.axis, 0);
}

}  // namespace
}  // namespace inkcell::ethercat
