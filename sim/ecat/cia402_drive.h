// The CiA 402 drive model behind a simulated servo: the power state machine exactly per the
// statusword/controlword tables (shutdown, switch on, enable operation, disable operation,
// disable voltage, quick stop, fault reset on a rising edge of bit 7), cyclic synchronous
// position (mode 8) with a first-order lag of actual behind target, a velocity limit and
// Gaussian noise on the reported position, following-error monitoring (0x6065/0x6066 → status
// bit 13 + Fault 0x8611), quick stop and fault reactions that decelerate to standstill, and
// injected faults (drive fault, stalled axis, loss of OP). Positions in encoder counts.
//
//   Cia402Drive d(Cia402DriveParams{});
//   d.Step(0x0006, 0, 0.001);   // shutdown → Ready to switch on
//   d.Step(0x000F, 0, 0.001);   // → Switched on → (next step) Operation enabled
#pragma once

#include <climits>
#include <cstdint>

#include "common/random.h"

namespace inkcell::ecat_sim {

enum class Cia402State {
  kNotReadyToSwitchOn,
  kSwitchOnDisabled,
  kReadyToSwitchOn,
  kSwitchedOn,
  kOperationEnabled,
  kQuickStopActive,
  kFaultReactionActive,
  kFault,
};
/// "Switch on disabled", ...
const char* Cia402StateName(Cia402State s);

/// Statusword bits beyond the state bits.
namespace sw {
inline constexpr std::uint16_t kVoltageEnabled = 1 << 4;
inline constexpr std::uint16_t kQuickStopOff = 1 << 5;  ///< 1 = quick stop NOT active
inline constexpr std::uint16_t kRemote = 1 << 9;
inline constexpr std::uint16_t kInternalLimit = 1 << 11;
inline constexpr std::uint16_t kFollowing = 1 << 12;       ///< CSP: drive follows the target
inline constexpr std::uint16_t kFollowingError = 1 << 13;  ///< CSP: following error
}  // namespace sw

/// Error codes (0x603F) the model reports.
namespace drive_error {
inline constexpr std::uint16_t kInjected = 0x5530;
inline constexpr std::uint16_t kFollowingError = 0x8611;
inline constexpr std::uint16_t kCommunication = 0x8700;  ///< OP left while enabled
}  // namespace drive_error

/// Fixed model parameters.
struct Cia402DriveParams {
  double initial_position_counts = 0.0;
  double time_constant_s = 0.002;  ///< lag of actual behind target
  double noise_counts = 1.0;       ///< σ of the reported position
  std::uint64_t seed = 1;
  std::uint64_t stream = 0;  ///< noise stream (one per axis)
};

/// Parameters the master may change over SDO (copied from the object dictionary each cycle).
struct Cia402Settings {
  std::int8_t mode = 0;                           ///< 0x6060; only 8 (CSP) moves
  std::uint32_t following_error_window = 10000;   ///< 0x6065 counts; 0xFFFFFFFF = off
  std::uint16_t following_error_timeout_ms = 10;  ///< 0x6066
  std::int16_t quick_stop_option = 2;             ///< 0x605A: 0 off at once, 1–4 → Switch on
                                                  ///< disabled, 5–8 stay in Quick stop active
  std::int32_t limit_min = INT32_MIN;             ///< 0x607D:01 counts
  std::int32_t limit_max = INT32_MAX;             ///< 0x607D:02 counts
  double velocity_limit = 2.0e6;                  ///< counts/s
  double quick_stop_decel = 8.0e7;                ///< 0x6085, counts/s²
};

class Cia402Drive {
 public:
  explicit Cia402Drive(const Cia402DriveParams& params);

  /// One bus cycle of `dt_s` seconds with the received controlword and target position.
  void Step(std::uint16_t controlword, std::int32_t target, double dt_s);

  /// The next Step enters Fault reaction active with `error_code` (0x603F).
  void InjectFault(std::uint16_t error_code) { pending_fault_ = error_code; }
  /// A stalled axis does not move whatever the demand (stays until cleared).
  void SetStalled(bool stalled) { stalled_ = stalled; }
  /// The process data stopped (slave left OP): an enabled drive takes a fault reaction.
  void CommunicationLost();

  Cia402Settings& settings() { return settings_; }
  const Cia402Settings& settings() const { return settings_; }
  Cia402State state() const { return state_; }
  std::uint16_t statusword() const;
  std::int32_t position_actual() const { return reported_; }
  std::int32_t following_error() const { return following_error_; }
  std::uint16_t error_code() const { return error_code_; }
  std::int8_t mode_display() const { return settings_.mode; }
  double velocity() const { return vel_; }       ///< counts/s (model)
  double true_position() const { return pos_; }  ///< counts, without noise
  bool stalled() const { return stalled_; }

 private:
  void EnterFaultReaction(std::uint16_t code);
  void Decelerate(double dt_s);

  Cia402DriveParams params_;
  Cia402Settings settings_;
  Rng rng_;
  Cia402State state_ = Cia402State::kNotReadyToSwitchOn;
  std::uint16_t last_controlword_ = 0;
  std::uint16_t pending_fault_ = 0;
  std::uint16_t error_code_ = 0;
  bool stalled_ = false;
  bool following_error_bit_ = false;
  bool limited_ = false;
  double fe_time_s_ = 0.0;
  double pos_ = 0.0;  // counts
  double vel_ = 0.0;  // counts/s
  double demand_ = 0.0;
  std::int32_t reported_ = 0;
  std::int32_t following_error_ = 0;
};

}  // namespace inkcell::ecat_sim
