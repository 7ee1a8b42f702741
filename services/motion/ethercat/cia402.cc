#include "services/motion/ethercat/cia402.h"

namespace inkcell::ethercat {

DriveState DecodeStatusword(std::uint16_t sw) {
  switch (sw & 0x4F) {
    case 0x00:
      return DriveState::kNotReadyToSwitchOn;
    case 0x40:
      return DriveState::kSwitchOnDisabled;
    case 0x0F:
      return DriveState::kFaultReactionActive;
    case 0x08:
      return DriveState::kFault;
    default:
      break;
  }
  switch (sw & 0x6F) {
    case 0x21:
      return DriveState::kReadyToSwitchOn;
    case 0x23:
      return DriveState::kSwitchedOn;
    case 0x27:
      return DriveState::kOperationEnabled;
    case 0x07:
      return DriveState::kQuickStopActive;
    default:
      break;
  }
  return DriveState::kUnknown;
}

const char* DriveStateName(DriveState s) {
  switch (s) {
    case DriveState::kNotReadyToSwitchOn:
      return "Not ready to switch on";
    case DriveState::kSwitchOnDisabled:
      return "Switch on disabled";
    case DriveState::kReadyToSwitchOn:
      return "Ready to switch on";
    case DriveState::kSwitchedOn:
      return "Switched on";
    case DriveState::kOperationEnabled:
      return "Operation enabled";
    case DriveState::kQuickStopActive:
      return "Quick stop active";
    case DriveState::kFaultReactionActive:
      return "Fault reaction active";
    case DriveState::kFault:
      return "Fault";
    case DriveState::kUnknown:
      break;
  }
  return "unknown state";
}

std::uint16_t ControlwordToEnable(DriveState s, std::uint16_t previous) {
  switch (s) {
    case DriveState::kFault:
      return (previous & cia402::kCwFaultReset) ? cia402::kCwDisableVoltage : cia402::kCwFaultReset;
    case DriveState::kSwitchOnDisabled:
      return cia402::kCwShutdown;
    case DriveState::kReadyToSwitchOn:
      return cia402::kCwSwitchOn;
    case DriveState::kSwitchedOn:
    case DriveState::kOperationEnabled:
      return cia402::kCwEnableOperation;
    case DriveState::kQuickStopActive:
    case DriveState::kNotReadyToSwitchOn:
    case DriveState::kFaultReactionActive:
    case DriveState::kUnknown:
      break;
  }
  return cia402::kCwDisableVoltage;
}

bool DriveStopped(DriveState s) {
  return s != DriveState::kOperationEnabled && s != DriveState::kSwitchedOn;
}

std::string StatuswordFaults(std::uint16_t sw) {
  std::string out;
  auto add = [&](const char* what) {
    if (!out.empty()) out += ", ";
    out += what;
  };
  if (sw & cia402::kSwFault) add("fault");
  if (sw & cia402::kSwFollowingError) add("following error");
  if (sw & cia402::kSwInternalLimit) add("internal limit active");
  return out;
}

}  // namespace inkcell::ethercat
