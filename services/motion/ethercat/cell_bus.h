// The cell's expected bus (the role of the ENI/ESI files of a plant) and its bring-up over any
// EthercatBus: D CiA 402 drives (robot q1..q6, turntable q7) then the I/O slave(s), identities
// checked against the SII, CoE configuration of every drive (PDO mapping, CSP mode 8,
// following-error window/timeout, quick-stop option, software limits, SYNC0 sync mode, axis
// name by segmented download, device name by segmented upload), SM2/SM3 + FMMUs for one
// logical image, DC SYNC0, SAFE-OP; then OP while cycling. CellImage reads and writes the
// drives' and the valve's process data in that image.
//
//   BusConfig cfg;                                   // 7 drives + 1 I/O, 1 ms
//   INKCELL_ASSIGN_OR_RETURN(BringUpResult up, BringUpToSafeOp(bus, cfg));
//   CellImage image(cfg, up.layout);
//   image.SetDrive(0, cia402::kCwShutdown, target_counts);
//   INKCELL_RETURN_IF_ERROR(EnterOp(bus, cfg, image, [&](CellImage& im) { /* hold */ }));
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "services/motion/ethercat/bus.h"
#include "services/motion/ethercat/clock.h"

namespace inkcell::ethercat {

/// Identities of the cell's slaves (the contract between master and simulator).
inline constexpr std::uint32_t kCellVendorId = 0x00000ACE;
inline constexpr SlaveIdentity kDriveIdentity = {kCellVendorId, 0x00402001, 1};
inline constexpr SlaveIdentity kIoIdentity = {kCellVendorId, 0x00001001, 1};
/// CiA 402 device type (0x1000) of the drives.
inline constexpr std::uint32_t kDriveDeviceType = 0x00020192;

/// Drive process data: RxPDO 0x1600 = controlword U16 + target position I32 (6 bytes);
/// TxPDO 0x1A00 = statusword U16 + position actual I32 + following error actual I32 (10 bytes).
inline constexpr std::uint16_t kDriveOutputBytes = 6;
inline constexpr std::uint16_t kDriveInputBytes = 10;
inline constexpr std::uint16_t kDriveSm2Start = 0x1100;
inline constexpr std::uint16_t kDriveSm3Start = 0x1180;
/// I/O slave: 1 output byte (bit 0 ink valve) at 0x1000, 1 input byte (bit 0 e-stop) at 0x1080.
inline constexpr std::uint16_t kIoSm2Start = 0x1000;
inline constexpr std::uint16_t kIoSm3Start = 0x1080;

/// Per-drive CoE settings written in PRE-OP.
struct DriveSettings {
  std::string axis_name;                               ///< 0x2000, ≤ 32 bytes
  std::uint32_t following_error_window_counts = 5000;  ///< 0x6065; 0xFFFFFFFF refused
  std::uint16_t following_error_timeout_ms = 10;       ///< 0x6066
  std::int16_t quick_stop_option = 2;                  ///< 0x605A (2: quick-stop ramp, then SOD)
  std::int32_t min_position_counts = INT32_MIN;        ///< 0x607D:01
  std::int32_t max_position_counts = INT32_MAX;        ///< 0x607D:02
};

/// The expected bus and its cycle.
struct BusConfig {
  int drives = 7;                      ///< at chain positions 0..drives-1
  int io_slaves = 1;                   ///< after the drives
  std::uint32_t cycle_ns = 1'000'000;  ///< SYNC0 / bus cycle
  /// One per drive; empty = defaults with axis names q1..qD.
  std::vector<DriveSettings> drive_settings;
  absl::Duration state_timeout = absl::Seconds(3);  ///< per AL state transition, on `clock`
  /// Time of the state polls and the cycles of EnterOp; nullptr = CLOCK_MONOTONIC. Must be the
  /// clock the bus itself runs on (the in-process simulator's VirtualClock, or the wall).
  Clock* clock = nullptr;
  /// OK or INVALID_ARGUMENT naming the field: drives 1..64, io 0..8, cycle 100 µs..100 ms,
  /// drive_settings empty or one per drive, axis names 1..32 bytes, window ≠ 0xFFFFFFFF and
  /// > 0, timeout > 0, min < max.
  absl::Status Validate() const;
  /// drive_settings, or the defaults when empty.
  DriveSettings Drive(int i) const;
};

/// What the bring-up learnt.
struct BringUpResult {
  std::vector<SlaveInfo> slaves;
  ProcessImageLayout layout;
  std::vector<std::string> device_names;  ///< 0x1008 of each drive (segmented upload)
  std::vector<std::string> axis_names;    ///< 0x2000 read back from each drive
};

/// Scan, identity check, PRE-OP, CoE configuration of every drive, process image, DC, SAFE-OP.
/// FAILED_PRECONDITION for a wrong bus ("expected 8 slaves (7 drives + 1 I/O), found 5";
/// "slave 2 (0x1002): product 0x00001001, expected the drive 0x00402001"), a slave refusing a
/// state ("slave 3 (0x1003) refused SAFE-OP: AL status code 0x001D invalid output
/// configuration") or an SDO abort; DEADLINE_EXCEEDED when a state is not reached in time;
/// UNAVAILABLE for link trouble.
absl::StatusOr<BringUpResult> BringUpToSafeOp(EthercatBus& bus, const BusConfig& config);

/// Requests `state` of `slave` (or all) and polls until reached. Refusal (error flag) is
/// FAILED_PRECONDITION with the AL status code and its text; DEADLINE_EXCEEDED after `timeout`
/// on `clock` (nullptr = CLOCK_MONOTONIC). `between_polls` (may be empty) runs before each poll
/// (e.g. one cyclic exchange); without it the polls are 500 µs apart.
absl::Status WaitForState(EthercatBus& bus, int slave, AlState state, absl::Duration timeout,
                          const std::function<absl::Status()>& between_polls = {},
                          Clock* clock = nullptr);

/// The decoded process data of one drive.
struct DriveInputs {
  std::uint16_t statusword = 0;
  std::int32_t position_counts = 0;         ///< 0x6064
  std::int32_t following_error_counts = 0;  ///< 0x60F4
};

/// Typed access to the cell's process image (output and input buffers owned here, sized once).
class CellImage {
 public:
  CellImage(const BusConfig& config, const ProcessImageLayout& layout);
  /// Controlword and target position of drive `i` (0-based axis).
  void SetDrive(int i, std::uint16_t controlword, std::int32_t target_counts);
  DriveInputs Drive(int i) const;
  /// Ink valve output (I/O slave 0, bit 0).
  void SetValve(bool on);
  bool valve() const;
  /// E-stop input (any I/O slave's bit 0).
  bool Estop() const;
  std::vector<std::uint8_t>& outputs() { return outputs_; }
  std::vector<std::uint8_t>& inputs() { return inputs_; }
  int drives() const { return drives_; }

 private:
  int drives_ = 0;
  std::vector<std::size_t> drive_out_, drive_in_, io_out_, io_in_;
  std::vector<std::uint8_t> outputs_, inputs_;
};

/// Brings every slave from SAFE-OP to OP while exchanging process data at the bus cycle
/// (absolute-time sleeps on config.clock). Before each exchange `fill_outputs(image)` sets the
/// outputs (the caller holds the drives disabled with target = actual). Refusal is
/// FAILED_PRECONDITION
/// ("slave 2 (0x1002) refused OP: AL status code 0x0030 invalid DC SYNC configuration").
absl::Status EnterOp(EthercatBus& bus, const BusConfig& config, CellImage& image,
                     const std::function<void(CellImage&)>& fill_outputs);

}  // namespace inkcell::ethercat
