#include "services/motion/ethercat/cia402.h"

#include <vector>

#include "gtest/gtest.h"

namespace inkcell::ethercat {
namespace {

// A reference CiA 402 drive (the transitions of the standard's state diagram), to check that
// ControlwordToEnable reaches Operation enabled from every state.
struct ModelDrive {
  DriveState s = DriveState::kSwitchOnDisabled;
  std::uint16_t last_cw = 0;
  std::uint16_t Statusword() const {
    switch (s) {
      case DriveState::kNotReadyToSwitchOn:
        return 0x0000;
      case DriveState::kSwitchOnDisabled:
        return 0x0250;
      case DriveState::kReadyToSwitchOn:
        return 0x0231;
      case DriveState::kSwitchedOn:
        return 0x0233;
      case DriveState::kOperationEnabled:
        return 0x1237;
      case DriveState::kQuickStopActive:
        return 0x0217;
      case DriveState::kFaultReactionActive:
        return 0x021F;
      case DriveState::kFault:
        return 0x0218;
      case DriveState::kUnknown:
        break;
    }
    return 0xFFFF;
  }
  void Apply(std::uint16_t cw) {
    const bool reset_edge = (cw & 0x80) && !(last_cw & 0x80);
    last_cw = cw;
    const bool ev = cw & 0x02, qs = cw & 0x04, so = cw & 0x01, eo = cw & 0x08;
    switch (s) {
      case DriveState::kNotReadyToSwitchOn:
        s = DriveState::kSwitchOnDisabled;
        return;
      case DriveState::kFaultReactionActive:
        s = DriveState::kFault;
        return;
      case DriveState::kFault:
        if (reset_edge) s = DriveState::kSwitchOnDisabled;
        return;
      default:
        break;
    }
    if (cw & 0x80) return;
    if (!ev) {  // disable voltage
      s = DriveState::kSwitchOnDisabled;
      return;
    }
    switch (s) {
      case DriveState::kSwitchOnDisabled:
        if (qs && !so) s = DriveState::kReadyToSwitchOn;
        return;
      case DriveState::kReadyToSwitchOn:
        if (!qs)
          s = DriveState::kSwitchOnDisabled;
        else if (so)
          s = eo ? DriveState::kOperationEnabled : DriveState::kSwitchedOn;
        return;
      case DriveState::kSwitchedOn:
        if (!qs)
          s = DriveState::kSwitchOnDisabled;
        else if (!so)
          s = DriveState::kReadyToSwitchOn;
        else if (eo)
          s = DriveState::kOperationEnabled;
        return;
      case DriveState::kOperationEnabled:
        if (!qs)
          s = DriveState::kQuickStopActive;
        else if (!so)
          s = DriveState::kReadyToSwitchOn;
        else if (!eo)
          s = DriveState::kSwitchedOn;
        return;
      case DriveState::kQuickStopActive:
        return;  // only disable voltage leaves it
      default:
        return;
    }
  }
};

TEST(Cia402Test, DecodesEveryStateOfTheStandardTable) {
  EXPECT_EQ(DecodeStatusword(0x0000), DriveState::kNotReadyToSwitchOn);
  EXPECT_EQ(DecodeStatusword(0x0040), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(DecodeStatusword(0x0021), DriveState::kReadyToSwitchOn);
  EXPECT_EQ(DecodeStatusword(0x0023), DriveState::kSwitchedOn);
  EXPECT_EQ(DecodeStatusword(0x0027), DriveState::kOperationEnabled);
  EXPECT_EQ(DecodeStatusword(0x0007), DriveState::kQuickStopActive);
  EXPECT_EQ(DecodeStatusword(0x000F), DriveState::kFaultReactionActive);
  EXPECT_EQ(DecodeStatusword(0x0008), DriveState::kFault);
  // Bits outside the masks (remote, target reached, following error, warning) do not matter.
  EXPECT_EQ(DecodeStatusword(0x3637), DriveState::kOperationEnabled);
  EXPECT_EQ(DecodeStatusword(0x0238), DriveState::kFault);
  EXPECT_EQ(DecodeStatusword(0x0250), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(DecodeStatusword(0x0061), DriveState::kUnknown);
  EXPECT_STREQ(DriveStateName(DriveState::kQuickStopActive), "Quick stop active");
}

TEST(Cia402Test, ReachesOperationEnabledFromEveryState) {
  for (DriveState start :
       {DriveState::kNotReadyToSwitchOn, DriveState::kSwitchOnDisabled,
        DriveState::kReadyToSwitchOn, DriveState::kSwitchedOn, DriveState::kOperationEnabled,
        DriveState::kQuickStopActive, DriveState::kFaultReactionActive, DriveState::kFault}) {
    for (std::uint16_t prev : {std::uint16_t{0x00}, std::uint16_t{0x80}}) {
      ModelDrive d;
      d.s = start;
      d.last_cw = prev;
      std::uint16_t cw = prev;
      int steps = 0;
      while (DecodeStatusword(d.Statusword()) != DriveState::kOperationEnabled && steps < 10) {
        cw = ControlwordToEnable(DecodeStatusword(d.Statusword()), cw);
        d.Apply(cw);
        ++steps;
      }
      EXPECT_EQ(d.s, DriveState::kOperationEnabled)
          << "from " << DriveStateName(start) << " prev 0x" << std::hex << prev;
      EXPECT_LE(steps, 6) << DriveStateName(start);
    }
  }
}

TEST(Cia402Test, FaultResetIsARisingEdge) {
  EXPECT_EQ(ControlwordToEnable(DriveState::kFault, 0x0000), cia402::kCwFaultReset);
  EXPECT_EQ(ControlwordToEnable(DriveState::kFault, 0x0080), cia402::kCwDisableVoltage);
  EXPECT_EQ(ControlwordToEnable(DriveState::kSwitchOnDisabled, 0), cia402::kCwShutdown);
  EXPECT_EQ(ControlwordToEnable(DriveState::kReadyToSwitchOn, 0x06), cia402::kCwSwitchOn);
  EXPECT_EQ(ControlwordToEnable(DriveState::kSwitchedOn, 0x07), cia402::kCwEnableOperation);
  EXPECT_EQ(ControlwordToEnable(DriveState::kQuickStopActive, 0x02), cia402::kCwDisableVoltage);
}

TEST(Cia402Test, QuickStopFromOperationEnabledAndDisable) {
  ModelDrive d;
  d.s = DriveState::kOperationEnabled;
  d.Apply(cia402::kCwQuickStop);
  EXPECT_EQ(DecodeStatusword(d.Statusword()), DriveState::kQuickStopActive);
  EXPECT_TRUE(DriveStopped(DriveState::kQuickStopActive));
  d.Apply(cia402::kCwDisableVoltage);
  EXPECT_EQ(DecodeStatusword(d.Statusword()), DriveState::kSwitchOnDisabled);
  EXPECT_FALSE(DriveStopped(DriveState::kOperationEnabled));
}

TEST(Cia402Test, StatuswordFaultsAreNamed) {
  EXPECT_EQ(StatuswordFaults(0x0237), "");
  EXPECT_EQ(StatuswordFaults(0x0008), "fault");
  EXPECT_EQ(StatuswordFaults(0x2237), "following error");
  EXPECT_EQ(StatuswordFaults(0x2A3F), "fault, following error, internal limit active");
}

}  // namespace
}  // namespace inkcell::ethercat
