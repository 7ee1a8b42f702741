#include "services/motion/ethercat/master.h"

#include <algorithm>
#include <array>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/status_macros.h"
#include "services/motion/ethercat/dc.h"

namespace inkcell::ethercat {

namespace {

std::array<std::uint8_t, 2> U16Bytes(std::uint16_t v) {
  return {static_cast<std::uint8_t>(v), static_cast<std::uint8_t>(v >> 8)};
}

// An SM register block: start, length, control, status, activate, PDI control.
std::array<std::uint8_t, 8> SmBlock(std::uint16_t start, std::uint16_t len, std::uint8_t ctrl) {
  std::array<std::uint8_t, 8> b{};
  PutU16(b.data(), start);
  PutU16(b.data() + 2, len);
  b[4] = ctrl;
  b[6] = 0x01;  // activate
  return b;
}

// An FMMU register block: logical start, length, start/end bit, physical start, bit, type,
// activate.
std::array<std::uint8_t, 16> FmmuBlock(std::uint32_t logical, std::uint16_t len,
                                       std::uint16_t physical, std::uint8_t type) {
  std::array<std::uint8_t, 16> b{};
  PutU32(b.data(), logical);
  PutU16(b.data() + 4, len);
  b[6] = 0;  // logical start bit
  b[7] = 7;  // logical end bit
  PutU16(b.data() + 8, physical);
  b[10] = 0;
  b[11] = type;  // 1 read (inputs), 2 write (outputs)
  b[12] = 0x01;  // activate
  return b;
}

}  // namespace

absl::Status MasterOptions::Validate() const {
  if (frame_timeout <= absl::ZeroDuration()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "master.frame_timeout: ", absl::FormatDuration(frame_timeout), " must be positive"));
  }
  if (retries < 0 || retries > 100) {
    return absl::InvalidArgumentError(
        absl::StrCat("master.retries: ", retries, " is outside [0, 100]"));
  }
  if (cycle_timeout <= absl::ZeroDuration()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "master.cycle_timeout: ", absl::FormatDuration(cycle_timeout), " must be positive"));
  }
  if (first_station == 0) {
    return absl::InvalidArgumentError("master.first_station: 0 is not a station address");
  }
  if (max_slaves < 1 || max_slaves > 4096) {
    return absl::InvalidArgumentError(
        absl::StrCat("master.max_slaves: ", max_slaves, " is outside [1, 4096]"));
  }
  if (dc_drift_compensation_frames < 0 || dc_drift_compensation_frames > 100000) {
    return absl::InvalidArgumentError(
        absl::StrCat("master.dc_drift_compensation_frames: ", dc_drift_compensation_frames,
                     " is outside [0, 100000]"));
  }
  if (sm_watchdog < absl::Microseconds(100) || sm_watchdog > absl::Microseconds(6'553'500)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "master.sm_watchdog: ", absl::FormatDuration(sm_watchdog), " is outside [100us, 6.5535s]"));
  }
  if (max_sii_words < 64 || max_sii_words > 65536) {
    return absl::InvalidArgumentError(
        absl::StrCat("master.max_sii_words: ", max_sii_words, " is outside [64, 65536]"));
  }
  return sdo.Validate();
}

Master::Master(FrameTransport& transport, MasterOptions options)
    : options_(options),
      link_(transport, options.clock != nullptr ? *options.clock : DefaultMonotonicClock()) {
  link_.set_timeout(options_.frame_timeout);
}

std::string Master::Name(int slave) const {
  if (slave >= 0 && slave < static_cast<int>(slaves_.size())) {
    return SlaveName(slave, slaves_[slave].station);
  }
  return absl::StrCat("slave ", slave + 1);
}

absl::Status Master::CheckSlave(int slave) const {
  if (slave < 0 || slave >= static_cast<int>(slaves_.size())) {
    return absl::InvalidArgumentError(absl::StrCat("slave: ", slave + 1, " is not on the bus (",
                                                   slaves_.size(), " slaves scanned)"));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::uint32_t> Master::ReadSii(const SlaveInfo& s, std::uint16_t word) {
  const std::string what =
      absl::StrFormat("%s SII word 0x%04x", SlaveName(s.position, s.station), word);
  // Control, address and data in one read (0x0502..0x050B): once not busy, the data is there.
  std::array<std::uint8_t, 10> ctrl{};
  auto read_ctrl = [&]() -> absl::Status {
    INKCELL_ASSIGN_OR_RETURN(std::uint16_t wkc,
                             link_.Read(Command::kFprd, Address(s.station, reg::kSiiControl), ctrl,
                                        options_.retries, what));
    return CheckWkc(wkc, 1, what);
  };
  auto wait_idle = [&]() -> absl::Status {
    Clock& clock = link_.clock();
    const std::int64_t deadline_ns = clock.NowNs() + absl::ToInt64Nanoseconds(options_.sii_timeout);
    while (true) {
      INKCELL_RETURN_IF_ERROR(read_ctrl());
      if ((GetU16(ctrl.data()) & sii::kControlBusy) == 0) return absl::OkStatus();
      if (clock.NowNs() >= deadline_ns) {
        return absl::DeadlineExceededError(absl::StrCat(
            what, ": EEPROM busy for more than ", absl::FormatDuration(options_.sii_timeout)));
      }
      clock.SleepForNs(50'000);
    }
  };
  INKCELL_RETURN_IF_ERROR(wait_idle());
  // The SOEM way: command, word address and 0 in one write to 0x0502..0x0507.
  std::array<std::uint8_t, 6> cmd{};
  PutU16(cmd.data(), sii::kControlRead);
  PutU16(cmd.data() + 2, word);
  INKCELL_ASSIGN_OR_RETURN(std::uint16_t wkc,
                           link_.Write(Command::kFpwr, Address(s.station, reg::kSiiControl), cmd,
                                       options_.retries, what));
  INKCELL_RETURN_IF_ERROR(CheckWkc(wkc, 1, what));
  INKCELL_RETURN_IF_ERROR(wait_idle());
  const std::uint16_t c = GetU16(ctrl.data());
  if (c & 0x6000) {  // bit 13 acknowledge/command error, bit 14 write-enable error
    return absl::UnavailableError(
        absl::StrCat(what, ": EEPROM error, SII control 0x", absl::Hex(c, absl::kZeroPad4)));
  }
  if (GetU16(ctrl.data() + 2) != word) {
    return absl::UnavailableError(
        absl::StrFormat("%s: the EEPROM answered word 0x%04x", what, GetU16(ctrl.data() + 2)));
  }
  return GetU32(ctrl.data() + (reg::kSiiData - reg::kSiiControl));
}

absl::StatusOr<SiiInfo> Master::ReadSiiInfo(const SlaveInfo& s) {
  // The header words the master uses, then the category chain as far as it goes (never past
  // the EEPROM size the header states, nor options.max_sii_words).
  std::vector<std::uint16_t> words(kSiiHeaderWords, 0);
  auto read_pair = [&](std::size_t at) -> absl::Status {
    INKCELL_ASSIGN_OR_RETURN(std::uint32_t v, ReadSii(s, static_cast<std::uint16_t>(at)));
    if (words.size() < at + 2) words.resize(at + 2, 0);
    words[at] = static_cast<std::uint16_t>(v);
    words[at + 1] = static_cast<std::uint16_t>(v >> 16);
    return absl::OkStatus();
  };
  for (std::size_t at = sii::kVendorId; at <= sii::kMailboxProtocols; at += 2) {
    INKCELL_RETURN_IF_ERROR(read_pair(at));
  }
  INKCELL_RETURN_IF_ERROR(read_pair(kSiiSizeWord));
  const std::size_t eeprom_words = (static_cast<std::size_t>(words[kSiiSizeWord]) + 1) * 64;
  const std::size_t limit =
      std::min(eeprom_words, static_cast<std::size_t>(options_.max_sii_words));
  words.resize(kSiiHeaderWords);
  while (true) {
    absl::StatusOr<std::size_t> end = SiiChainEnd(words, limit);
    if (!end.ok()) {
      return absl::FailedPreconditionError(
          absl::StrCat(SlaveName(s.position, s.station), ": ", end.status().message()));
    }
    if (*end < words.size()) break;
    while (words.size() < *end) INKCELL_RETURN_IF_ERROR(read_pair(words.size()));
  }
  absl::StatusOr<SiiInfo> info = ParseSii(words);
  if (!info.ok()) {
    return absl::FailedPreconditionError(
        absl::StrCat(SlaveName(s.position, s.station), ": ", info.status().message()));
  }
  return info;
}

absl::StatusOr<std::vector<SlaveInfo>> Master::Scan() {
  INKCELL_RETURN_IF_ERROR(options_.Validate());
  slaves_.clear();
  sdo_.clear();
  layout_ = {};
  reference_ = -1;
  cycle_frame_.datagrams.clear();
  const int r = options_.retries;
  // 1. Every slave to INIT, acknowledging errors.
  INKCELL_RETURN_IF_ERROR(
      link_
          .Write(Command::kBwr, Address(0, reg::kAlControl),
                 U16Bytes(static_cast<std::uint16_t>(AlState::kInit) | kAlErrorBit), r,
                 "INIT request (BWR 0x0120)")
          .status());
  // 2. Count: every slave increments the working counter of a broadcast read.
  std::array<std::uint8_t, 2> type{};
  INKCELL_ASSIGN_OR_RETURN(std::uint16_t count, link_.Read(Command::kBrd, Address(0, reg::kType),
                                                           type, r, "slave count (BRD 0x0000)"));
  if (count == 0) {
    return absl::UnavailableError(
        absl::StrCat("no EtherCAT slave answered on ", link_.transport().Name()));
  }
  if (count > options_.max_slaves) {
    return absl::UnavailableError(
        absl::StrCat(count, " slaves answered, more than the ", options_.max_slaves, " allowed"));
  }
  // 3. Resets: FMMUs, SMs, DC activation; the EEPROM to the master.
  const std::vector<std::uint8_t> zeros(64, 0);
  INKCELL_RETURN_IF_ERROR(link_
                              .Write(Command::kBwr, Address(0, reg::kFmmu0),
                                     std::span(zeros).first(48), r, "FMMU reset")
                              .status());
  INKCELL_RETURN_IF_ERROR(
      link_.Write(Command::kBwr, Address(0, reg::kSm0), std::span(zeros).first(32), r, "SM reset")
          .status());
  INKCELL_RETURN_IF_ERROR(link_
                              .Write(Command::kBwr, Address(0, reg::kDcActivation),
                                     std::span(zeros).first(1), r, "DC reset")
                              .status());
  INKCELL_RETURN_IF_ERROR(link_
                              .Write(Command::kBwr, Address(0, reg::kSiiConfig),
                                     std::span(zeros).first(2), r, "EEPROM to master")
                              .status());
  // 4. Station addresses by position.
  for (int i = 0; i < count; ++i) {
    SlaveInfo s;
    s.position = i;
    s.station = static_cast<std::uint16_t>(options_.first_station + i);
    const std::string what = absl::StrCat("station address of ", SlaveName(i, s.station));
    INKCELL_ASSIGN_OR_RETURN(
        std::uint16_t wkc,
        link_.Write(Command::kApwr, Address(AutoIncrementAdp(i), reg::kStationAddress),
                    U16Bytes(s.station), r, what));
    INKCELL_RETURN_IF_ERROR(CheckWkc(wkc, 1, what));
    slaves_.push_back(s);
  }
  // 5. Identity, mailbox layout, sync managers, PDOs and DC modes from the SII; DC support
  // from the ESC features.
  for (SlaveInfo& s : slaves_) {
    INKCELL_ASSIGN_OR_RETURN(s.sii, ReadSiiInfo(s));
    s.identity = {s.sii.vendor, s.sii.product, s.sii.revision};
    s.mailbox_protocols = s.sii.mailbox_protocols;
    const SiiSyncManager* mo = s.sii.FindSm(SiiSmType::kMailboxOut);
    const SiiSyncManager* mi = s.sii.FindSm(SiiSmType::kMailboxIn);
    std::uint8_t out_control = sm::kMailboxOut;
    std::uint8_t in_control = sm::kMailboxIn;
    if (mo != nullptr && mi != nullptr) {
      s.mailbox_out_start = mo->start;
      s.mailbox_out_bytes = mo->length;
      s.mailbox_in_start = mi->start;
      s.mailbox_in_bytes = mi->length;
      out_control = mo->control;
      in_control = mi->control;
    } else if (s.sii.sync_managers.empty()) {  // no SyncM category: the header's mailbox words
      s.mailbox_out_start = s.sii.rx_mailbox_start;
      s.mailbox_out_bytes = s.sii.rx_mailbox_bytes;
      s.mailbox_in_start = s.sii.tx_mailbox_start;
      s.mailbox_in_bytes = s.sii.tx_mailbox_bytes;
    }
    std::array<std::uint8_t, 2> features{};
    const std::string what = absl::StrCat(SlaveName(s.position, s.station), " ESC features");
    INKCELL_ASSIGN_OR_RETURN(
        std::uint16_t wkc,
        link_.Read(Command::kFprd, Address(s.station, reg::kFeatures), features, r, what));
    INKCELL_RETURN_IF_ERROR(CheckWkc(wkc, 1, what));
    s.dc_supported = (GetU16(features.data()) & 0x0004) != 0;
    // 6. Mailbox sync managers (SM0/SM1, as ETG.1000 fixes them for mailboxes).
    if (s.mailbox_protocols != 0 && s.mailbox_out_bytes > 0 && s.mailbox_in_bytes > 0) {
      if (s.mailbox_out_bytes < 16 || s.mailbox_in_bytes < 16) {
        return absl::FailedPreconditionError(
            absl::StrCat(SlaveName(s.position, s.station), ": mailbox of ", s.mailbox_out_bytes,
                         "/", s.mailbox_in_bytes, " bytes is too small for CoE"));
      }
      std::array<std::uint8_t, 16> sms{};
      const auto sm0 = SmBlock(s.mailbox_out_start, s.mailbox_out_bytes, out_control);
      const auto sm1 = SmBlock(s.mailbox_in_start, s.mailbox_in_bytes, in_control);
      std::copy(sm0.begin(), sm0.end(), sms.begin());
      std::copy(sm1.begin(), sm1.end(), sms.begin() + 8);
      const std::string w = absl::StrCat(SlaveName(s.position, s.station), " mailbox SM0/SM1");
      INKCELL_ASSIGN_OR_RETURN(
          wkc, link_.Write(Command::kFpwr, Address(s.station, reg::Sm(0)), sms, r, w));
      INKCELL_RETURN_IF_ERROR(CheckWkc(wkc, 1, w));
    }
    sdo_.push_back(s.has_coe() ? std::make_unique<SdoClient>(link_, s, options_.sdo) : nullptr);
  }
  INKCELL_RETURN_IF_ERROR(MeasureDc());
  INKCELL_RETURN_IF_ERROR(CompensateDrift());
  return slaves_;
}

absl::Status Master::CompensateDrift() {
  if (reference_ < 0) return absl::OkStatus();
  const int r = options_.retries;
  // A fresh start of every time control loop (a write of the speed counter start resets the
  // learnt drift), then the reference clock's time to all others, frame after frame.
  INKCELL_RETURN_IF_ERROR(link_
                              .Write(Command::kBwr, Address(0, reg::kDcSpeedCounterStart),
                                     U16Bytes(0x1000), r, "DC speed counter reset (BWR 0x0930)")
                              .status());
  Frame f;
  Datagram& d = f.datagrams.emplace_back();
  d.command = Command::kArmw;
  // A lost frame is one write less, not an error (no retry); a link that loses most is.
  const int n = options_.dc_drift_compensation_frames;
  int lost = 0;
  for (int k = 0; k < n; ++k) {
    d.SetPhysical(AutoIncrementAdp(reference_), reg::kDcSystemTime);
    d.data.assign(8, 0);
    absl::Status st = link_.Transact(f, options_.frame_timeout, "DC drift compensation (ARMW)");
    if (absl::IsDeadlineExceeded(st)) {
      if (++lost > n / 2) {
        return absl::UnavailableError(
            absl::StrCat("DC drift compensation: ", lost, " of ", k + 1, " frames lost"));
      }
    } else if (!st.ok()) {
      return st;
    }
  }
  INKCELL_ASSIGN_OR_RETURN(std::vector<std::int64_t> diff, ReadDcTimeDifferences());
  for (SlaveInfo& s : slaves_) s.dc_time_difference_ns = diff[s.position];
  return absl::OkStatus();
}

absl::StatusOr<std::vector<std::int64_t>> Master::ReadDcTimeDifferences() {
  std::vector<std::int64_t> out(slaves_.size(), 0);
  for (const SlaveInfo& s : slaves_) {
    if (!s.dc_supported || s.dc_reference) continue;
    const std::string what = absl::StrCat(Name(s.position), " DC system time difference");
    std::array<std::uint8_t, 4> b{};
    INKCELL_ASSIGN_OR_RETURN(
        std::uint16_t wkc,
        link_.Read(Command::kFprd, Address(s.station, reg::kDcSystemTimeDifference), b,
                   options_.retries, what));
    INKCELL_RETURN_IF_ERROR(CheckWkc(wkc, 1, what));
    const std::uint32_t v = GetU32(b.data());
    const auto magnitude = static_cast<std::int64_t>(v & 0x7FFFFFFF);
    out[s.position] = (v & 0x80000000u) ? -magnitude : magnitude;
  }
  return out;
}

absl::Status Master::MeasureDc() {
  const int r = options_.retries;
  std::vector<int> dc;
  for (const SlaveInfo& s : slaves_) {
    if (s.dc_supported) dc.push_back(s.position);
  }
  if (dc.empty()) return absl::OkStatus();
  // One broadcast write latches every ESC's receive times as the frame passes.
  const std::array<std::uint8_t, 4> zero{};
  INKCELL_RETURN_IF_ERROR(
      link_.Write(Command::kBwr, Address(0, reg::kDcReceiveTime), zero, r, "DC latch (BWR 0x0900)")
          .status());
  // The latches and DL status of every DC slave, in as few frames as fit.
  std::vector<DcLatch> latches(slaves_.size());
  constexpr std::size_t kPerFrame = 24;
  for (std::size_t first = 0; first < dc.size(); first += kPerFrame) {
    Frame f;
    const std::size_t n = std::min(kPerFrame, dc.size() - first);
    for (std::size_t k = 0; k < n; ++k) {
      const std::uint16_t st = slaves_[dc[first + k]].station;
      Datagram& t = f.datagrams.emplace_back();
      t.command = Command::kFprd;
      t.SetPhysical(st, reg::kDcReceiveTime);
      t.data.assign(0x20, 0);  // 0x0900..0x091F: ports 0..3, processing unit
      Datagram& d = f.datagrams.emplace_back();
      d.command = Command::kFprd;
      d.SetPhysical(st, reg::kDlStatus);
      d.data.assign(2, 0);
    }
    INKCELL_RETURN_IF_ERROR(
        link_.TransactWithRetries(f, options_.frame_timeout, r, "DC receive times"));
    for (std::size_t k = 0; k < n; ++k) {
      const int i = dc[first + k];
      const Datagram& t = f.datagrams[2 * k];
      const Datagram& d = f.datagrams[2 * k + 1];
      const std::string what = absl::StrCat(Name(i), " DC receive times");
      INKCELL_RETURN_IF_ERROR(CheckWkc(t.wkc, 1, what));
      INKCELL_RETURN_IF_ERROR(CheckWkc(d.wkc, 1, what));
      DcLatch& l = latches[i];
      l.dc = true;
      for (int p = 0; p < 4; ++p) l.port_ns[p] = GetU32(t.data.data() + 4 * p);
      l.unit_ns = GetU64(t.data.data() + 0x18);
      l.dl_status = GetU16(d.data.data());
    }
  }
  const std::vector<DcTiming> timing = ComputeDcTimings(latches);
  for (int i : dc) {
    SlaveInfo& s = slaves_[i];
    s.dc_reference = timing[i].reference;
    if (s.dc_reference) reference_ = i;
    s.dc_delay_ns = timing[i].delay_ns;
    s.dc_offset_ns = static_cast<std::int64_t>(timing[i].offset_ns);
    const std::string what = absl::StrCat(Name(i), " DC delay and offset");
    std::array<std::uint8_t, 8> offset{};
    PutU64(offset.data(), timing[i].offset_ns);
    INKCELL_ASSIGN_OR_RETURN(
        std::uint16_t wkc,
        link_.Write(Command::kFpwr, Address(s.station, reg::kDcSystemTimeOffset), offset, r, what));
    INKCELL_RETURN_IF_ERROR(CheckWkc(wkc, 1, what));
    std::array<std::uint8_t, 4> delay{};
    PutU32(delay.data(), static_cast<std::uint32_t>(timing[i].delay_ns));
    INKCELL_ASSIGN_OR_RETURN(
        wkc,
        link_.Write(Command::kFpwr, Address(s.station, reg::kDcSystemTimeDelay), delay, r, what));
    INKCELL_RETURN_IF_ERROR(CheckWkc(wkc, 1, what));
  }
  return absl::OkStatus();
}

absl::Status Master::SdoDownload(int slave, std::uint16_t index, std::uint8_t subindex,
                                 std::span<const std::uint8_t> data, bool segmented) {
  INKCELL_RETURN_IF_ERROR(CheckSlave(slave));
  if (!sdo_[slave]) {
    return absl::FailedPreconditionError(absl::StrCat(Name(slave), " has no CoE mailbox"));
  }
  return sdo_[slave]->Download(index, subindex, data, segmented);
}

absl::StatusOr<std::vector<std::uint8_t>> Master::SdoUpload(int slave, std::uint16_t index,
                                                            std::uint8_t subindex) {
  INKCELL_RETURN_IF_ERROR(CheckSlave(slave));
  if (!sdo_[slave]) {
    return absl::FailedPreconditionError(absl::StrCat(Name(slave), " has no CoE mailbox"));
  }
  return sdo_[slave]->Upload(index, subindex);
}

absl::StatusOr<ProcessImageLayout> Master::ConfigureProcessImage(
    std::span<const SlaveProcessData> requests) {
  ProcessImageLayout layout;
  layout.logical_start = options_.logical_start;
  for (const SlaveProcessData& p : requests) {
    INKCELL_RETURN_IF_ERROR(CheckSlave(p.slave));
    if (!layout.slaves.empty() && p.slave <= layout.slaves.back().slave) {
      return absl::InvalidArgumentError(
          absl::StrCat("process image: slaves must be given in chain order (", Name(p.slave),
                       " after ", Name(layout.slaves.back().slave), ")"));
    }
    ProcessImageLayout::Slave s;
    s.slave = p.slave;
    s.output_offset = layout.output_bytes;
    s.output_bytes = p.output_bytes;
    s.input_offset = layout.input_bytes;
    s.input_bytes = p.input_bytes;
    layout.output_bytes += p.output_bytes;
    layout.input_bytes += p.input_bytes;
    layout.expected_wkc = static_cast<std::uint16_t>(
        layout.expected_wkc + (p.output_bytes ? 2 : 0) + (p.input_bytes ? 1 : 0));
    layout.slaves.push_back(s);
  }
  const std::size_t total = layout.output_bytes + layout.input_bytes;
  if (total == 0 || total > kMaxDatagramData - 16) {
    return absl::InvalidArgumentError(
        absl::StrCat("process image: ", total, " bytes do not fit one LRW"));
  }
  for (std::size_t i = 0; i < requests.size(); ++i) {
    const SlaveProcessData& p = requests[i];
    const ProcessImageLayout::Slave& s = layout.slaves[i];
    const std::uint16_t station = slaves_[p.slave].station;
    const std::string name = Name(p.slave);
    const int r = options_.retries;
    if (p.output_bytes && (p.output_control & sm::kWatchdog)) {
      // 0x0400 = 2498: (2498 + 2) × 40 ns = 100 µs per step of 0x0420.
      const std::string what = absl::StrCat(name, " SM watchdog (0x0400/0x0420)");
      const auto steps = static_cast<std::uint16_t>(
          std::max<std::int64_t>(1, absl::ToInt64Microseconds(options_.sm_watchdog) / 100));
      INKCELL_ASSIGN_OR_RETURN(std::uint16_t wkc,
                               link_.Write(Command::kFpwr, Address(station, reg::kWatchdogDivider),
                                           U16Bytes(reg::kWatchdogDivider100us), r, what));
      INKCELL_RETURN_IF_ERROR(CheckWkc(wkc, 1, what));
      INKCELL_ASSIGN_OR_RETURN(
          wkc, link_.Write(Command::kFpwr, Address(station, reg::kWatchdogProcessData),
                           U16Bytes(steps), r, what));
      INKCELL_RETURN_IF_ERROR(CheckWkc(wkc, 1, what));
    }
    if (p.output_bytes) {
      const std::string what =
          absl::StrCat(name, " SM", p.output_sm, "/FMMU", p.output_fmmu, " (outputs)");
      INKCELL_ASSIGN_OR_RETURN(
          std::uint16_t wkc,
          link_.Write(Command::kFpwr, Address(station, reg::Sm(p.output_sm)),
                      SmBlock(p.output_start, p.output_bytes, p.output_control), r, what));
      INKCELL_RETURN_IF_ERROR(CheckWkc(wkc, 1, what));
      INKCELL_ASSIGN_OR_RETURN(
          wkc,
          link_.Write(Command::kFpwr, Address(station, reg::Fmmu(p.output_fmmu)),
                      FmmuBlock(static_cast<std::uint32_t>(layout.logical_start + s.output_offset),
                                p.output_bytes, p.output_start, 2),
                      r, what));
      INKCELL_RETURN_IF_ERROR(CheckWkc(wkc, 1, what));
    }
    if (p.input_bytes) {
      const std::string what =
          absl::StrCat(name, " SM", p.input_sm, "/FMMU", p.input_fmmu, " (inputs)");
      INKCELL_ASSIGN_OR_RETURN(
          std::uint16_t wkc,
          link_.Write(Command::kFpwr, Address(station, reg::Sm(p.input_sm)),
                      SmBlock(p.input_start, p.input_bytes, p.input_control), r, what));
      INKCELL_RETURN_IF_ERROR(CheckWkc(wkc, 1, what));
      INKCELL_ASSIGN_OR_RETURN(
          wkc,
          link_.Write(Command::kFpwr, Address(station, reg::Fmmu(p.input_fmmu)),
                      FmmuBlock(static_cast<std::uint32_t>(layout.logical_start +
                                                           layout.output_bytes + s.input_offset),
                                p.input_bytes, p.input_start, 1),
                      r, what));
      INKCELL_RETURN_IF_ERROR(CheckWkc(wkc, 1, what));
    }
  }
  // The cyclic frame: the reference clock's system time to every DC slave, LRW over the whole
  // image, then the AL status of every slave.
  cycle_frame_.datagrams.clear();
  if (reference_ >= 0) {
    Datagram& frmw = cycle_frame_.datagrams.emplace_back();
    frmw.command = Command::kFrmw;
    frmw.SetPhysical(slaves_[reference_].station, reg::kDcSystemTime);
    frmw.data.assign(8, 0);
  }
  lrw_at_ = cycle_frame_.datagrams.size();
  Datagram& lrw = cycle_frame_.datagrams.emplace_back();
  lrw.command = Command::kLrw;
  lrw.address = layout.logical_start;
  lrw.data.assign(total, 0);
  if (options_.read_al_status_each_cycle) {
    Datagram& brd = cycle_frame_.datagrams.emplace_back();
    brd.command = Command::kBrd;
    brd.SetPhysical(0, reg::kAlStatus);
    brd.data.assign(2, 0);
  }
  layout_ = layout;
  return layout;
}

absl::Status Master::ConfigureSync0(int slave, const DcSyncSettings& settings) {
  INKCELL_RETURN_IF_ERROR(CheckSlave(slave));
  if (settings.cycle_ns == 0) {
    return absl::InvalidArgumentError(absl::StrCat("sync0 cycle: 0 ns for ", Name(slave)));
  }
  const std::uint8_t activation = static_cast<std::uint8_t>(settings.assign_activate >> 8);
  if ((activation & 0x03) != 0x03) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: AssignActivate 0x%04x does not activate the cyclic unit and SYNC0",
                        Name(slave), settings.assign_activate));
  }
  if (reference_ < 0 || !slaves_[slave].dc_supported) {
    return absl::FailedPreconditionError(absl::StrCat(Name(slave), " has no distributed clock"));
  }
  const std::uint16_t st = slaves_[slave].station;
  const std::string what = absl::StrCat(Name(slave), " DC SYNC0");
  const int r = options_.retries;
  auto write = [&](std::uint16_t reg, std::span<const std::uint8_t> data) -> absl::Status {
    INKCELL_ASSIGN_OR_RETURN(std::uint16_t wkc,
                             link_.Write(Command::kFpwr, Address(st, reg), data, r, what));
    return CheckWkc(wkc, 1, what);
  };
  const std::array<std::uint8_t, 2> off{};
  INKCELL_RETURN_IF_ERROR(write(reg::kDcCyclicUnitControl, off));
  // The start time in the reference clock's time base, which every DC slave's system time
  // follows: a cycle boundary a little ahead, plus the shift.
  std::array<std::uint8_t, 8> t{};
  INKCELL_ASSIGN_OR_RETURN(
      std::uint16_t wkc,
      link_.Read(Command::kFprd, Address(slaves_[reference_].station, reg::kDcSystemTime), t, r,
                 absl::StrCat(what, ": reference clock")));
  INKCELL_RETURN_IF_ERROR(CheckWkc(wkc, 1, what));
  const std::uint64_t now = GetU64(t.data());
  const std::uint64_t ahead =
      static_cast<std::uint64_t>(absl::ToInt64Nanoseconds(options_.sync0_start_delay));
  const std::uint32_t cycle_ns = settings.cycle_ns;
  std::uint64_t start = ((now + ahead) / cycle_ns + 1) * cycle_ns;
  start = static_cast<std::uint64_t>(static_cast<std::int64_t>(start) + settings.shift_ns);
  std::array<std::uint8_t, 8> start_bytes{};
  PutU64(start_bytes.data(), start);
  INKCELL_RETURN_IF_ERROR(write(reg::kDcStartTime, start_bytes));
  std::array<std::uint8_t, 4> cycle{};
  PutU32(cycle.data(), cycle_ns);
  INKCELL_RETURN_IF_ERROR(write(reg::kDcSync0Cycle, cycle));
  if (activation & 0x04) {  // SYNC1
    PutU32(cycle.data(), settings.sync1_cycle_ns);
    INKCELL_RETURN_IF_ERROR(write(reg::kDcSync1Cycle, cycle));
  }
  // AssignActivate as ESI/SII give it: low byte 0x0980, high byte 0x0981.
  return write(reg::kDcCyclicUnitControl, U16Bytes(settings.assign_activate));
}

absl::Status Master::RequestState(int slave, AlState state, bool ack) {
  const auto value =
      static_cast<std::uint16_t>(static_cast<std::uint16_t>(state) | (ack ? kAlErrorBit : 0));
  if (slave == kAllSlaves) {
    const std::string what = absl::StrCat(AlStateName(state), " request to all slaves");
    INKCELL_ASSIGN_OR_RETURN(
        std::uint16_t wkc, link_.Write(Command::kBwr, Address(0, reg::kAlControl), U16Bytes(value),
                                       options_.retries, what));
    return CheckWkc(wkc, static_cast<std::uint16_t>(slaves_.size()), what);
  }
  INKCELL_RETURN_IF_ERROR(CheckSlave(slave));
  const std::string what = absl::StrCat(AlStateName(state), " request to ", Name(slave));
  INKCELL_ASSIGN_OR_RETURN(
      std::uint16_t wkc,
      link_.Write(Command::kFpwr, Address(slaves_[slave].station, reg::kAlControl), U16Bytes(value),
                  options_.retries, what));
  return CheckWkc(wkc, 1, what);
}

absl::StatusOr<SlaveState> Master::ReadState(int slave) {
  INKCELL_RETURN_IF_ERROR(CheckSlave(slave));
  const std::string what = absl::StrCat("AL status of ", Name(slave));
  std::array<std::uint8_t, 6> b{};
  INKCELL_ASSIGN_OR_RETURN(
      std::uint16_t wkc, link_.Read(Command::kFprd, Address(slaves_[slave].station, reg::kAlStatus),
                                    b, options_.retries, what));
  INKCELL_RETURN_IF_ERROR(CheckWkc(wkc, 1, what));
  SlaveState s;
  const std::uint16_t st = GetU16(b.data());
  s.state = static_cast<AlState>(st & 0x0f);
  s.error = (st & kAlErrorBit) != 0;
  s.al_code = GetU16(b.data() + 4);
  return s;
}

absl::StatusOr<CycleResult> Master::Exchange(std::span<const std::uint8_t> outputs,
                                             std::span<std::uint8_t> inputs) {
  if (cycle_frame_.datagrams.empty()) {
    return absl::FailedPreconditionError("exchange: the process image is not configured");
  }
  Datagram& lrw = cycle_frame_.datagrams[lrw_at_];
  if (outputs.size() != layout_.output_bytes || inputs.size() != layout_.input_bytes) {
    return absl::InvalidArgumentError(absl::StrCat("exchange: ", outputs.size(), "/", inputs.size(),
                                                   " bytes given for an image of ",
                                                   layout_.output_bytes, "/", layout_.input_bytes));
  }
  std::copy(outputs.begin(), outputs.end(), lrw.data.begin());
  std::fill(lrw.data.begin() + static_cast<std::ptrdiff_t>(outputs.size()), lrw.data.end(), 0);
  const bool brd = cycle_frame_.datagrams.size() > lrw_at_ + 1;
  if (brd) {
    std::fill(cycle_frame_.datagrams[lrw_at_ + 1].data.begin(),
              cycle_frame_.datagrams[lrw_at_ + 1].data.end(), 0);
  }
  if (lrw_at_ > 0) {  // the FRMW: addressed again, its data filled by the reference clock
    Datagram& frmw = cycle_frame_.datagrams[0];
    frmw.SetPhysical(slaves_[reference_].station, reg::kDcSystemTime);
    std::fill(frmw.data.begin(), frmw.data.end(), 0);
  }
  INKCELL_RETURN_IF_ERROR(link_.Transact(cycle_frame_, options_.cycle_timeout, "cyclic LRW"));
  std::copy(lrw.data.begin() + static_cast<std::ptrdiff_t>(outputs.size()), lrw.data.end(),
            inputs.begin());
  CycleResult r;
  r.wkc = lrw.wkc;
  lrw.address = layout_.logical_start;
  if (brd) {
    Datagram& b = cycle_frame_.datagrams[lrw_at_ + 1];
    r.al_status = GetU16(b.data.data());
    r.al_status_wkc = b.wkc;
    r.al_status_read = true;
    b.SetPhysical(0, reg::kAlStatus);
  }
  return r;
}

std::string Master::StatsText() const {
  const LinkStats& s = link_.stats();
  return absl::StrCat("frames sent ", s.frames_sent, ", replies ", s.replies, ", timeouts ",
                      s.timeouts, ", stale replies ", s.stale_replies, ", malformed ",
                      s.malformed_replies);
}

}  // namespace inkcell::ethercat
