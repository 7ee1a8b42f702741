// inkcell's own EtherCAT master: implements EthercatBus over a FrameTransport (a raw socket on
// a network interface, or the in-memory link in tests) with the datagram sequence SOEM uses:
// INIT with acknowledge, slave count by BRD, station addresses by APWR, the SII header and
// categories (sii.h) through the EEPROM interface, DC propagation delays and offsets (dc.h),
// static drift compensation (ARMW of 0x0910), mailbox SMs, CoE SDOs, SM2/SM3 + FMMU0/FMMU1 for
// one logical image, SM watchdogs, DC SYNC0 from the device's AssignActivate in the reference
// clock's time base, AL control/status, and per cycle one frame: FRMW of the reference clock's
// system time (every DC slave's time control loop follows it), LRW, BRD of the AL status.
//
//   INKCELL_ASSIGN_OR_RETURN(std::unique_ptr<FrameTransport> t, OpenRawSocket("eth1"));
//   Master master(*t);
//   INKCELL_ASSIGN_OR_RETURN(std::vector<SlaveInfo> slaves, master.Scan());
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/time/time.h"
#include "services/motion/ethercat/bus.h"
#include "services/motion/ethercat/clock.h"
#include "services/motion/ethercat/datagram_link.h"
#include "services/motion/ethercat/sdo_client.h"
#include "services/motion/ethercat/transport.h"

namespace inkcell::ethercat {

struct MasterOptions {
  absl::Duration frame_timeout = absl::Milliseconds(20);   ///< config frames, per attempt
  int retries = 3;                                         ///< resends of a lost config frame
  std::uint16_t first_station = 0x1001;                    ///< station address of chain position 0
  std::uint32_t logical_start = 0x00010000;                ///< logical address of the process image
  absl::Duration cycle_timeout = absl::Microseconds(900);  ///< wait for a cyclic reply
  absl::Duration sii_timeout = absl::Milliseconds(100);    ///< one EEPROM read
  /// DC start time ahead of the reference clock's system time when SYNC0 is configured.
  absl::Duration sync0_start_delay = absl::Milliseconds(20);
  /// Static drift compensation in Scan(): frames of one ARMW of 0x0910 (the reference clock's
  /// system time read and written to every other DC slave) that let the slaves' time control
  /// loops lock before the cyclic frames take over (ETG.1020's ~15 000); 0 = none.
  int dc_drift_compensation_frames = 15000;
  /// Process-data watchdog (0x0420, with 0x0400 = 2498: 100 µs steps of the 25 MHz ESC clock)
  /// of every slave whose output SM enables its watchdog: outputs not written for this long take
  /// the slave to SAFE-OP with AL status code 0x001B. 100 µs..6.5 s.
  absl::Duration sm_watchdog = absl::Milliseconds(100);
  bool read_al_status_each_cycle = true;  ///< BRD 0x0130 in every cyclic frame
  int max_slaves = 256;
  /// The most SII words read per slave (header + categories); the EEPROM size caps it too.
  int max_sii_words = 4096;
  SdoClientOptions sdo;
  /// Time of the reply timeouts and of the SII/mailbox polls; nullptr = CLOCK_MONOTONIC. Must
  /// be the clock the transport runs on (see ecat_sim::InProcessBus::clock()).
  Clock* clock = nullptr;
  /// OK or INVALID_ARGUMENT naming the field and its value.
  absl::Status Validate() const;
};

class Master final : public EthercatBus {
 public:
  /// `transport` (and options.clock) must outlive the master.
  explicit Master(FrameTransport& transport, MasterOptions options = {});

  absl::StatusOr<std::vector<SlaveInfo>> Scan() override;
  const std::vector<SlaveInfo>& slaves() const override { return slaves_; }
  absl::Status SdoDownload(int slave, std::uint16_t index, std::uint8_t subindex,
                           std::span<const std::uint8_t> data, bool segmented = false) override;
  absl::StatusOr<std::vector<std::uint8_t>> SdoUpload(int slave, std::uint16_t index,
                                                      std::uint8_t subindex) override;
  absl::StatusOr<ProcessImageLayout> ConfigureProcessImage(
      std::span<const SlaveProcessData> slaves) override;
  absl::Status ConfigureSync0(int slave, const DcSyncSettings& settings) override;
  absl::Status RequestState(int slave, AlState state, bool ack = false) override;
  absl::StatusOr<SlaveState> ReadState(int slave) override;
  absl::StatusOr<CycleResult> Exchange(std::span<const std::uint8_t> outputs,
                                       std::span<std::uint8_t> inputs) override;
  std::uint16_t ExpectedWkc() const override { return layout_.expected_wkc; }
  void SetCycleTimeout(absl::Duration timeout) override { options_.cycle_timeout = timeout; }
  std::string StatsText() const override;

  const LinkStats& link_stats() const { return link_.stats(); }
  /// The system time difference (0x092C, signed ns: local copy − received) of every slave, 0
  /// for the reference and slaves without DC: how well the time control loops follow.
  absl::StatusOr<std::vector<std::int64_t>> ReadDcTimeDifferences();

 private:
  absl::StatusOr<std::uint32_t> ReadSii(const SlaveInfo& s, std::uint16_t word);
  absl::StatusOr<SiiInfo> ReadSiiInfo(const SlaveInfo& s);
  absl::Status MeasureDc();
  absl::Status CompensateDrift();
  absl::Status CheckSlave(int slave) const;
  std::string Name(int slave) const;

  MasterOptions options_;
  DatagramLink link_;
  std::vector<SlaveInfo> slaves_;
  std::vector<std::unique_ptr<SdoClient>> sdo_;
  ProcessImageLayout layout_;
  Frame cycle_frame_;       // [FRMW 0x0910] LRW [BRD 0x0130], preallocated by ConfigureProcessImage
  int reference_ = -1;      // chain position of the reference clock, -1: no DC slave
  std::size_t lrw_at_ = 0;  // the LRW's place in cycle_frame_
};

}  // namespace inkcell::ethercat
