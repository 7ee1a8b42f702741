// Options of the EtherCAT slave simulator (`inkcell-ecat-sim` and the in-process SlaveChain):
// the chain's make-up (CiA 402 drives, then I/O slaves, each of a device profile), the
// propagation delay per hop, the drive model (scaling, lag, velocity limit, noise, quick-stop
// deceleration, following-error defaults) and the faults to inject. Fault times count LRW
// frames from the first LRW at which every drive reports "Operation enabled" (that LRW is
// number 0), so a run with the same options is deterministic.
//
//   SimOptions o;                       // 7 drives + 1 I/O slave, 2^20 counts/rev
//   o.drives = 2;
//   INKCELL_ASSIGN_OR_RETURN(FaultSpec f, ParseFaultSpec("stall:1@200"));
//   o.faults.push_back(f);
//   INKCELL_RETURN_IF_ERROR(o.Validate());
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "sim/ecat/device_profiles.h"

namespace inkcell::ecat_sim {

/// Kinds of injected faults.
enum class FaultKind {
  kDriveFault,  ///< drive `target` (1-based) goes to Fault, 0x603F = 0x5530
  kStall,       ///< axis `target` (1-based) stops moving; following error builds up
  kSafeOp,      ///< slave at chain position `target` (1-based) falls back to SAFE-OP, AL 0x001B
  kEstop,       ///< I/O slave input bit 0 (e-stop pressed) set; `target` unused
  kDelay,       ///< every reply from then on is delayed by `target` ms
  kDrop,        ///< the next `target` frames after that LRW are lost (a burst: no reply)
};

/// One fault: what, on which axis/slave (or how many ms for kDelay), and when.
struct FaultSpec {
  FaultKind kind = FaultKind::kDriveFault;
  /// 1-based axis (drive-fault, stall), chain position (safeop), ms (delay), frames (drop)
  int target = 0;
  std::int64_t at_lrw = 0;  ///< LRW number counted from the first LRW with all drives enabled
  /// The text form, e.g. "stall:3@200".
  std::string ToString() const;
};

/// Parses "drive-fault:AXIS@N", "stall:AXIS@N", "safeop:SLAVE@N", "estop@N", "delay:MS@N" or
/// "drop:FRAMES@N".
/// INVALID_ARGUMENT naming the text when it does not parse (ranges are checked by Validate()).
absl::StatusOr<FaultSpec> ParseFaultSpec(absl::string_view text);

/// Parses "POSITION=PROFILE" (1-based chain position, e.g. "3=compact-drive") into `options`
/// (profiles filled with the defaults up to the chain's size), or "POSITION=esi:FILE" /
/// "POSITION=esi:FILE#PRODUCT/REVISION" (hex or decimal) for a device from an ESI file
/// (esi_slaves). INVALID_ARGUMENT when it does not parse; ranges are checked by Validate().
struct SimOptions;
absl::Status ParseProfileSpec(absl::string_view text, SimOptions& options);

/// Parses "q1,q2,...": comma-separated finite numbers (rad). INVALID_ARGUMENT otherwise.
absl::StatusOr<std::vector<double>> ParsePositionList(absl::string_view text);

struct SimOptions {
  /// CiA 402 drives at chain positions 0..drives-1 (robot q1..q6, turntable q7).
  int drives = 7;
  /// I/O slaves (ink valve output bit 0, e-stop input bit 0) after the drives.
  int io = 1;
  /// Probability that a received frame is lost (never reaches the slaves, no reply), [0, 1).
  double drop_rate = 0.0;
  /// Seed of the frame-drop draws and of the drives' position noise.
  std::uint64_t seed = 1;
  std::vector<FaultSpec> faults;

  /// Encoder counts per revolution on every axis (counts = round(q_rad * cpr / 2π)).
  std::int64_t counts_per_rev = 1 << 20;
  /// Initial axis positions, rad; empty = all 0, otherwise one per drive.
  std::vector<double> initial_position_rad;
  /// Drive model: velocity limit, rad/s (default 2 × the default cell's fastest axis, 6.28).
  double velocity_limit_rad_s = 12.56;
  /// Drive model: first-order lag time constant of actual behind target, s.
  double time_constant_s = 0.002;
  /// Drive model: standard deviation of the Gaussian noise on the reported position, counts.
  double noise_counts = 1.0;
  /// Deceleration of a quick stop and of a fault reaction, rad/s² (0x6085 default).
  double quick_stop_decel_rad_s2 = 500.0;
  /// Default following error window 0x6065, counts (the master is expected to set it).
  std::uint32_t following_error_window_counts = 10000;
  /// Default following error timeout 0x6066, ms.
  std::uint16_t following_error_timeout_ms = 10;
  /// Model time step per LRW when the master has not written a SYNC0 cycle (0x09A0), ns.
  std::int64_t default_cycle_ns = 1000000;
  /// Propagation delay of one hop (wire, PHYs and forwarding) between neighbouring slaves, each
  /// way, ns: the DC receive times (0x0900/0x0904) of slave i see the frame i hops late and its
  /// return through port 1 after the slaves behind, so a master measures this delay per slave.
  std::int64_t dc_hop_delay_ns = 150;
  /// Device profile per chain position (device_profiles.h); empty: csp-drive for the drives,
  /// valve-io for the I/O slaves (what our master is built for).
  std::vector<DeviceProfile> profiles;
  /// The profile of the slave at 0-based chain `position`.
  DeviceProfile ProfileAt(int position) const;
  /// A slave described by an ESI file instead of a profile (esi_device.h): the file and, when it
  /// describes several devices, the product and revision of the one (0/0: its only device).
  struct EsiSlave {
    int position = 0;  ///< 0-based chain position
    std::string path;
    std::uint32_t product = 0, revision = 0;
  };
  std::vector<EsiSlave> esi_slaves;
  /// Frequency error of each slave's local DC oscillator, ppm (one per slave, or empty: all
  /// exact): the local time runs (1 + ppm · 10⁻⁶) times as fast as the chain's, so without the
  /// time control loop (0x0930..0x0935, esc.h) the system times of the slaves drift apart.
  std::vector<double> dc_drift_ppm;

  /// INVALID_ARGUMENT naming the field and value: drives 0..64, io 0..8, at least one slave,
  /// drop_rate in [0, 1), counts_per_rev 2..2^30, dc_hop_delay_ns in [0, 100 µs],
  /// profiles empty or one per slave with drive profiles on the drives' positions,
  /// esi_slaves at distinct positions of the chain with a path, dc_drift_ppm empty or one per
  /// slave within ±1000 ppm,
  /// initial_position_rad empty or one per drive and finite, positive finite model parameters,
  /// default_cycle_ns in [10 µs, 1 s], and every fault's axis/slave in range (estop needs an I/O
  /// slave, delay 1..10000 ms, at_lrw >= 0).
  absl::Status Validate() const;

  /// counts per radian = counts_per_rev / 2π.
  double CountsPerRad() const;
};

}  // namespace inkcell::ecat_sim
