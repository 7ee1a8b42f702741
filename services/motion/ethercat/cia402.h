// The CiA 402 (IEC 61800-7-201) drive profile as pure functions: the power state machine decoded
// from the statusword (0x6041), the controlword (0x6040) that moves a drive one step toward
// Operation enabled from any state (fault reset on a rising edge, shutdown, switch on, enable
// operation), quick stop and disable, and the statusword's fault bits as text. No bus access:
// the executor calls these once per cycle per drive.
//
//   DriveState s = DecodeStatusword(statusword);
//   std::uint16_t cw = ControlwordToEnable(s, previous_controlword);   // repeat every cycle
//   if (s == DriveState::kOperationEnabled) { /* stream targets */ }
//   cw = cia402::kCwQuickStop;                                           // on any fault
#pragma once

#include <cstdint>
#include <string>

namespace inkcell::ethercat {

/// The CiA 402 power states (statusword masks of the ETG/CiA tables).
enum class DriveState : std::uint8_t {
  kNotReadyToSwitchOn,
  kSwitchOnDisabled,
  kReadyToSwitchOn,
  kSwitchedOn,
  kOperationEnabled,
  kQuickStopActive,
  kFaultReactionActive,
  kFault,
  kUnknown,  ///< a statusword matching no state
};

namespace cia402 {
/// Controlword commands (0x6040).
inline constexpr std::uint16_t kCwDisableVoltage = 0x0000;    ///< → Switch on disabled
inline constexpr std::uint16_t kCwQuickStop = 0x0002;         ///< → Quick stop active (from OE)
inline constexpr std::uint16_t kCwShutdown = 0x0006;          ///< → Ready to switch on
inline constexpr std::uint16_t kCwSwitchOn = 0x0007;          ///< → Switched on
inline constexpr std::uint16_t kCwDisableOperation = 0x0007;  ///< Operation enabled → Switched on
inline constexpr std::uint16_t kCwEnableOperation = 0x000F;   ///< → Operation enabled
inline constexpr std::uint16_t kCwFaultReset = 0x0080;        ///< rising edge: Fault → SOD
/// Statusword bits (0x6041).
inline constexpr std::uint16_t kSwReadyToSwitchOn = 1u << 0;
inline constexpr std::uint16_t kSwSwitchedOn = 1u << 1;
inline constexpr std::uint16_t kSwOperationEnabled = 1u << 2;
inline constexpr std::uint16_t kSwFault = 1u << 3;
inline constexpr std::uint16_t kSwVoltageEnabled = 1u << 4;
inline constexpr std::uint16_t kSwQuickStop = 1u << 5;  ///< 0 = quick stop active
inline constexpr std::uint16_t kSwSwitchOnDisabled = 1u << 6;
inline constexpr std::uint16_t kSwWarning = 1u << 7;
inline constexpr std::uint16_t kSwRemote = 1u << 9;
inline constexpr std::uint16_t kSwTargetReached = 1u << 10;
inline constexpr std::uint16_t kSwInternalLimit = 1u << 11;
inline constexpr std::uint16_t kSwDriveFollows = 1u << 12;    ///< CSP: drive follows the target
inline constexpr std::uint16_t kSwFollowingError = 1u << 13;  ///< CSP: following error
}  // namespace cia402

/// The power state of a statusword (masks 0x4F / 0x6F of CiA 402).
DriveState DecodeStatusword(std::uint16_t statusword);
/// "Operation enabled", "Fault", ...
const char* DriveStateName(DriveState s);

/// The controlword that moves a drive in state `s` one transition toward Operation enabled:
/// Fault → fault reset (a rising edge of bit 7: 0x80 when the previous controlword lacked it,
/// else 0x00 so the next cycle can raise it again); Switch on disabled → shutdown;
/// Ready to switch on → switch on; Switched on → enable operation; Operation enabled → enable
/// operation (hold); Quick stop active → disable voltage (transition 12); Not ready to switch on,
/// Fault reaction active and unknown states → disable voltage (wait for the drive).
std::uint16_t ControlwordToEnable(DriveState s, std::uint16_t previous_controlword);

/// True when the drive's power stage is off or stopping by itself, i.e. it no longer follows
/// targets: every state except Operation enabled (and Switched on, where the power is on but
/// the drive holds without following).
bool DriveStopped(DriveState s);

/// Faults a statusword reports, as text ("fault", "following error", "internal limit active",
/// joined by ", "); empty when none of bits 3, 13, 11 is set. Bit 11 and bit 13 are only
/// meaningful in Operation enabled (cyclic synchronous position mode).
std::string StatuswordFaults(std::uint16_t statusword);

}  // namespace inkcell::ethercat
