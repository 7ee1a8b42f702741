#include "sim/ecat/esc.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "sim/ecat/sii_image.h"

namespace inkcell::ecat_sim {

namespace e = ::inkcell::ethercat;

namespace {

constexpr std::uint32_t kMemBytes = 0x10000;
constexpr int kFmmuCount = 3;
constexpr int kSmCount = 4;
constexpr std::uint16_t kDcReceiveTime0 = 0x0900;
constexpr std::uint16_t kDcReceiveTimeUnit = 0x0918;
constexpr std::uint16_t kSmActivateByte = 6;    // bit 0 enable, bit 1 repeat request
constexpr std::uint16_t kSmPdiControlByte = 7;  // bit 1 repeat acknowledge
constexpr std::uint8_t kSmRepeat = 0x02;
constexpr std::uint16_t kSiiCommandMask = 0x0700;  // bits 8–10 of 0x0502

bool IsKnownState(std::uint8_t s) { return s == 1 || s == 2 || s == 3 || s == 4 || s == 8; }

}  // namespace

EmulatedEsc::EmulatedEsc(const DeviceDescription& description)
    : identity_(description.esc), mem_(kMemBytes, 0), sii_(BuildSiiImage(description)) {
  for (int port = 0; port < 4; ++port) {
    const int kind = (description.physical_ports >> (4 * port)) & 0x0f;
    const int code = kind == 1 ? 0x3 : kind == 3 ? 0x2 : 0x0;  // MII / EBUS / not implemented
    port_descriptor_ = static_cast<std::uint8_t>(port_descriptor_ | (code << (2 * port)));
  }
  for (std::size_t n = 0; n < description.sync_managers.size(); ++n) {
    if (description.sync_managers[n].type == SiiSmType::kOutputs) {
      output_sm_ = static_cast<int>(n);
      break;
    }
  }
  e::PutU16(&mem_[e::reg::kWatchdogDivider], 2498);      // 100 µs at 25 MHz
  e::PutU16(&mem_[e::reg::kWatchdogProcessData], 1000);  // × 1000 = 100 ms
  // Time control loop defaults (ESC datasheets).
  e::PutU16(&mem_[e::reg::kDcSpeedCounterStart], 0x1000);
  mem_[e::reg::kDcTimeFilterDepth] = 0x04;
  mem_[e::reg::kDcSpeedFilterDepth] = 0x0C;
  local_ns_ = static_cast<double>(identity_.dc_port_delay_ns);
  RefreshReadOnly();
}

std::uint16_t EmulatedEsc::station_address() const {
  return e::GetU16(&mem_[e::reg::kStationAddress]);
}

SmConfig EmulatedEsc::Sm(int n) const {
  const std::uint8_t* p = &mem_[e::reg::Sm(n)];
  SmConfig c;
  c.start = e::GetU16(p);
  c.length = e::GetU16(p + 2);
  c.control = p[4];
  c.enabled = (p[6] & 0x01) != 0;
  return c;
}

std::int64_t EmulatedEsc::WatchdogTimeNs() const {
  const std::int64_t divider = e::GetU16(&mem_[e::reg::kWatchdogDivider]);
  const std::int64_t count = e::GetU16(&mem_[e::reg::kWatchdogProcessData]);
  return (divider + 2) * 40 * count;
}

std::int64_t EmulatedEsc::LocalTime() {
  const std::int64_t t = now_ns_ + ports_.port0_arrival_ns;
  if (t > chain_ref_ns_) {
    const double dt = static_cast<double>(t - chain_ref_ns_);
    const std::uint16_t start =
        std::max<std::uint16_t>(0x80, e::GetU16(&mem_[e::reg::kDcSpeedCounterStart]));
    // What is left of the measured difference, at most 1 ns per `start` 10-ns ticks.
    const double budget = dt / (10.0 * start);
    const double step = std::clamp(pending_ns_, -budget, budget);
    pending_ns_ -= step;
    local_ns_ += dt * (1.0 + drift_ - speed_diff_) - step;
    chain_ref_ns_ = t;
  }
  return static_cast<std::int64_t>(std::llround(local_ns_));
}

std::int64_t EmulatedEsc::SystemTimeAt(std::int64_t chain_ns) const {
  const double dt = static_cast<double>(std::max<std::int64_t>(0, chain_ns - chain_ref_ns_));
  const std::uint16_t start =
      std::max<std::uint16_t>(0x80, e::GetU16(&mem_[e::reg::kDcSpeedCounterStart]));
  const double budget = dt / (10.0 * start);
  const double step = std::clamp(pending_ns_, -budget, budget);
  return static_cast<std::int64_t>(
             std::llround(local_ns_ + dt * (1.0 + drift_ - speed_diff_) - step)) +
         static_cast<std::int64_t>(e::GetU64(&mem_[e::reg::kDcSystemTimeOffset]));
}

void EmulatedEsc::TimeControl(std::uint64_t received, std::size_t bytes) {
  const std::uint64_t local_copy =
      static_cast<std::uint64_t>(LocalTime()) + e::GetU64(&mem_[e::reg::kDcSystemTimeOffset]);
  const std::uint64_t expected = received + e::GetU32(&mem_[e::reg::kDcSystemTimeDelay]);
  // A 32-bit write compares the low 32 bits.
  const std::int64_t d =
      bytes >= 8 ? static_cast<std::int64_t>(local_copy - expected)
                 : static_cast<std::int32_t>(static_cast<std::uint32_t>(local_copy - expected));
  const std::uint16_t start =
      std::max<std::uint16_t>(0x80, e::GetU16(&mem_[e::reg::kDcSpeedCounterStart]));
  const int speed_depth = mem_[e::reg::kDcSpeedFilterDepth] & 0x0F;
  const double rate = 1.0 / (10.0 * start);
  const double step = rate / static_cast<double>(1 << std::max(0, speed_depth - 8));
  const double limit = step * (start - 0x7F);
  pending_ns_ = static_cast<double>(d);
  speed_diff_ = std::clamp(speed_diff_ + (d > 0 ? step : d < 0 ? -step : 0.0), -limit, limit);
  const int depth = mem_[e::reg::kDcTimeFilterDepth] & 0x0F;
  filtered_diff_ns_ +=
      (static_cast<double>(d) - filtered_diff_ns_) / static_cast<double>(1 << depth);
  const double mag = std::min(std::abs(filtered_diff_ns_), 2147483647.0);
  e::PutU32(&mem_[e::reg::kDcSystemTimeDifference], static_cast<std::uint32_t>(std::llround(mag)) |
                                                        (filtered_diff_ns_ < 0 ? 0x80000000u : 0u));
  e::PutU16(
      &mem_[e::reg::kDcSpeedCounterDiff],
      static_cast<std::uint16_t>(static_cast<std::int16_t>(std::llround(speed_diff_ / step))));
}

void EmulatedEsc::SetPorts(const EscPorts& ports) {
  ports_ = ports;
  RefreshReadOnly();
}

void EmulatedEsc::RefreshReadOnly() {
  mem_[e::reg::kType] = 0x11;
  mem_[e::reg::kType + 1] = 0x02;
  e::PutU16(&mem_[e::reg::kType + 2], 0x0001);
  mem_[e::reg::kFmmuCount] = kFmmuCount;
  mem_[e::reg::kSmCount] = kSmCount;
  mem_[0x0006] = 8;  // process RAM, KiB
  mem_[0x0007] = port_descriptor_;
  e::PutU16(&mem_[e::reg::kFeatures], identity_.dc ? 0x000C : 0x0000);
  // Port 0 faces the master: link, loop open, communication. Port 1 likewise when a neighbour
  // is connected, else its loop is closed. Ports not implemented read as closed loops.
  std::uint16_t dl = dl_status::kPdiOperational | dl_status::kPdiWatchdogOk;
  for (int port = 0; port < 4; ++port) {
    const bool implemented = ((port_descriptor_ >> (2 * port)) & 0x3) != 0;
    const bool linked = implemented && (port == 0 || (port == 1 && ports_.port1_linked));
    dl |= linked ? dl_status::Link(port) | dl_status::Communication(port)
                 : dl_status::LoopClosed(port);
  }
  e::PutU16(&mem_[e::reg::kDlStatus], dl);
  e::PutU16(&mem_[e::reg::kAlStatus], static_cast<std::uint16_t>(static_cast<std::uint8_t>(state_) |
                                                                 (error_ ? e::kAlErrorBit : 0)));
  e::PutU16(&mem_[e::reg::kAlStatusCode], code_);
  for (int n = 0; n < kSmCount; ++n) {
    std::uint8_t status = 0;
    if (n == 1 && mbx_in_full_) status |= e::sm::kStatusMailboxFull;
    mem_[e::reg::Sm(n) + e::reg::kSmStatusByte] = status;
    mem_[e::reg::Sm(n) + kSmPdiControlByte] = sm_pdi_control_[n];
  }
}

bool EmulatedEsc::Read(std::uint16_t address, std::span<std::uint8_t> data, bool or_data) {
  const std::uint32_t len =
      static_cast<std::uint32_t>(std::min<std::size_t>(data.size(), kMemBytes - address));
  if (identity_.dc && Overlaps(address, len, e::reg::kDcSystemTime, 8)) {
    e::PutU64(&mem_[e::reg::kDcSystemTime], static_cast<std::uint64_t>(LocalTime()) +
                                                e::GetU64(&mem_[e::reg::kDcSystemTimeOffset]));
  }
  const SmConfig sm1 = Sm(1);
  const bool mbx = identity_.mailbox && state_ != e::AlState::kInit && sm1.enabled &&
                   sm1.mailbox() && sm1.length > 0;
  const bool touches_mbx = mbx && Overlaps(address, len, sm1.start, sm1.length);
  if (touches_mbx && !mbx_in_full_) return false;
  for (std::uint32_t i = 0; i < len; ++i) {
    const std::uint8_t v = !identity_.dc && InDcRange(address + i) ? 0 : mem_[address + i];
    if (or_data) {
      data[i] |= v;
    } else {
      data[i] = v;
    }
  }
  const std::uint32_t last = sm1.start + sm1.length - 1u;
  if (touches_mbx && address <= last && last < address + len) {
    mbx_in_full_ = false;
    mbx_last_read_ = mbx_in_current_;
    LoadMailboxIn();
    RefreshReadOnly();
  }
  return true;
}

bool EmulatedEsc::Write(std::uint16_t address, std::span<const std::uint8_t> data) {
  const std::uint32_t len =
      static_cast<std::uint32_t>(std::min<std::size_t>(data.size(), kMemBytes - address));
  // Registers the ESC computes: the master's bytes there go to the time control loop.
  const std::array<std::uint8_t, 4> diff_before = {
      mem_[e::reg::kDcSystemTimeDifference], mem_[e::reg::kDcSystemTimeDifference + 1],
      mem_[e::reg::kDcSystemTimeDifference + 2], mem_[e::reg::kDcSystemTimeDifference + 3]};
  const std::array<std::uint8_t, 2> speed_before = {mem_[e::reg::kDcSpeedCounterDiff],
                                                    mem_[e::reg::kDcSpeedCounterDiff + 1]};
  for (std::uint32_t i = 0; i < len; ++i) {
    if (identity_.dc || !InDcRange(address + i)) mem_[address + i] = data[i];
  }
  std::copy(diff_before.begin(), diff_before.end(), &mem_[e::reg::kDcSystemTimeDifference]);
  std::copy(speed_before.begin(), speed_before.end(), &mem_[e::reg::kDcSpeedCounterDiff]);
  if (identity_.dc && address == e::reg::kDcSystemTime && len >= 4) {
    std::uint64_t received = 0;
    for (std::uint32_t i = 0; i < std::min<std::uint32_t>(len, 8); ++i) {
      received |= static_cast<std::uint64_t>(data[i]) << (8 * i);
    }
    TimeControl(received, len);
  }
  if (identity_.dc && Overlaps(address, len, e::reg::kDcSpeedCounterStart, 2)) {
    speed_diff_ = 0.0;  // a new start value: the learnt difference is reset
    e::PutU16(&mem_[e::reg::kDcSpeedCounterDiff], 0);
  }
  if (identity_.dc && Overlaps(address, len, e::reg::kDcSystemTimeOffset, 8)) {
    pending_ns_ = 0.0;  // a new offset: the old difference no longer applies
    filtered_diff_ns_ = 0.0;
  }
  RefreshReadOnly();
  if (Overlaps(address, len, e::reg::kAlControl, 1)) {
    RequestState(e::GetU16(&mem_[e::reg::kAlControl]));
  }
  if (Overlaps(address, len, e::reg::kSiiControl, 2) &&
      (e::GetU16(&mem_[e::reg::kSiiControl]) & kSiiCommandMask) == e::sii::kControlRead) {
    FillSiiData();
  }
  if (identity_.dc && Overlaps(address, len, kDcReceiveTime0, 1)) {
    // Latch the receive times: port 0 as the frame arrives, port 1 as it comes back from the
    // slaves behind; a port without link sees no frame and keeps its old value.
    const std::int64_t t = LocalTime();
    e::PutU32(&mem_[kDcReceiveTime0], static_cast<std::uint32_t>(t));
    if (ports_.port1_linked) {
      const std::int64_t t1 = t - ports_.port0_arrival_ns + ports_.port1_arrival_ns;
      e::PutU32(&mem_[kDcReceiveTime0 + 4], static_cast<std::uint32_t>(t1));
    }
    e::PutU64(&mem_[kDcReceiveTimeUnit], static_cast<std::uint64_t>(t));
  }
  if (Overlaps(address, len, e::reg::Sm(1) + kSmActivateByte, 1)) {
    const bool request = (mem_[e::reg::Sm(1) + kSmActivateByte] & kSmRepeat) != 0;
    if (request != repeat_request_) {
      repeat_request_ = request;
      if (identity_.mailbox && state_ != e::AlState::kInit) RepeatMailbox();
      sm_pdi_control_[1] =
          static_cast<std::uint8_t>((sm_pdi_control_[1] & ~kSmRepeat) | (request ? kSmRepeat : 0));
      RefreshReadOnly();
    }
  }
  const SmConfig sm2 = Sm(output_sm_);
  if (state_ == e::AlState::kOp && sm2.enabled && Overlaps(address, len, sm2.start, sm2.length)) {
    outputs_valid_ = true;
    last_output_write_ns_ = now_ns_;
  }
  const SmConfig sm0 = Sm(0);
  if (identity_.mailbox && state_ != e::AlState::kInit && sm0.enabled && sm0.mailbox() &&
      sm0.length > 0) {
    const std::uint32_t last = sm0.start + sm0.length - 1u;
    if (address <= last && last < address + len) {
      // SM0 is emptied at once (the application reads it synchronously), so it is never
      // found full by the next write.
      std::vector<std::uint8_t> msg(mem_.begin() + sm0.start, mem_.begin() + last + 1);
      OnMailbox(msg);
    }
  }
  return true;
}

bool EmulatedEsc::InProcessDataSm(std::uint32_t address) const {
  for (int n = 0; n < kSmCount; ++n) {
    const SmConfig sm = Sm(n);
    if (sm.enabled && !sm.mailbox() && sm.length > 0 && address >= sm.start &&
        address < static_cast<std::uint32_t>(sm.start) + sm.length) {
      return true;
    }
  }
  return false;
}

int EmulatedEsc::Logical(e::Command command, std::uint32_t logical_address,
                         std::span<std::uint8_t> data) {
  // The FMMUs map in every state; what the AL state gates is the process data sync managers:
  // their inputs are read in SAFE-OP and OP, their outputs written in OP (and SAFE-OP for a
  // device that takes them there). Registers and plain memory are served in every state.
  const bool sm_read = state_ == e::AlState::kSafeOp || state_ == e::AlState::kOp;
  const bool sm_write =
      state_ == e::AlState::kOp || (state_ == e::AlState::kSafeOp && identity_.outputs_in_safeop);
  const SmConfig sm2 = Sm(output_sm_);
  bool read_hit = false;
  bool write_hit = false;
  const std::uint64_t d0 = static_cast<std::uint64_t>(logical_address) * 8;
  const std::uint64_t d1 = d0 + data.size() * 8;
  for (int n = 0; n < kFmmuCount; ++n) {
    const std::uint8_t* f = &mem_[e::reg::Fmmu(n)];
    const std::uint16_t length = e::GetU16(f + 4);
    if ((f[12] & 0x01) == 0 || length == 0) continue;
    const std::uint8_t type = f[11];
    const bool reads = (type & 0x01) && command != e::Command::kLwr;
    const bool writes = (type & 0x02) && command != e::Command::kLrd;
    if (!reads && !writes) continue;
    // Bit ranges: logical [l0, l1), physical from p0; byte-aligned maps copy whole bytes.
    const std::uint64_t l0 = static_cast<std::uint64_t>(e::GetU32(f)) * 8 + (f[6] & 0x07);
    const std::uint64_t l1 =
        (static_cast<std::uint64_t>(e::GetU32(f)) + length - 1) * 8 + (f[7] & 0x07) + 1;
    const std::uint64_t p0 = static_cast<std::uint64_t>(e::GetU16(f + 8)) * 8 + (f[10] & 0x07);
    const std::uint64_t o0 = std::max(d0, l0);
    const std::uint64_t o1 = std::min(d1, l1);
    const bool aligned = (l0 % 8) == 0 && (p0 % 8) == 0 && (o1 - o0) % 8 == 0;
    const std::uint64_t step = aligned ? 8 : 1;
    for (std::uint64_t b = o0; b < o1; b += step) {
      const std::uint64_t pb = p0 + (b - l0);
      const auto addr = static_cast<std::uint32_t>(pb / 8);
      if (addr >= kMemBytes) break;
      const bool pd = InProcessDataSm(addr);
      const bool do_read = reads && (!pd || sm_read);
      const bool do_write = writes && (!pd || sm_write);
      if (!do_read && !do_write) continue;
      std::uint8_t& frame_byte = data[(b - d0) / 8];
      const std::uint8_t incoming = frame_byte;
      std::uint8_t mem_byte = mem_[addr];
      if (addr < 0x1000) Read(static_cast<std::uint16_t>(addr), std::span(&mem_byte, 1));
      const auto fmask = static_cast<std::uint8_t>(aligned ? 0xff : 1u << ((b - d0) % 8));
      const auto pmask = static_cast<std::uint8_t>(aligned ? 0xff : 1u << (pb % 8));
      if (do_read) {
        const bool bit = (mem_byte & pmask) != 0;
        frame_byte =
            aligned ? mem_byte
                    : static_cast<std::uint8_t>(bit ? frame_byte | fmask : frame_byte & ~fmask);
        read_hit = true;
      }
      if (do_write) {
        const bool bit = (incoming & fmask) != 0;
        const std::uint8_t v =
            aligned ? incoming
                    : static_cast<std::uint8_t>(bit ? mem_byte | pmask : mem_byte & ~pmask);
        if (addr < 0x1000) {
          Write(static_cast<std::uint16_t>(addr), std::span(&v, 1));
        } else {
          mem_[addr] = v;
        }
        write_hit = true;
        if (sm2.enabled && addr >= sm2.start &&
            addr < static_cast<std::uint32_t>(sm2.start) + sm2.length) {
          outputs_valid_ = true;
          last_output_write_ns_ = now_ns_;
        }
      }
    }
  }
  switch (command) {
    case e::Command::kLrd:
      return read_hit ? 1 : 0;
    case e::Command::kLwr:
      return write_hit ? 1 : 0;
    default:
      return (read_hit ? 1 : 0) + (write_hit ? 2 : 0);
  }
}

void EmulatedEsc::CheckWatchdog() {
  if (state_ != e::AlState::kOp) return;
  const std::int64_t t = WatchdogTimeNs();
  const SmConfig sm2 = Sm(output_sm_);
  if (t == 0 || !sm2.enabled || !sm2.watchdog()) return;
  if (now_ns_ - last_output_write_ns_ > t) {
    ApplicationError(e::AlState::kSafeOp, e::al_code::kSmWatchdog);
  }
}

void EmulatedEsc::ApplicationError(e::AlState state, std::uint16_t code) {
  error_ = true;
  code_ = code;
  if (static_cast<std::uint8_t>(state) < static_cast<std::uint8_t>(state_)) {
    SetState(state);
  } else {
    RefreshReadOnly();
  }
}

void EmulatedEsc::RequestState(std::uint16_t control) {
  const auto req = static_cast<std::uint8_t>(control & 0x0f);
  const bool ack = (control & e::kAlErrorBit) != 0;
  const auto cur = static_cast<std::uint8_t>(state_);
  if (ack) {
    error_ = false;
    code_ = 0;
  } else if (error_ && req >= cur) {
    return;  // an unacknowledged error blocks the same or a higher state
  }
  if (!IsKnownState(req)) {
    error_ = true;
    code_ = e::al_code::kUnknownState;
    RefreshReadOnly();
    return;
  }
  if (req == cur) {
    RefreshReadOnly();
    return;
  }
  const auto from = state_;
  const auto to = static_cast<e::AlState>(req);
  const bool allowed = (req < cur && to != e::AlState::kBoot) ||
                       (from == e::AlState::kInit && to == e::AlState::kPreOp) ||
                       (from == e::AlState::kPreOp && to == e::AlState::kSafeOp) ||
                       (from == e::AlState::kSafeOp && to == e::AlState::kOp);
  if (!allowed) {
    error_ = true;
    code_ = e::al_code::kInvalidStateChange;
    RefreshReadOnly();
    return;
  }
  std::uint16_t refuse = 0;
  if (from == e::AlState::kInit && to == e::AlState::kPreOp && identity_.mailbox) {
    const SmConfig sm0 = Sm(0);
    const SmConfig sm1 = Sm(1);
    const bool ok0 = sm0.enabled && sm0.mailbox() && sm0.written_by_master() &&
                     sm0.start == identity_.mbx_out_start && sm0.length == identity_.mbx_out_size;
    const bool ok1 = sm1.enabled && sm1.mailbox() && !sm1.written_by_master() &&
                     sm1.start == identity_.mbx_in_start && sm1.length == identity_.mbx_in_size;
    if (!ok0 || !ok1) refuse = e::al_code::kInvalidMailboxConfig;
  }
  if (refuse == 0 && req > cur) refuse = CheckTransition(from, to);
  if (refuse != 0) {
    error_ = true;
    code_ = refuse;
    RefreshReadOnly();
    return;
  }
  SetState(to);
}

void EmulatedEsc::SetState(e::AlState s) {
  const e::AlState prev = state_;
  state_ = s;
  if (s != e::AlState::kOp) outputs_valid_ = false;
  if (s == e::AlState::kOp) last_output_write_ns_ = now_ns_;
  if (s == e::AlState::kInit) {
    mbx_in_full_ = false;
    mbx_pending_.clear();
    mbx_in_current_.clear();
    mbx_last_read_.clear();
  }
  RefreshReadOnly();
  OnStateChanged(prev, s);
}

void EmulatedEsc::FillSiiData() {
  const std::uint32_t word = e::GetU32(&mem_[e::reg::kSiiAddress]);
  for (std::uint32_t i = 0; i < 4; ++i) {
    const std::uint32_t a = word + i;
    const std::uint16_t v = a < sii_.size() ? sii_[a] : 0xffff;
    e::PutU16(&mem_[e::reg::kSiiData + 2 * i], v);
  }
  e::PutU16(&mem_[e::reg::kSiiControl], 0x0000);  // done: not busy, no error, 4-byte reads
}

void EmulatedEsc::PostMailbox(std::span<const std::uint8_t> message) {
  mbx_pending_.emplace_back(message.begin(), message.end());
  LoadMailboxIn();
  RefreshReadOnly();
}

void EmulatedEsc::LoadMailboxIn() {
  if (mbx_in_full_ || mbx_pending_.empty()) return;
  const SmConfig sm1 = Sm(1);
  if (!sm1.enabled || sm1.length == 0) return;
  const std::vector<std::uint8_t>& m = mbx_pending_.front();
  const std::size_t n = std::min<std::size_t>(m.size(), sm1.length);
  std::fill(mem_.begin() + sm1.start, mem_.begin() + sm1.start + sm1.length, 0);
  std::copy(m.begin(), m.begin() + n, mem_.begin() + sm1.start);
  mbx_in_current_ = m;
  mbx_pending_.pop_front();
  mbx_in_full_ = true;
}

void EmulatedEsc::RepeatMailbox() {
  if (mbx_last_read_.empty()) return;
  if (mbx_in_full_) {  // an unread newer message goes back to the queue, after the repeat
    mbx_pending_.push_front(mbx_in_current_);
    mbx_in_full_ = false;
  }
  mbx_pending_.push_front(mbx_last_read_);
  LoadMailboxIn();
}

}  // namespace inkcell::ecat_sim
