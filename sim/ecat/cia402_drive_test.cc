// The CiA 402 drive model: every transition of the power state machine with the statusword
// per the table, CSP following with lag and velocity limit, noise, quick stop ramp, fault
// reaction and reset, following-error trip, stall, software limits.
#include "sim/ecat/cia402_drive.h"

#include <cmath>

#include "gtest/gtest.h"

namespace inkcell::ecat_sim {
namespace {

constexpr double kDt = 0.001;
constexpr std::uint16_t kShutdown = 0x06, kSwitchOn = 0x07, kEnable = 0x0F, kDisableVoltage = 0x00,
                        kQuickStop = 0x02, kFaultReset = 0x80;

// The statusword decoding table of the notes.
Cia402State Decode(std::uint16_t s) {
  if ((s & 0x4F) == 0x00) return Cia402State::kNotReadyToSwitchOn;
  if ((s & 0x4F) == 0x40) return Cia402State::kSwitchOnDisabled;
  if ((s & 0x6F) == 0x21) return Cia402State::kReadyToSwitchOn;
  if ((s & 0x6F) == 0x23) return Cia402State::kSwitchedOn;
  if ((s & 0x6F) == 0x27) return Cia402State::kOperationEnabled;
  if ((s & 0x6F) == 0x07) return Cia402State::kQuickStopActive;
  if ((s & 0x4F) == 0x0F) return Cia402State::kFaultReactionActive;
  if ((s & 0x4F) == 0x08) return Cia402State::kFault;
  ADD_FAILURE() << "statusword 0x" << std::hex << s << " matches no state";
  return Cia402State::kNotReadyToSwitchOn;
}

Cia402Drive MakeDrive(double noise = 0.0) {
  Cia402DriveParams p;
  p.noise_counts = noise;
  Cia402Drive d(p);
  d.settings().mode = 8;
  return d;
}

// Steps once and checks both the state and its statusword decoding.
void StepTo(Cia402Drive& d, std::uint16_t cw, Cia402State want, std::int32_t target = 0) {
  d.Step(cw, target, kDt);
  EXPECT_EQ(d.state(), want) << "after controlword 0x" << std::hex << cw << ": "
                             << Cia402StateName(d.state());
  EXPECT_EQ(Decode(d.statusword()), want);
}

Cia402Drive Enabled() {
  Cia402Drive d = MakeDrive();
  d.Step(0, 0, kDt);
  d.Step(kShutdown, 0, kDt);
  d.Step(kSwitchOn, 0, kDt);
  d.Step(kEnable, 0, kDt);
  EXPECT_EQ(d.state(), Cia402State::kOperationEnabled);
  return d;
}

TEST(Cia402DriveTest, PowerOnAndTheEnableSequence) {
  Cia402Drive d = MakeDrive();
  EXPECT_EQ(d.state(), Cia402State::kNotReadyToSwitchOn);
  EXPECT_EQ(Decode(d.statusword()), Cia402State::kNotReadyToSwitchOn);
  StepTo(d, 0, Cia402State::kSwitchOnDisabled);          // 0 + 1
  StepTo(d, kSwitchOn, Cia402State::kSwitchOnDisabled);  // not a command in this state
  StepTo(d, kShutdown, Cia402State::kReadyToSwitchOn);   // 2
  StepTo(d, kSwitchOn, Cia402State::kSwitchedOn);        // 3
  StepTo(d, kEnable, Cia402State::kOperationEnabled);    // 4
  EXPECT_TRUE(d.statusword() & sw::kFollowing);
  EXPECT_TRUE(d.statusword() & sw::kQuickStopOff);
  StepTo(d, kSwitchOn, Cia402State::kSwitchedOn);              // 5 disable operation
  StepTo(d, kShutdown, Cia402State::kReadyToSwitchOn);         // 6
  StepTo(d, kDisableVoltage, Cia402State::kSwitchOnDisabled);  // 7
  StepTo(d, kShutdown, Cia402State::kReadyToSwitchOn);
  StepTo(d, kQuickStop, Cia402State::kSwitchOnDisabled);  // 7 by quick stop
  // Enable operation straight from Ready to switch on: 3 then 4.
  StepTo(d, kShutdown, Cia402State::kReadyToSwitchOn);
  StepTo(d, kEnable, Cia402State::kSwitchedOn);
  StepTo(d, kEnable, Cia402State::kOperationEnabled);
  StepTo(d, kShutdown, Cia402State::kReadyToSwitchOn);  // 8
  StepTo(d, kSwitchOn, Cia402State::kSwitchedOn);
  StepTo(d, kDisableVoltage, Cia402State::kSwitchOnDisabled);  // 10
  StepTo(d, kShutdown, Cia402State::kReadyToSwitchOn);
  StepTo(d, kSwitchOn, Cia402State::kSwitchedOn);
  StepTo(d, kQuickStop, Cia402State::kSwitchOnDisabled);  // 10 by quick stop
  StepTo(d, kShutdown, Cia402State::kReadyToSwitchOn);
  StepTo(d, kSwitchOn, Cia402State::kSwitchedOn);
  StepTo(d, kEnable, Cia402State::kOperationEnabled);
  StepTo(d, kDisableVoltage, Cia402State::kSwitchOnDisabled);  // 9
}

TEST(Cia402DriveTest, QuickStopRampsDownThenSwitchOnDisabled) {
  Cia402Drive d = Enabled();
  d.settings().quick_stop_decel = 1.0e6;  // counts/s²
  // Ramp at 100 000 counts/s for 100 ms.
  std::int32_t target = 0;
  for (int i = 0; i < 100; ++i) d.Step(kEnable, target += 100, kDt);
  const double v0 = d.velocity();
  EXPECT_NEAR(v0, 100000.0, 2000.0);
  const double p0 = d.true_position();
  StepTo(d, kQuickStop, Cia402State::kQuickStopActive, target);  // 11
  EXPECT_FALSE(d.statusword() & sw::kQuickStopOff);
  int cycles = 1;
  while (d.state() == Cia402State::kQuickStopActive && cycles < 1000) {
    d.Step(kQuickStop, target += 100, kDt);  // the target keeps moving: ignored
    ++cycles;
  }
  EXPECT_EQ(d.state(), Cia402State::kSwitchOnDisabled);  // 12 (option 2) at standstill
  EXPECT_NEAR(cycles, v0 / 1.0e6 / kDt, 2);              // 100 ms ramp
  EXPECT_NEAR(d.true_position() - p0, v0 * v0 / 2.0e6, 200.0);
  EXPECT_EQ(d.velocity(), 0.0);
}

TEST(Cia402DriveTest, QuickStopOptionsStayOrLeave) {
  Cia402Drive d = Enabled();
  d.settings().quick_stop_option = 6;  // stay in Quick stop active
  StepTo(d, kQuickStop, Cia402State::kQuickStopActive);
  StepTo(d, kQuickStop, Cia402State::kQuickStopActive);
  StepTo(d, kEnable, Cia402State::kOperationEnabled);  // 16
  StepTo(d, kQuickStop, Cia402State::kQuickStopActive);
  StepTo(d, kDisableVoltage, Cia402State::kSwitchOnDisabled);  // 12 by command
  Cia402Drive z = Enabled();
  z.settings().quick_stop_option = 0;
  StepTo(z, kQuickStop, Cia402State::kSwitchOnDisabled);
}

TEST(Cia402DriveTest, FaultReactionFaultAndResetOnARisingEdge) {
  Cia402Drive d = Enabled();
  d.settings().quick_stop_decel = 1.0e6;  // 50 ms from 50 000 counts/s
  std::int32_t target = 0;
  for (int i = 0; i < 50; ++i) d.Step(kEnable, target += 50, kDt);
  d.InjectFault(drive_error::kInjected);
  StepTo(d, kEnable, Cia402State::kFaultReactionActive, target);  // 13
  int n = 0;
  while (d.state() == Cia402State::kFaultReactionActive && n++ < 1000) d.Step(kEnable, target, kDt);
  EXPECT_EQ(d.state(), Cia402State::kFault);  // 14
  EXPECT_EQ(Decode(d.statusword()), Cia402State::kFault);
  EXPECT_EQ(d.error_code(), drive_error::kInjected);
  StepTo(d, kEnable, Cia402State::kFault);
  StepTo(d, kFaultReset, Cia402State::kSwitchOnDisabled);  // 15
  EXPECT_EQ(d.error_code(), 0);
  // Fault in a disabled state: straight through to Fault; holding bit 7 does not reset.
  d.InjectFault(drive_error::kInjected);
  StepTo(d, kFaultReset, Cia402State::kFault);
  StepTo(d, kFaultReset, Cia402State::kFault);
  StepTo(d, 0, Cia402State::kFault);
  StepTo(d, kFaultReset, Cia402State::kSwitchOnDisabled);
  // Communication loss only matters when enabled.
  d.CommunicationLost();
  StepTo(d, 0, Cia402State::kSwitchOnDisabled);
}

TEST(Cia402DriveTest, CspFollowsWithFirstOrderLag) {
  Cia402Drive d = Enabled();
  // Ramp at Δ = 200 counts/cycle. The discrete lag pos += (target − pos)·α, α = 1 − e^(−dt/τ),
  // settles at an error of Δ(1/α − 1) (≈ 308 counts, ≈ 1.5 ms of travel for τ = 2 ms).
  std::int32_t target = 0;
  for (int i = 0; i < 200; ++i) d.Step(kEnable, target += 200, kDt);
  const double alpha = 1.0 - std::exp(-kDt / 0.002);
  EXPECT_NEAR(d.following_error(), 200.0 * (1.0 / alpha - 1.0), 3);
  EXPECT_NEAR(target - d.position_actual(), d.following_error(), 1);
  // Hold: converges within a few time constants.
  for (int i = 0; i < 20; ++i) d.Step(kEnable, target, kDt);
  EXPECT_LE(std::abs(d.following_error()), 1);
  EXPECT_EQ(d.position_actual(), target);
}

TEST(Cia402DriveTest, VelocityLimitCapsTheSlope) {
  Cia402Drive d = Enabled();
  d.settings().velocity_limit = 50000.0;
  d.settings().following_error_window = 0xFFFFFFFF;  // off
  for (int i = 0; i < 10; ++i) d.Step(kEnable, 1000000, kDt);
  EXPECT_NEAR(d.true_position(), 500.0, 1e-6);
  EXPECT_EQ(d.state(), Cia402State::kOperationEnabled);
}

TEST(Cia402DriveTest, NoiseIsSeededAroundOneCount) {
  Cia402DriveParams p;
  p.noise_counts = 1.0;
  p.seed = 7;
  Cia402Drive a(p), b(p);
  double sum2 = 0.0;
  for (int i = 0; i < 4000; ++i) {
    a.Step(0, 0, kDt);
    b.Step(0, 0, kDt);
    ASSERT_EQ(a.position_actual(), b.position_actual());
    sum2 += static_cast<double>(a.position_actual()) * a.position_actual();
  }
  const double rms = std::sqrt(sum2 / 4000.0);
  EXPECT_GT(rms, 0.8);  // rounding of N(0,1) to counts: rms ≈ 1.04
  EXPECT_LT(rms, 1.3);
}

TEST(Cia402DriveTest, FollowingErrorWindowAndTimeoutTrip) {
  Cia402Drive d = Enabled();
  d.settings().following_error_window = 1000;
  d.settings().following_error_timeout_ms = 5;
  d.settings().velocity_limit = 100000.0;
  int cycles = 0;
  while (d.state() == Cia402State::kOperationEnabled && cycles < 100) {
    d.Step(kEnable, 50000, kDt);
    ++cycles;
  }
  // 100 counts/cycle: error > 1000 from about cycle 1; tripped after > 5 ms above the window.
  EXPECT_EQ(d.state(), Cia402State::kFaultReactionActive);
  EXPECT_GE(cycles, 6);
  EXPECT_LE(cycles, 8);
  EXPECT_TRUE(d.statusword() & sw::kFollowingError);
  EXPECT_EQ(d.error_code(), drive_error::kFollowingError);
  d.Step(kEnable, 50000, kDt);
  d.Step(kEnable, 50000, kDt);
  EXPECT_EQ(d.state(), Cia402State::kFault);
  d.Step(kFaultReset, 0, kDt);
  EXPECT_FALSE(d.statusword() & sw::kFollowingError);
  // A brief excursion shorter than the timeout does not trip.
  Cia402Drive e = Enabled();
  e.settings().following_error_window = 1000;
  e.settings().following_error_timeout_ms = 5;
  e.Step(kEnable, 5000, kDt);
  for (int i = 0; i < 20; ++i) e.Step(kEnable, 5000, kDt);
  EXPECT_EQ(e.state(), Cia402State::kOperationEnabled);
}

TEST(Cia402DriveTest, StalledAxisBuildsFollowingErrorUntilFault) {
  Cia402Drive d = Enabled();
  d.settings().following_error_window = 2000;
  d.settings().following_error_timeout_ms = 10;
  std::int32_t target = 0;
  for (int i = 0; i < 20; ++i) d.Step(kEnable, target += 100, kDt);
  d.SetStalled(true);
  const double stuck = d.true_position();
  int cycles = 0;
  while (d.state() == Cia402State::kOperationEnabled && cycles < 1000) {
    d.Step(kEnable, target += 100, kDt);
    ++cycles;
  }
  EXPECT_EQ(d.true_position(), stuck);
  EXPECT_TRUE(d.statusword() & sw::kFollowingError);
  EXPECT_GT(cycles, 10);
  EXPECT_LT(cycles, 40);
  d.Step(kEnable, target, kDt);
  EXPECT_EQ(d.state(), Cia402State::kFault);
}

TEST(Cia402DriveTest, ModeOtherThanCspHoldsAndLimitsClamp) {
  Cia402Drive d = Enabled();
  d.settings().mode = 0;
  d.Step(kEnable, 10000, kDt);
  EXPECT_EQ(d.true_position(), 0.0);
  EXPECT_FALSE(d.statusword() & sw::kFollowing);
  d.settings().mode = 8;
  d.settings().limit_max = 300;
  for (int i = 0; i < 30; ++i) d.Step(kEnable, 10000, kDt);
  EXPECT_NEAR(d.true_position(), 300.0, 1.0);
  EXPECT_TRUE(d.statusword() & sw::kInternalLimit);
}

}  // namespace
}  // namespace inkcell::ecat_sim
