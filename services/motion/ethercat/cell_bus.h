// The cell's expected bus (the role of the ENI/ESI files of a plant) and its bring-up over any
// EthercatBus. The bus is a chain of slaves, each with an expected identity and a role: a CiA 402
// drive of axis k, the valve I/O (ink valve output bit, e-stop input bit) or an e-stop input.
// Without a description it is the default chain: D inkcell CSP drives (robot q1..q6, turntable
// q7) then the I/O slave(s). Everything else comes from the devices: sync manager and FMMU use
// from the SII categories, the drives' PDO assignment and mapping (0x1C12/0x1C13, 0x16xx/0x1Axx)
// over CoE — written first where the slave allows it and the description wants entries —, the
// offsets of 0x6040/0x607A/0x6041/0x6064 (and 0x60F4 when mapped) from that mapping, the sync
// type from 0x1C32:04 (DC SYNC0 where supported, else free run). Then CSP mode 8, following-error
// window/timeout, quick-stop option, software limits; the axis name into a vendor object only
// where configured; one logical image; DC SYNC0; SAFE-OP; then OP while cycling. CellImage reads
// and writes the drives' and the valve's process data in that image.
//
//   BusConfig cfg;                                   // 7 drives + 1 I/O, 1 ms
//   INKCELL_ASSIGN_OR_RETURN(BringUpResult up, BringUpToSafeOp(bus, cfg));
//   CellImage image(cfg, up);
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

/// Identities of the default chain's slaves.
inline constexpr std::uint32_t kCellVendorId = 0x00000ACE;
inline constexpr SlaveIdentity kDriveIdentity = {kCellVendorId, 0x00402001, 1};
inline constexpr SlaveIdentity kIoIdentity = {kCellVendorId, 0x00001001, 1};
/// CiA 402 device type (0x1000) of the drives.
inline constexpr std::uint32_t kDriveDeviceType = 0x00020192;

/// The default chain's drive process data, mapped where the drive allows it: RxPDO 0x1600 =
/// controlword U16 + target position I32 (6 bytes); TxPDO 0x1A00 = statusword U16 + position
/// actual I32 + following error actual I32 (10 bytes).
inline constexpr std::uint16_t kDriveOutputBytes = 6;
inline constexpr std::uint16_t kDriveInputBytes = 10;
inline constexpr std::uint32_t kDefaultRxEntries[] = {0x60400010, 0x607A0020};
inline constexpr std::uint32_t kDefaultTxEntries[] = {0x60410010, 0x60640020, 0x60F40020};
/// Where a slave whose SII has no SyncM category gets its process data SMs (SM2/SM3).
inline constexpr std::uint16_t kDriveSm2Start = 0x1100;
inline constexpr std::uint16_t kDriveSm3Start = 0x1180;
inline constexpr std::uint16_t kIoSm2Start = 0x1000;
inline constexpr std::uint16_t kIoSm3Start = 0x1080;

/// What a slave is for in the cell.
enum class SlaveRole {
  kAxis,        ///< CiA 402 drive of one axis (CSP)
  kValveIo,     ///< the ink valve output (and an e-stop input unless estop_bit < 0)
  kEstopInput,  ///< an e-stop input only
};
/// "axis", "valve_io", "estop_input".
const char* SlaveRoleName(SlaveRole role);

/// One expected slave of the chain (the cell file's bus section, or the default chain).
struct SlaveSpec {
  SlaveRole role = SlaveRole::kAxis;
  int axis = 0;  ///< kAxis: 0-based axis (q1 = 0)
  SlaveIdentity identity;
  std::uint32_t revision_mask = 0xFFFFFFFF;  ///< revision bits compared (0: any revision)
  /// kAxis: wanted RxPDO/TxPDO entries (index << 16 | subindex << 8 | bits), written into the
  /// first PDO where the slave's SII allows it; empty: the device's mapping as it is.
  std::vector<std::uint32_t> rx_entries, tx_entries;
  int valve_bit = 0;  ///< kValveIo: bit of the valve in the slave's outputs
  int estop_bit = 0;  ///< kValveIo / kEstopInput: bit of the e-stop in its inputs; -1: none
  /// kAxis: vendor object (0x2000..0x5FFF) that takes the axis name (segmented); 0: none.
  std::uint16_t axis_name_object = 0;
  /// An ESI file of the device (esi.h), read by BringUpToSafeOp before the scan: it gives the
  /// identity when `identity_from_esi` (a file of one device), else the device is the file's
  /// one with this identity; it gives rx/tx_entries when they are empty (its assigned PDOs)
  /// and the AssignActivate of its SYNC0 operation mode. Empty: none.
  std::string esi_file;
  bool identity_from_esi = false;
  /// AssignActivate for DC SYNC0 (0x0980/0x0981); 0: the SII's SYNC0 operation mode, else
  /// 0x0300.
  std::uint16_t assign_activate = 0;
  std::int16_t sync1_cycle_factor = 0;  ///< SYNC1 cycle in SYNC0 cycles (AssignActivate 0x07xx)
};

/// Per-drive CoE settings written in PRE-OP.
struct DriveSettings {
  std::string axis_name;                               ///< 0x2000, ≤ 32 bytes
  std::uint32_t following_error_window_counts = 5000;  ///< 0x6065; 0xFFFFFFFF refused
  std::uint16_t following_error_timeout_ms = 10;       ///< 0x6066
  std::int16_t quick_stop_option = 2;                  ///< 0x605A (2: quick-stop ramp, then SOD)
  std::int32_t min_position_counts = INT32_MIN;        ///< 0x607D:01
  std::int32_t max_position_counts = INT32_MAX;        ///< 0x607D:02
  /// Counts per radian the executor converts with (the cell's); compared with what the drive's
  /// 0x608F/0x6091/0x6092 give, a disagreement reported in BringUpResult::notes. 0: unknown.
  double counts_per_rad = 0.0;
};

/// The expected bus and its cycle.
struct BusConfig {
  int drives = 7;     ///< axes (default chain: at chain positions 0..drives-1)
  int io_slaves = 1;  ///< default chain: after the drives; the first drives the valve
  /// The chain by position; empty: the default chain of `drives` and `io_slaves`. When given it
  /// has `drives` axis slaves (each axis once) and decides io_slaves.
  std::vector<SlaveSpec> slaves;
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
  /// `slaves`, or the default chain.
  std::vector<SlaveSpec> Chain() const;
  /// Chain position of axis `axis` (0-based), -1 when there is none.
  int SlaveOfAxis(int axis) const;
};

/// What the bring-up configured on one slave: its process data windows and, for a drive, the
/// byte offsets of the CiA 402 objects in its own outputs/inputs (-1: not mapped).
struct ConfiguredSlave {
  SlaveSpec spec;
  SlaveProcessData pd;
  std::vector<std::uint32_t> rx_entries, tx_entries;                ///< the mapping in force
  int controlword = -1, target_position = -1;                       ///< output byte offsets
  int statusword = -1, position_actual = -1, following_error = -1;  ///< input byte offsets
  /// 0x1C32:01 chosen: 0 free run, 1 SM-synchronous, 2 DC SYNC0; -1: not a CoE drive.
  int sync_type = -1;
  std::uint16_t sync_types_supported = 0;  ///< 0x1C32:04 as read (0: not readable)
  std::uint16_t assign_activate = 0;       ///< written for SYNC0 (sync_type 2), else 0
  /// Counts per radian from the drive's position encoder resolution 0x608F, gear ratio 0x6091
  /// and feed constant 0x6092 (user units per shaft revolution when it has one, else encoder
  /// increments × gear ratio per revolution) / 2π; 0 when the drive has none of them.
  double drive_counts_per_rad = 0.0;
};

/// The sync type (0x1C32:01) for a drive that supports `supported` (0x1C32:04; < 0 when it
/// cannot be read) and has DC (`dc`): DC SYNC0 where both allow it, else free run, else
/// SM-synchronous; unreadable: SYNC0 with DC, else free run; -1 when none is supported.
int ChooseSyncType(bool dc, int supported);

/// What the bring-up learnt.
struct BringUpResult {
  std::vector<SlaveInfo> slaves;
  ProcessImageLayout layout;
  std::vector<std::string> device_names;    ///< per axis: 0x1008, else the SII's device name
  std::vector<std::string> axis_names;      ///< per axis: read back from the name object, or ""
  std::vector<ConfiguredSlave> configured;  ///< per chain position
  /// What the bring-up noticed without refusing, e.g. "slave 2 (0x1002): 0x608F/0x6091/0x6092
  /// give 166886.054 counts/rad, the cell uses 166886.000 (the cell's value is used)".
  std::vector<std::string> notes;
};

/// Scan, identity check, PRE-OP, CoE configuration of every drive, process image, DC, SAFE-OP.
/// FAILED_PRECONDITION for a wrong bus, before any slave leaves INIT ("expected 8 slaves
/// (7 drives + 1 I/O), found 5"; "slave 2 (0x1002): found vendor 0x00000ace product 0x00001001
/// revision 0x00000001, expected axis q2: vendor 0x00000ace product 0x00402001 revision
/// 0x00000001 (mask 0xffffffff)"), a drive whose mapping lacks a CiA 402 object, a slave refusing a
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
  CellImage(const BusConfig& config, const BringUpResult& up);
  /// Controlword and target position of drive `i` (0-based axis).
  void SetDrive(int i, std::uint16_t controlword, std::int32_t target_counts);
  DriveInputs Drive(int i) const;
  /// Ink valve output (the valve I/O slave's valve bit; default: first I/O slave, bit 0).
  void SetValve(bool on);
  bool valve() const;
  /// E-stop input (any e-stop bit set).
  bool Estop() const;
  /// Working counters of a SAFE-OP exchange: inputs only (1 per slave with inputs) up to
  /// outputs counted too (+2 per slave with outputs), as slaves differ there.
  std::uint16_t safeop_wkc_min() const { return safeop_wkc_min_; }
  std::uint16_t safeop_wkc_max() const { return safeop_wkc_max_; }
  std::vector<std::uint8_t>& outputs() { return outputs_; }
  std::vector<std::uint8_t>& inputs() { return inputs_; }
  int drives() const { return drives_; }

 private:
  struct Bit {
    std::size_t byte = 0;
    std::uint8_t mask = 0;
  };
  int drives_ = 0;
  // Per axis: image byte offsets of controlword, target, statusword, position, following error
  // (-1: not mapped).
  std::vector<std::size_t> cw_, target_, sw_, pos_;
  std::vector<std::ptrdiff_t> fe_;
  std::vector<Bit> valve_, estop_;
  std::uint16_t safeop_wkc_min_ = 0, safeop_wkc_max_ = 0;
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
