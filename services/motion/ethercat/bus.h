// The boundary between the cell's execution logic (bring-up sequence, CiA 402, the cyclic
// executor) and an EtherCAT master. inkcell's own master (master.h, over a FrameTransport)
// implements it; a production build could implement it with another master (e.g. SOEM's
// ecx_* calls: ecx_config_init + ecx_configdc → Scan (SII categories, DC delays),
// ecx_SDOread/SDOwrite → SdoUpload/SdoDownload, ecx_config_map_group → ConfigureProcessImage,
// ecx_dcsync0 → ConfigureSync0, ecx_writestate/ecx_statecheck → RequestState/ReadState,
// send/receive_processdata → Exchange).
//
//   INKCELL_ASSIGN_OR_RETURN(std::vector<SlaveInfo> slaves, bus.Scan());
//   INKCELL_RETURN_IF_ERROR(bus.RequestState(kAllSlaves, AlState::kPreOp));
//   INKCELL_RETURN_IF_ERROR(bus.SdoDownload(0, 0x6060, 0, std::vector<std::uint8_t>{8}));
//   INKCELL_ASSIGN_OR_RETURN(ProcessImageLayout pi, bus.ConfigureProcessImage(requests));
//   INKCELL_ASSIGN_OR_RETURN(CycleResult r, bus.Exchange(outputs, inputs));  // every cycle
//   if (r.wkc != bus.ExpectedWkc()) { /* stop */ }
//
// Slaves are numbered by chain position from 0; messages name them 1-based with their station
// address ("slave 3 (0x1003)").
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "services/motion/ethercat/registers.h"
#include "services/motion/ethercat/sii.h"

namespace inkcell::ethercat {

/// Vendor id, product code and revision from the slave's SII.
struct SlaveIdentity {
  std::uint32_t vendor = 0;
  std::uint32_t product = 0;
  std::uint32_t revision = 0;
  bool operator==(const SlaveIdentity&) const = default;
};

/// What a scan learns about one slave. The mailbox layout comes from the SII's SyncM category
/// (the header's standard mailbox words when it has none).
struct SlaveInfo {
  int position = 0;           ///< chain position, 0-based
  std::uint16_t station = 0;  ///< configured station address
  SlaveIdentity identity;
  std::uint16_t mailbox_protocols = 0;  ///< SII word 0x1C (bit 2 = CoE)
  std::uint16_t mailbox_out_start = 0;  ///< SM0 (master → slave) physical start
  std::uint16_t mailbox_out_bytes = 0;  ///< 0 = no mailbox
  std::uint16_t mailbox_in_start = 0;   ///< SM1 (slave → master)
  std::uint16_t mailbox_in_bytes = 0;
  bool dc_supported = false;  ///< ESC register 0x0008 bit 2
  /// DC slaves after Scan(): the first is the reference clock; the propagation delay from it
  /// (written to 0x0928) and the system time offset (0x0920) from the receive-time latches.
  bool dc_reference = false;
  std::int64_t dc_delay_ns = 0;
  std::int64_t dc_offset_ns = 0;
  /// System time difference (0x092C, signed: local copy − received) after the static drift
  /// compensation; 0 for the reference and for slaves without DC.
  std::int64_t dc_time_difference_ns = 0;
  SiiInfo sii;  ///< the SII header and categories as read (sii.h)
  bool has_coe() const { return (mailbox_protocols & 0x0004) != 0 && mailbox_out_bytes > 0; }
};

/// Process data of one slave: its output and input SM physical windows (SM2/SM3 with FMMU0/1
/// by default; the SII says which on other devices, e.g. SM0/SM1 on a terminal without mailbox).
struct SlaveProcessData {
  int slave = 0;
  std::uint16_t output_start = 0;  ///< output SM physical start
  std::uint16_t output_bytes = 0;  ///< 0 = no outputs
  std::uint16_t input_start = 0;   ///< input SM physical start
  std::uint16_t input_bytes = 0;   ///< 0 = no inputs
  int output_sm = 2;
  int input_sm = 3;
  std::uint8_t output_control = sm::kOutputs;  ///< SM control byte (0x0804 + 8n)
  std::uint8_t input_control = sm::kInputs;
  int output_fmmu = 0;
  int input_fmmu = 1;
};

/// Where each slave's data sits in the one logical process image: all outputs in chain order,
/// then all inputs in chain order.
struct ProcessImageLayout {
  struct Slave {
    int slave = 0;
    std::size_t output_offset = 0;  ///< byte offset in the output image
    std::size_t output_bytes = 0;
    std::size_t input_offset = 0;  ///< byte offset in the input image
    std::size_t input_bytes = 0;
  };
  std::uint32_t logical_start = 0x00010000;  ///< logical address of the first output byte
  std::size_t output_bytes = 0;              ///< size of the output image
  std::size_t input_bytes = 0;               ///< size of the input image
  std::vector<Slave> slaves;                 ///< in chain order
  std::uint16_t expected_wkc = 0;            ///< LRW in OP: 2 per output slave + 1 per input
};

/// SYNC0 (and SYNC1) of one slave, as the DC operation mode of its ESI/SII gives them.
struct DcSyncSettings {
  std::uint32_t cycle_ns = 1'000'000;  ///< SYNC0 cycle (0x09A0), ns
  std::int32_t shift_ns = 0;           ///< SYNC0 start against the cycle boundary, ns
  /// AssignActivate of the operation mode: low byte → 0x0980, high byte → 0x0981 (0x0300:
  /// cyclic unit + SYNC0; 0x0700: + SYNC1).
  std::uint16_t assign_activate = 0x0300;
  std::uint32_t sync1_cycle_ns = 0;  ///< 0x09A4, written when AssignActivate enables SYNC1
};

/// AL state of one slave as read from 0x0130/0x0134.
struct SlaveState {
  AlState state = AlState::kNone;
  bool error = false;         ///< AL status bit 4
  std::uint16_t al_code = 0;  ///< AL status code (0x0134)
};

/// One cyclic exchange.
struct CycleResult {
  std::uint16_t wkc = 0;  ///< the LRW's working counter
  /// Bitwise OR of every slave's AL status register (a broadcast read in the same frame):
  /// 0x0008 when all are in OP without error. Valid only when al_status_read.
  std::uint16_t al_status = 0;
  std::uint16_t al_status_wkc = 0;  ///< slaves that answered the AL status read
  bool al_status_read = false;
};

/// "All slaves" for RequestState.
inline constexpr int kAllSlaves = -1;

/// An EtherCAT master as the cell needs it. Not thread-safe: one thread drives the bus.
class EthercatBus {
 public:
  virtual ~EthercatBus() = default;

  /// Resets the bus to INIT (with error acknowledge), counts the slaves, assigns station
  /// addresses, reads each slave's SII (identity, mailbox layout, categories), configures the
  /// mailbox sync managers, measures the DC propagation delays (0x0928/0x0920 written) and
  /// lets every DC slave's time control loop lock onto the reference clock (static drift
  /// compensation); from then on every cyclic frame distributes the reference clock.
  /// UNAVAILABLE when no slave answers or the link fails.
  virtual absl::StatusOr<std::vector<SlaveInfo>> Scan() = 0;
  /// Slaves found by the last Scan().
  virtual const std::vector<SlaveInfo>& slaves() const = 0;

  /// CoE SDO download (write) of `data` to index:subindex of `slave`. Expedited for ≤ 4 bytes
  /// unless `segmented`; otherwise a normal transfer followed by segments. An SDO abort is
  /// FAILED_PRECONDITION naming the slave, the object, the abort code and its text;
  /// DEADLINE_EXCEEDED when the slave does not answer in time.
  virtual absl::Status SdoDownload(int slave, std::uint16_t index, std::uint8_t subindex,
                                   std::span<const std::uint8_t> data, bool segmented = false) = 0;
  /// CoE SDO upload (read); expedited or segmented as the slave answers. Errors as SdoDownload.
  virtual absl::StatusOr<std::vector<std::uint8_t>> SdoUpload(int slave, std::uint16_t index,
                                                              std::uint8_t subindex) = 0;

  /// Programs SM2/SM3 and FMMU0 (outputs, write) / FMMU1 (inputs, read) of each slave in
  /// `slaves` for one logical process image, and the SM watchdog (0x0400/0x0420) of slaves
  /// whose output SM has its watchdog enabled, and returns the layout. Resets the expected WKC.
  virtual absl::StatusOr<ProcessImageLayout> ConfigureProcessImage(
      std::span<const SlaveProcessData> slaves) = 0;

  /// Distributed clocks for `slave`: SYNC0 every `settings.cycle_ns` from a cycle boundary a
  /// little ahead of the reference clock's system time (the time base every DC slave follows),
  /// shifted by `shift_ns`, activated with the device's AssignActivate (0x0980/0x0981).
  /// INVALID_ARGUMENT for a zero cycle or an AssignActivate without cyclic unit + SYNC0.
  virtual absl::Status ConfigureSync0(int slave, const DcSyncSettings& settings) = 0;

  /// Writes the AL control register of `slave` (or of all with kAllSlaves). `ack` sets the
  /// error acknowledge bit. Does not wait.
  virtual absl::Status RequestState(int slave, AlState state, bool ack = false) = 0;
  /// Reads the AL status and AL status code of `slave`.
  virtual absl::StatusOr<SlaveState> ReadState(int slave) = 0;

  /// One cycle: sends `outputs` (the output image) and fills `inputs` (the input image) from
  /// one LRW, plus a broadcast read of the AL status in the same frame. One attempt, no retry.
  /// DEADLINE_EXCEEDED for a lost or late reply (within the cycle timeout), UNAVAILABLE for a
  /// link error; the working counter is returned, not checked. Does not allocate once warm.
  virtual absl::StatusOr<CycleResult> Exchange(std::span<const std::uint8_t> outputs,
                                               std::span<std::uint8_t> inputs) = 0;
  /// The LRW working counter when every slave is in OP (from the last ConfigureProcessImage).
  virtual std::uint16_t ExpectedWkc() const = 0;
  /// How long Exchange() waits for the reply.
  virtual void SetCycleTimeout(absl::Duration timeout) = 0;
  /// Frames sent, replies, timeouts, stale replies (diagnostics).
  virtual std::string StatsText() const = 0;
};

}  // namespace inkcell::ethercat
