// Test-only helper (not part of the library): a minimal hand-rolled "master" that builds single
// datagram frames, pushes them through a SlaveChain with a simulated clock, and offers register
// and SDO shortcuts. It is deliberately naive (no retries, one mailbox message at a time); the
// real master lives in services/motion/ethercat.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "services/motion/ethercat/frame.h"
#include "services/motion/ethercat/mailbox.h"
#include "services/motion/ethercat/registers.h"
#include "sim/ecat/slave_chain.h"

namespace inkcell::ecat_sim::testing {

namespace e = ::inkcell::ethercat;

struct Reply {
  std::vector<std::uint8_t> data;
  std::uint16_t wkc = 0;
  std::uint32_t address = 0;  ///< the address field as it came back
  std::uint16_t u16() const { return e::GetU16(data.data()); }
  std::uint32_t u32() const { return e::GetU32(data.data()); }
};

/// One sync manager's 8 register bytes (0x0800 + 8n), enabled.
inline std::vector<std::uint8_t> SmBlock(std::uint16_t start, std::uint16_t length,
                                         std::uint8_t control) {
  std::vector<std::uint8_t> b(8, 0);
  e::PutU16(b.data(), start);
  e::PutU16(b.data() + 2, length);
  b[4] = control;
  b[6] = 1;
  return b;
}

/// SM2 (outputs) and SM3 (inputs) as the 16 register bytes written at 0x0810, both enabled.
inline std::vector<std::uint8_t> ProcessDataSms(std::uint16_t out_start, std::uint16_t out_len,
                                                std::uint16_t in_start, std::uint16_t in_len) {
  std::vector<std::uint8_t> sm = SmBlock(out_start, out_len, e::sm::kOutputs);
  const std::vector<std::uint8_t> sm3 = SmBlock(in_start, in_len, e::sm::kInputs);
  sm.insert(sm.end(), sm3.begin(), sm3.end());
  return sm;
}

/// One FMMU's 16 register bytes (0x0600 + 16n), enabled; type 1 read, 2 write.
inline std::vector<std::uint8_t> FmmuBlock(std::uint32_t logical, std::uint16_t length,
                                           std::uint16_t physical, std::uint8_t type,
                                           std::uint8_t start_bit = 0, std::uint8_t end_bit = 7,
                                           std::uint8_t physical_bit = 0) {
  std::vector<std::uint8_t> b(16, 0);
  e::PutU32(b.data(), logical);
  e::PutU16(b.data() + 4, length);
  b[6] = start_bit;
  b[7] = end_bit;
  e::PutU16(b.data() + 8, physical);
  b[10] = physical_bit;
  b[11] = type;
  b[12] = 1;
  return b;
}

/// Where a slave's mailbox sync managers are (the contract's by default).
struct MailboxLayout {
  std::uint16_t out = 0x1000;
  std::uint16_t in = 0x1080;
  std::uint16_t size = 128;
};

class TestBus {
 public:
  explicit TestBus(SlaveChain& chain) : chain_(chain) {}

  /// Called with every frame's bytes as sent and as they come back, and the time (pcap).
  std::function<void(const std::vector<std::uint8_t>&, std::int64_t)> on_frame;

  /// Advances the simulated clock, ns.
  void Advance(std::int64_t ns) { now_ += ns; }
  std::int64_t now() const { return now_; }

  Reply Send(e::Command cmd, std::uint32_t address, std::vector<std::uint8_t> data) {
    e::Frame f;
    e::Datagram& d = f.datagrams.emplace_back();
    d.command = cmd;
    d.index = ++index_;
    d.address = address;
    d.data = std::move(data);
    // Through the codec both ways, as on the wire.
    std::vector<std::uint8_t> bytes = *e::EncodeFrame(f);
    if (on_frame) on_frame(bytes, now_);
    e::Frame g = *e::DecodeFrame(bytes);
    chain_.ProcessFrame(g, now_);
    bytes = *e::EncodeFrame(g);
    if (on_frame) on_frame(bytes, now_ + 5000);
    e::Frame back = *e::DecodeFrame(bytes);
    EXPECT_EQ(back.datagrams[0].index, index_);
    return {back.datagrams[0].data, back.datagrams[0].wkc, back.datagrams[0].address};
  }
  static std::uint32_t Phys(std::uint16_t adp, std::uint16_t ado) {
    return static_cast<std::uint32_t>(adp) | (static_cast<std::uint32_t>(ado) << 16);
  }
  static std::vector<std::uint8_t> U16(std::uint16_t v) {
    std::vector<std::uint8_t> b(2);
    e::PutU16(b.data(), v);
    return b;
  }
  static std::vector<std::uint8_t> U32(std::uint32_t v) {
    std::vector<std::uint8_t> b(4);
    e::PutU32(b.data(), v);
    return b;
  }
  Reply Fprd(std::uint16_t station, std::uint16_t ado, std::size_t n) {
    return Send(e::Command::kFprd, Phys(station, ado), std::vector<std::uint8_t>(n, 0));
  }
  Reply Fpwr(std::uint16_t station, std::uint16_t ado, std::vector<std::uint8_t> data) {
    return Send(e::Command::kFpwr, Phys(station, ado), std::move(data));
  }
  Reply Bwr(std::uint16_t ado, std::vector<std::uint8_t> data) {
    return Send(e::Command::kBwr, Phys(0, ado), std::move(data));
  }
  Reply Brd(std::uint16_t ado, std::size_t n) {
    return Send(e::Command::kBrd, Phys(0, ado), std::vector<std::uint8_t>(n, 0));
  }
  Reply Apwr(int position, std::uint16_t ado, std::vector<std::uint8_t> data) {
    return Send(e::Command::kApwr, Phys(static_cast<std::uint16_t>(-position), ado),
                std::move(data));
  }
  Reply Aprd(int position, std::uint16_t ado, std::size_t n) {
    return Send(e::Command::kAprd, Phys(static_cast<std::uint16_t>(-position), ado),
                std::vector<std::uint8_t>(n, 0));
  }

  /// Requests an AL state on one slave, returns {AL status, AL code}.
  std::pair<std::uint16_t, std::uint16_t> RequestState(std::uint16_t station, std::uint16_t ctl) {
    Fpwr(station, e::reg::kAlControl, U16(ctl));
    Reply r = Fprd(station, e::reg::kAlStatus, 6);
    return {r.u16(), e::GetU16(r.data.data() + 4)};
  }

  /// Reads SII words the SOEM way (2 words per read).
  std::uint32_t SiiRead32(std::uint16_t station, std::uint16_t word) {
    std::vector<std::uint8_t> cmd(6, 0);
    e::PutU16(cmd.data(), e::sii::kControlRead);
    e::PutU16(cmd.data() + 2, word);
    EXPECT_EQ(Fpwr(station, e::reg::kSiiControl, cmd).wkc, 1);
    EXPECT_EQ(Fprd(station, e::reg::kSiiControl, 2).u16() & e::sii::kControlBusy, 0);
    return Fprd(station, e::reg::kSiiData, 4).u32();
  }

  /// Writes the two mailbox SMs (as the contract says by default).
  void ConfigureMailbox(std::uint16_t station, const MailboxLayout& m = {}) {
    std::vector<std::uint8_t> sm = SmBlock(m.out, m.size, e::sm::kMailboxOut);
    const std::vector<std::uint8_t> sm1 = SmBlock(m.in, m.size, e::sm::kMailboxIn);
    sm.insert(sm.end(), sm1.begin(), sm1.end());
    EXPECT_EQ(Fpwr(station, e::reg::Sm(0), sm).wkc, 1);
  }

  /// Writes one CoE message of `service` into SM0, then reads SM1 while its status says full:
  /// every reply (several for a fragmented SDO Information reply).
  std::vector<e::CoeMailbox> MailboxAll(std::uint16_t station, std::uint8_t service,
                                        std::vector<std::uint8_t> payload,
                                        const MailboxLayout& layout = {}) {
    e::CoeMailbox m;
    m.counter = counter_ = static_cast<std::uint8_t>(counter_ % 7 + 1);
    m.service = service;
    m.sdo = std::move(payload);
    std::vector<std::uint8_t> bytes;
    EXPECT_TRUE(e::EncodeCoeMailbox(m, layout.size, bytes).ok());
    EXPECT_EQ(Fpwr(station, layout.out, bytes).wkc, 1);
    std::vector<e::CoeMailbox> out;
    const std::uint16_t status = e::reg::Sm(1) + e::reg::kSmStatusByte;
    while (Fprd(station, status, 1).data[0] & e::sm::kStatusMailboxFull) {
      absl::StatusOr<e::CoeMailbox> back =
          e::DecodeCoeMailbox(Fprd(station, layout.in, layout.size).data);
      EXPECT_TRUE(back.ok()) << back.status();
      if (!back.ok()) break;
      out.push_back(*back);
    }
    return out;
  }

  /// One mailbox round trip: writes the SDO request into SM0, reads SM1. Returns the reply's
  /// SDO bytes (empty when none came).
  std::vector<std::uint8_t> Mailbox(std::uint16_t station, const std::vector<std::uint8_t>& sdo) {
    e::CoeMailbox m;
    m.counter = counter_ = static_cast<std::uint8_t>(counter_ % 7 + 1);
    m.service = e::coe::kSdoRequest;
    m.sdo = sdo;
    std::vector<std::uint8_t> bytes;
    EXPECT_TRUE(e::EncodeCoeMailbox(m, 128, bytes).ok());
    EXPECT_EQ(Fpwr(station, 0x1000, bytes).wkc, 1);
    if ((Fprd(station, e::reg::Sm(1) + e::reg::kSmStatusByte, 1).data[0] &
         e::sm::kStatusMailboxFull) == 0) {
      return {};
    }
    Reply r = Fprd(station, 0x1080, 128);
    EXPECT_EQ(r.wkc, 1);
    absl::StatusOr<e::CoeMailbox> back = e::DecodeCoeMailbox(r.data);
    EXPECT_TRUE(back.ok()) << back.status();
    if (!back.ok()) return {};
    EXPECT_EQ(back->service, e::coe::kSdoResponse);
    return back->sdo;
  }
  /// Expedited download; returns 0 or the abort code.
  std::uint32_t SdoWrite(std::uint16_t station, std::uint16_t index, std::uint8_t sub,
                         std::vector<std::uint8_t> data) {
    std::vector<std::uint8_t> r = Mailbox(station, e::SdoDownloadExpedited(index, sub, data));
    if (r.empty()) return 0xFFFFFFFF;
    if (r[0] == e::sdo::kAbort) return e::GetU32(r.data() + 4);
    EXPECT_EQ(r[0], e::sdo::kDownloadResponse);
    return 0;
  }
  /// Upload (expedited or segmented); returns 0 or the abort code.
  std::uint32_t SdoRead(std::uint16_t station, std::uint16_t index, std::uint8_t sub,
                        std::vector<std::uint8_t>& out) {
    out.clear();
    std::vector<std::uint8_t> r = Mailbox(station, e::SdoUploadRequest(index, sub));
    if (r.empty()) return 0xFFFFFFFF;
    if (r[0] == e::sdo::kAbort) return e::GetU32(r.data() + 4);
    if (r[0] & 0x02) {
      out = *e::SdoExpeditedData(r);
      return 0;
    }
    const std::uint32_t size = e::GetU32(r.data() + 4);
    out.assign(r.begin() + 8, r.end());
    bool toggle = false;
    while (out.size() < size) {
      std::vector<std::uint8_t> s = Mailbox(station, e::SdoUploadSegmentRequest(toggle));
      if (s.empty()) return 0xFFFFFFFF;
      if (s[0] == e::sdo::kAbort) return e::GetU32(s.data() + 4);
      EXPECT_EQ((s[0] & e::sdo::kToggle) != 0, toggle);
      std::span<const std::uint8_t> d = e::SdoSegmentData(s);
      out.insert(out.end(), d.begin(), d.end());
      toggle = !toggle;
      if (s[0] & e::sdo::kLastSegment) break;
    }
    EXPECT_EQ(out.size(), size);
    return 0;
  }

 private:
  SlaveChain& chain_;
  std::int64_t now_ = 1'000'000'000;
  std::uint8_t index_ = 0;
  std::uint8_t counter_ = 0;
};

/// Contract constants for the tests.
inline constexpr std::uint32_t kLogicalBase = 0x00010000;
inline std::uint16_t Station(int position) { return static_cast<std::uint16_t>(0x1001 + position); }

/// Brings the whole chain to OP the contract way (default mapping kept, SYNC0 at 1 ms) and
/// returns the LRW image layout: outputs (6 per drive, 1 for I/O) then inputs (10 / 1).
struct Image {
  std::size_t out_bytes = 0;
  std::size_t in_bytes = 0;
  std::size_t DriveOut(int axis) const { return 6 * static_cast<std::size_t>(axis); }
  std::size_t IoOut(int drives) const { return 6 * static_cast<std::size_t>(drives); }
  std::size_t DriveIn(int axis) const { return out_bytes + 10 * static_cast<std::size_t>(axis); }
  std::size_t IoIn(int drives) const { return out_bytes + 10 * static_cast<std::size_t>(drives); }
};

inline void ConfigureProcessData(TestBus& bus, int drives, int io, Image& img) {
  img.out_bytes = 6 * drives + io;
  img.in_bytes = 10 * drives + io;
  std::uint32_t out_log = kLogicalBase;
  std::uint32_t in_log = kLogicalBase + static_cast<std::uint32_t>(img.out_bytes);
  for (int p = 0; p < drives + io; ++p) {
    const bool drive = p < drives;
    const std::uint16_t out_phys = drive ? 0x1100 : 0x1000;
    const std::uint16_t in_phys = drive ? 0x1180 : 0x1080;
    const std::uint16_t out_len = drive ? 6 : 1;
    const std::uint16_t in_len = drive ? 10 : 1;
    EXPECT_EQ(
        bus.Fpwr(Station(p), e::reg::Sm(2), ProcessDataSms(out_phys, out_len, in_phys, in_len)).wkc,
        1);
    std::vector<std::uint8_t> fm = FmmuBlock(out_log, out_len, out_phys, 2);
    const std::vector<std::uint8_t> fm1 = FmmuBlock(in_log, in_len, in_phys, 1);
    fm.insert(fm.end(), fm1.begin(), fm1.end());
    EXPECT_EQ(bus.Fpwr(Station(p), e::reg::Fmmu(0), fm).wkc, 1);
    out_log += out_len;
    in_log += in_len;
  }
}

inline void EnableSync0(TestBus& bus, int drives) {
  for (int p = 0; p < drives; ++p) {
    bus.Fpwr(Station(p), e::reg::kDcSync0Cycle, TestBus::U32(1000000));
    bus.Fpwr(Station(p), e::reg::kDcActivation, {0x03});
  }
}

/// INIT → OP for the whole chain; the drives get mode 8. Returns the image layout.
inline Image BringUp(TestBus& bus, int drives, int io) {
  Image img;
  bus.Bwr(e::reg::kAlControl, TestBus::U16(0x11));
  const int n = drives + io;
  EXPECT_EQ(bus.Brd(e::reg::kType, 2).wkc, n);
  for (int p = 0; p < n; ++p) {
    EXPECT_EQ(bus.Apwr(p, e::reg::kStationAddress, TestBus::U16(Station(p))).wkc, 1);
  }
  for (int p = 0; p < drives; ++p) bus.ConfigureMailbox(Station(p));
  for (int p = 0; p < n; ++p) EXPECT_EQ(bus.RequestState(Station(p), 0x02).first, 0x02);
  for (int p = 0; p < drives; ++p) {
    EXPECT_EQ(bus.SdoWrite(Station(p), e::obj::kModesOfOperation, 0, {8}), 0u);
  }
  ConfigureProcessData(bus, drives, io, img);
  for (int p = 0; p < n; ++p) EXPECT_EQ(bus.RequestState(Station(p), 0x04).first, 0x04);
  EnableSync0(bus, drives);
  for (int p = 0; p < n; ++p) EXPECT_EQ(bus.RequestState(Station(p), 0x08).first, 0x08);
  return img;
}

/// One LRW cycle of the image; advances the clock by 1 ms first.
inline Reply Lrw(TestBus& bus, const std::vector<std::uint8_t>& image) {
  bus.Advance(1000000);
  return bus.Send(e::Command::kLrw, kLogicalBase, image);
}

/// Shutdown, switch on, enable operation (twice) through the image's controlword at each of
/// `controlwords` (byte offsets): a drive in OP ends in "Operation enabled". The last reply.
inline Reply SwitchOn(TestBus& bus, std::vector<std::uint8_t>& image,
                      const std::vector<std::size_t>& controlwords = {0}) {
  Reply r;
  for (std::uint16_t cw : {0x06, 0x07, 0x0F, 0x0F}) {
    for (std::size_t at : controlwords) e::PutU16(image.data() + at, cw);
    r = Lrw(bus, image);
  }
  return r;
}

}  // namespace inkcell::ecat_sim::testing
