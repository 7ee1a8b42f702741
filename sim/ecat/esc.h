// An emulated EtherCAT slave controller (ESC): 64 KiB of physical memory (registers below
// 0x1000, process RAM above), the AL state machine with the ETG.1000.6 transition rules and
// error acknowledge, the SII EEPROM interface (SOEM style: 0x0502 = 0x0100 read command, word
// address at 0x0504, never busy, data at 0x0508), sync managers (mailbox full/empty semantics:
// a write to a full SM0 or a read of an empty SM1 is not performed and does not count in the
// working counter; a write of SM0's last byte delivers the message; a read of SM1's last byte
// empties it; toggling the repeat request 0x080E bit 1 puts the last message read back into
// SM1 and is acknowledged in 0x080F bit 1), FMMUs for logical addressing, DC registers with a local
// clock and receive-time latches that see the frame's propagation through the chain (an ESC without
// DC reads 0x0900– 0x09FF as 0 and ignores writes there, the working counter still counting), a
// local oscillator with a frequency error (SetClockDrift) and the time control loop that makes
// the system time follow the reference clock's (below), DL
// status and port descriptor per port for the ESC's place in the chain, and the SM2 output
// watchdog. The device behind the ESC (a drive, an I/O module) derives from it and implements the
// application hooks. SlaveChain routes datagrams to it.
//
//   DeviceDescription d;  d.esc.product = 0x00402001;  d.esc.mailbox = true;
//   MyDevice dev(d);                       // : public EmulatedEsc
//   std::uint8_t b[2];  dev.Read(ethercat::reg::kAlStatus, b);   // AL status
//
// The time control loop (ETG.1000.4 and the ESC datasheets' "system time" section: registers
// 0x0910 written with the reference clock's time, 0x092C the filtered difference, 0x0930 speed
// counter start, 0x0932 speed counter difference, 0x0934/0x0935 filter depths). The datasheets
// give the registers' meaning, not the filter's arithmetic; this is a model of it: each write
// of the system time (a FRMW/ARMW passing) measures d = local copy − (received + 0x0928) and
// (1) the ESC works d off by skipping or adding 1 ns every 0x0930 ticks of its 10 ns clock (at
// most 1/(10 × start) ns per ns: 24.4 ppm at the default 0x1000), (2) it learns the drift: the
// speed counter difference moves one step (1/16 of that rate at the default speed filter depth
// 12) in the direction of d on every write, within ±(start − 0x7F) steps, and is applied all
// the time; (3) 0x092C shows d averaged over 2^depth writes (depth 0x0934, default 4), sign in
// bit 31. A write of 0x0930 resets the learnt difference. So after many writes close together
// (static drift compensation) the learnt difference matches the oscillator's error, and the
// cyclic writes then keep |d| to a few ns; without them d starts at the drift accumulated since
// the offsets were written and shrinks as the difference is learnt.
#pragma once

#include <cstdint>
#include <deque>
#include <span>
#include <string>
#include <vector>

#include "services/motion/ethercat/frame.h"
#include "services/motion/ethercat/registers.h"
#include "sim/ecat/device_description.h"

namespace inkcell::ecat_sim {

/// Where the ESC sits in the chain, set by the chain: port 0 faces the master, port 1 the next
/// slave (or nothing at the end of the line). Times count from the moment the frame leaves the
/// master; the frame comes back through port 1 after the slaves behind it.
struct EscPorts {
  bool port1_linked = false;          ///< a neighbour on port 1
  std::int64_t port0_arrival_ns = 0;  ///< the frame reaches port 0
  std::int64_t port1_arrival_ns = 0;  ///< the frame returns at port 1 (port1_linked only)
};

/// DL status (0x0110) bits, ETG.1000.4 / ESC register description.
namespace dl_status {
inline constexpr std::uint16_t kPdiOperational = 0x0001;
inline constexpr std::uint16_t kPdiWatchdogOk = 0x0002;
/// Physical link on port n.
constexpr std::uint16_t Link(int port) { return static_cast<std::uint16_t>(0x0010 << port); }
/// Loop of port n closed.
constexpr std::uint16_t LoopClosed(int port) {
  return static_cast<std::uint16_t>(0x0100 << (2 * port));
}
/// Communication established on port n.
constexpr std::uint16_t Communication(int port) {
  return static_cast<std::uint16_t>(0x0200 << (2 * port));
}
}  // namespace dl_status

/// One sync manager's registers, decoded.
struct SmConfig {
  std::uint16_t start = 0;   ///< physical start address
  std::uint16_t length = 0;  ///< bytes
  std::uint8_t control = 0;  ///< mode bits 1:0, direction bits 3:2, bit 6 watchdog
  bool enabled = false;      ///< activate bit 0
  bool mailbox() const { return (control & 0x03) == 0x02; }
  bool written_by_master() const { return ((control >> 2) & 0x03) == 0x01; }
  bool watchdog() const { return (control & 0x40) != 0; }
};

class EmulatedEsc {
 public:
  /// The ESC of the device `description` (its SII image built from it).
  explicit EmulatedEsc(const DeviceDescription& description);
  virtual ~EmulatedEsc() = default;
  EmulatedEsc(const EmulatedEsc&) = delete;
  EmulatedEsc& operator=(const EmulatedEsc&) = delete;

  /// The chain's time for the following accesses (DC local clock, watchdog), ns.
  void SetTime(std::int64_t now_ns) { now_ns_ = now_ns; }
  /// Frequency error of the local DC oscillator, ppm (see the DC comment below).
  void SetClockDrift(double ppm) { drift_ = ppm * 1e-6; }
  /// The system time (local time + 0x0920) this ESC has at chain time `chain_ns` (no earlier
  /// than its last access): what a test compares across slaves for the true sync error.
  std::int64_t SystemTimeAt(std::int64_t chain_ns) const;
  /// The ESC's place in the chain: DL status 0x0110 per port and the DC receive times.
  void SetPorts(const EscPorts& ports);

  /// Physical read of data.size() bytes at `address` into `data` (overwrites; `or_data` ORs,
  /// as a broadcast read does). False when the access is refused (empty mailbox SM1): then
  /// nothing is copied and the working counter must not count it.
  bool Read(std::uint16_t address, std::span<std::uint8_t> data, bool or_data = false);
  /// Physical write with the side effects of the registers touched (AL control, SII control,
  /// mailbox delivery, DC latch). False when refused (full mailbox SM0).
  bool Write(std::uint16_t address, std::span<const std::uint8_t> data);

  /// Logical access through the FMMUs (LRD/LWR/LRW at `logical_address`), bit-exact (logical
  /// start/end bits, physical start bit), in every AL state: bytes inside an enabled process
  /// data sync manager are read only in SAFE-OP and OP and written only in OP (also SAFE-OP when
  /// EscIdentity::outputs_in_safeop); registers (e.g. the SM1 status 0x080D) and plain memory
  /// are served in any state. Returns the working counter increment: LRD +1 / LWR +1 when a
  /// matching FMMU did its part, LRW +1 (read) +2 (write).
  int Logical(ethercat::Command command, std::uint32_t logical_address,
              std::span<std::uint8_t> data);

  /// Output SM watchdog (SM2, or the description's outputs SM): in OP, outputs not written for
  /// the watchdog time → SAFE-OP, AL code 0x001B.
  void CheckWatchdog();

  /// The application forces a state (fault injection, local error): the AL status shows
  /// `state` with the error flag and `code`, as an ESC whose PDI reported an error.
  void ApplicationError(ethercat::AlState state, std::uint16_t code);

  /// One bus cycle for the application (called by the chain after each LRW datagram).
  virtual void Cycle() {}

  std::uint16_t station_address() const;
  ethercat::AlState al_state() const { return state_; }
  bool al_error() const { return error_; }
  std::uint16_t al_code() const { return code_; }
  const EscIdentity& identity() const { return identity_; }
  /// SM n as currently configured by the master.
  SmConfig Sm(int n) const;
  /// SII EEPROM words (tests).
  const std::vector<std::uint16_t>& sii() const { return sii_; }
  /// The watchdog time from 0x0400/0x0420, ns (0 = disabled).
  std::int64_t WatchdogTimeNs() const;

 protected:
  /// Application check of an upward transition the ESC rules allow (INIT→PRE-OP after the
  /// mailbox SM check, PRE-OP→SAFE-OP, SAFE-OP→OP). Return 0 to accept or an AL status code.
  virtual std::uint16_t CheckTransition(ethercat::AlState from, ethercat::AlState to) {
    (void)from;
    (void)to;
    return 0;
  }
  /// Called after the state changed (either direction, including ApplicationError and the
  /// watchdog).
  virtual void OnStateChanged(ethercat::AlState from, ethercat::AlState to) {
    (void)from;
    (void)to;
  }
  /// A complete mailbox message arrived in SM0 (the whole SM0 area).
  virtual void OnMailbox(std::span<const std::uint8_t> message) { (void)message; }
  /// Queues a mailbox message for the master (copied into SM1 when it is empty).
  void PostMailbox(std::span<const std::uint8_t> message);

  /// Direct memory access for the application side (PDI): no side effects.
  std::uint8_t* Memory(std::uint16_t address) { return &mem_[address]; }
  const std::uint8_t* Memory(std::uint16_t address) const { return &mem_[address]; }
  std::int64_t now_ns() const { return now_ns_; }
  /// True once the master wrote outputs in the current OP period.
  bool outputs_valid() const { return outputs_valid_; }

 private:
  void RequestState(std::uint16_t control);
  void SetState(ethercat::AlState s);
  void RefreshReadOnly();
  void FillSiiData();
  void LoadMailboxIn();
  void RepeatMailbox();
  bool Overlaps(std::uint32_t a, std::uint32_t n, std::uint32_t b, std::uint32_t m) const {
    return a < b + m && b < a + n;
  }
  /// DC local time when the current frame passes port 0 (advances the local clock to then).
  std::int64_t LocalTime();
  /// The time control loop for a write of the system time (`received`, `bytes` ≥ 4 of it).
  void TimeControl(std::uint64_t received, std::size_t bytes);
  bool InProcessDataSm(std::uint32_t address) const;
  static bool InDcRange(std::uint32_t address) { return address >= 0x0900 && address < 0x0A00; }

  EscIdentity identity_;
  std::uint8_t port_descriptor_ = 0;  // 0x0007, 2 bits per port
  int output_sm_ = 2;                 // the outputs SM (watchdog, outputs valid)
  EscPorts ports_;
  std::vector<std::uint8_t> mem_;
  std::vector<std::uint16_t> sii_;
  ethercat::AlState state_ = ethercat::AlState::kInit;
  bool error_ = false;
  std::uint16_t code_ = 0;
  std::int64_t now_ns_ = 0;
  bool mbx_in_full_ = false;
  std::deque<std::vector<std::uint8_t>> mbx_pending_;
  std::vector<std::uint8_t> mbx_in_current_;  // the message in SM1
  std::vector<std::uint8_t> mbx_last_read_;   // the last message the master read from SM1
  bool repeat_request_ = false;               // 0x080E bit 1 as last written
  std::uint8_t sm_pdi_control_[4] = {};       // 0x0807 + 8n, read-only for the master
  bool outputs_valid_ = false;
  std::int64_t last_output_write_ns_ = 0;
  // DC local clock: local_ns_ at chain time chain_ref_ns_, running at 1 + drift_ − the loop's
  // learnt correction speed_diff_, minus what is left of the measured difference (pending_ns_).
  double drift_ = 0.0;
  double local_ns_ = 0.0;
  std::int64_t chain_ref_ns_ = 0;
  double speed_diff_ = 0.0;
  double pending_ns_ = 0.0;
  double filtered_diff_ns_ = 0.0;
};

}  // namespace inkcell::ecat_sim
