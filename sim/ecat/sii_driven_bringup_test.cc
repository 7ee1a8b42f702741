// A bring-up that assumes nothing about the slaves, as an independent master does it: the chain
// (csp-drive, compact-drive, terminal-io, valve-io) is configured only from what each slave's
// SII says, decoded by the master's parser (services/motion/ethercat/sii.h): mailbox and process
// data sync managers, PDO sizes, FMMU usage, DC operation mode. The propagation delays and clock
// offsets come from the DC receive times through the master's own computation
// (services/motion/ethercat/dc.h) and are written to 0x0928/0x0920; the drives are switched on
// through the PDO entry offsets the SII names. The simulator must accept all of it with the
// working counters of the ESC rules.
#include <map>
#include <vector>

#include "gtest/gtest.h"
#include "services/motion/ethercat/dc.h"
#include "services/motion/ethercat/mailbox.h"
#include "services/motion/ethercat/sii.h"
#include "sim/ecat/device_profiles.h"
#include "sim/ecat/slave_chain.h"
#include "sim/ecat/test_bus.h"
#include "sim/ecat/test_sii_reader.h"

namespace inkcell::ecat_sim {
namespace {

namespace e = ::inkcell::ethercat;
using Bytes = std::vector<std::uint8_t>;
using namespace testing;  // NOLINT: the test helpers

// What the master learned about one slave.
struct Learned {
  std::uint16_t station = 0;
  e::SiiInfo sii;  // the master's parser
  bool dc = false;
  MailboxLayout mailbox;
  bool has_mailbox = false;
  std::map<int, std::size_t> sm_bytes;  // process data SM → bytes (from the PDOs)
  int out_sm = -1;
  int in_sm = -1;
  std::uint32_t out_logical = 0;
  std::uint32_t in_logical = 0;
  std::size_t controlword = 0;  // offset in the outputs (drives)
  std::size_t statusword = 0;   // offset in the inputs (drives)
  bool drive = false;
};

TEST(SiiDrivenBringUpTest, MixedProfilesComeUpFromTheirSiiAlone) {
  SimOptions o;
  o.drives = 2;
  o.io = 2;
  o.dc_hop_delay_ns = 400;
  o.profiles = {DeviceProfile::kCspDrive, DeviceProfile::kCompactDrive, DeviceProfile::kTerminalIo,
                DeviceProfile::kValveIo};
  std::unique_ptr<SlaveChain> chain = std::move(*SlaveChain::Create(o));
  TestBus bus(*chain);
  bus.Bwr(e::reg::kAlControl, TestBus::U16(0x11));
  const int n = bus.Brd(e::reg::kType, 2).wkc;
  ASSERT_EQ(n, 4);
  std::vector<Learned> slaves(static_cast<std::size_t>(n));
  for (int p = 0; p < n; ++p) {
    Learned& s = slaves[static_cast<std::size_t>(p)];
    s.station = Station(p);
    ASSERT_EQ(bus.Apwr(p, e::reg::kStationAddress, TestBus::U16(s.station)).wkc, 1);
    // The EEPROM size from word 0x3E, then all of it.
    const std::uint32_t size_word = bus.SiiRead32(s.station, 0x3E) & 0xFFFF;
    const std::vector<std::uint16_t> words = ReadOverBus(bus, s.station, (size_word + 1) * 64);
    ASSERT_TRUE(e::SiiChainEnd(words, words.size()).ok()) << "the end marker is there";
    absl::StatusOr<e::SiiInfo> sii = e::ParseSii(words);
    ASSERT_TRUE(sii.ok()) << sii.status();
    s.sii = *std::move(sii);
    s.dc = (bus.Fprd(s.station, e::reg::kFeatures, 2).u16() & 0x0004) != 0;
    EXPECT_EQ(s.dc, !s.sii.dc_modes.empty()) << "DC category only where the ESC has DC";
  }
  // Sync managers from the SyncM category: mailboxes now, process data sized from the PDOs.
  for (Learned& s : slaves) {
    for (const auto* pdos : {&s.sii.tx_pdos, &s.sii.rx_pdos}) {
      for (const e::SiiPdo& pdo : *pdos) {
        std::size_t bits = 0;
        for (const e::SiiPdoEntry& en : pdo.entries) {
          if (en.index == e::obj::kControlword) s.controlword = s.sm_bytes[pdo.sm] + bits / 8;
          if (en.index == e::obj::kStatusword) s.statusword = s.sm_bytes[pdo.sm] + bits / 8;
          bits += en.bits;
        }
        s.sm_bytes[pdo.sm] += (bits + 7) / 8;
      }
    }
    for (const e::SiiSyncManager& m : s.sii.sync_managers) {
      if (m.type == e::SiiSmType::kMailboxOut || m.type == e::SiiSmType::kMailboxIn) {
        EXPECT_EQ(
            bus.Fpwr(s.station, e::reg::Sm(m.index), SmBlock(m.start, m.length, m.control)).wkc, 1);
        s.has_mailbox = true;
        (m.type == e::SiiSmType::kMailboxOut ? s.mailbox.out : s.mailbox.in) = m.start;
        s.mailbox.size = m.length;
      }
      if (m.type == e::SiiSmType::kOutputs) s.out_sm = m.index;
      if (m.type == e::SiiSmType::kInputs) s.in_sm = m.index;
    }
    EXPECT_EQ(s.has_mailbox, s.sii.mailbox_protocols != 0);
  }
  for (Learned& s : slaves) {
    EXPECT_EQ(bus.RequestState(s.station, 0x02).first, 0x02) << s.station;
    if (!s.has_mailbox) continue;
    // A CiA 402 drive (device type 0x00020192) gets mode CSP.
    std::vector<e::CoeMailbox> r =
        bus.MailboxAll(s.station, e::coe::kSdoRequest, e::SdoUploadRequest(0x1000, 0), s.mailbox);
    ASSERT_EQ(r.size(), 1u);
    s.drive = (e::GetU32(r[0].sdo.data() + 4) & 0xFFFF) == 402;
    if (s.drive) {
      r = bus.MailboxAll(s.station, e::coe::kSdoRequest,
                         e::SdoDownloadExpedited(e::obj::kModesOfOperation, 0, Bytes{8}),
                         s.mailbox);
      ASSERT_EQ(r.size(), 1u);
      // The command specifier (bits 5–7); the compact drive echoes the reserved bits 0–4.
      EXPECT_EQ(e::sdo::Ccs(r[0].sdo[0]), e::sdo::Ccs(e::sdo::kDownloadResponse));
    }
  }
  // Process data SMs and FMMUs: all outputs first, then all inputs, in chain order.
  std::uint32_t logical = kLogicalBase;
  for (Learned& s : slaves) {
    s.out_logical = logical;
    logical += static_cast<std::uint32_t>(s.sm_bytes[s.out_sm]);
  }
  for (Learned& s : slaves) {
    s.in_logical = logical;
    logical += static_cast<std::uint32_t>(s.sm_bytes[s.in_sm]);
  }
  for (Learned& s : slaves) {
    const std::vector<e::SiiSyncManager>& sm = s.sii.sync_managers;
    for (int k : {s.out_sm, s.in_sm}) {
      EXPECT_EQ(
          bus.Fpwr(s.station, e::reg::Sm(k),
                   SmBlock(sm[k].start, static_cast<std::uint16_t>(s.sm_bytes[k]), sm[k].control))
              .wkc,
          1);
    }
    for (std::size_t f = 0; f < s.sii.fmmus.size(); ++f) {
      const e::SiiFmmuUse use = s.sii.fmmus[f];
      if (use != e::SiiFmmuUse::kOutputs && use != e::SiiFmmuUse::kInputs) continue;
      const bool out = use == e::SiiFmmuUse::kOutputs;
      const int k = out ? s.out_sm : s.in_sm;
      EXPECT_EQ(bus.Fpwr(s.station, e::reg::Fmmu(static_cast<int>(f)),
                         FmmuBlock(out ? s.out_logical : s.in_logical,
                                   static_cast<std::uint16_t>(s.sm_bytes[k]), sm[k].start,
                                   out ? 2 : 1))  // outputs: write, inputs: read
                    .wkc,
                1);
    }
  }
  // DC: latch, then the master's computation (dc.h) of the delays per hop and of the offsets
  // against the first DC slave.
  EXPECT_EQ(bus.Bwr(e::reg::kDcReceiveTime, {0, 0, 0, 0}).wkc, n);
  std::vector<e::DcLatch> latches;
  for (const Learned& s : slaves) {
    e::DcLatch& l = latches.emplace_back();
    l.dc = s.dc;
    if (!s.dc) continue;
    const Reply r = bus.Fprd(s.station, e::reg::kDcReceiveTime, 0x20);
    for (int p = 0; p < 4; ++p) l.port_ns[p] = e::GetU32(r.data.data() + 4 * p);
    l.unit_ns = e::GetU64(r.data.data() + 0x18);
    l.dl_status = bus.Fprd(s.station, e::reg::kDlStatus, 2).u16();
  }
  const std::vector<e::DcTiming> t = e::ComputeDcTimings(latches);
  // Behind the compact drive: two DC-less slaves still forward the frame (2 × 2 hops back).
  EXPECT_EQ(t[0].loop_ns, 2 * 3 * 400);
  EXPECT_EQ(t[1].loop_ns, 2 * 2 * 400);
  EXPECT_EQ(t[1].delay_ns, 400) << "one hop";
  Bytes offset(8, 0);
  e::PutU64(offset.data(), t[1].offset_ns);
  bus.Fpwr(Station(1), e::reg::kDcSystemTimeOffset, offset);
  bus.Fpwr(Station(1), e::reg::kDcSystemTimeDelay,
           TestBus::U32(static_cast<std::uint32_t>(t[1].delay_ns)));
  const std::uint64_t sys0 = e::GetU64(bus.Fprd(Station(0), e::reg::kDcSystemTime, 8).data.data());
  const std::uint64_t sys1 = e::GetU64(bus.Fprd(Station(1), e::reg::kDcSystemTime, 8).data.data());
  EXPECT_EQ(sys1 - sys0, 400u) << "one clock: slave 1 reads it one hop later";
  // SYNC0 per the first DC operation mode's AssignActivate.
  for (const Learned& s : slaves) {
    if (!s.dc) continue;
    const e::SiiDcMode& dc = s.sii.dc_modes.at(0);
    EXPECT_EQ(dc.name, "DC SYNC0");
    bus.Fpwr(s.station, e::reg::kDcSync0Cycle, TestBus::U32(1000000));
    bus.Fpwr(s.station, e::reg::kDcActivation,
             {static_cast<std::uint8_t>(dc.assign_activate >> 8)});
  }
  for (const Learned& s : slaves) EXPECT_EQ(bus.RequestState(s.station, 0x04).first, 0x04);
  for (const Learned& s : slaves) EXPECT_EQ(bus.RequestState(s.station, 0x08).first, 0x08);
  // Cyclic: every slave reads and writes (+3 each); switch the drives on.
  Bytes image(logical - kLogicalBase, 0);
  std::vector<std::size_t> cws;
  for (const Learned& s : slaves) {
    if (s.drive) cws.push_back(s.out_logical - kLogicalBase + s.controlword);
  }
  EXPECT_EQ(SwitchOn(bus, image, cws).wkc, 3 * n);
  Reply r = Lrw(bus, image);
  for (const Learned& s : slaves) {
    if (!s.drive) continue;
    EXPECT_EQ(e::GetU16(r.data.data() + (s.in_logical - kLogicalBase) + s.statusword) & 0x6F, 0x27)
        << "Operation enabled at station " << s.station;
  }
}

}  // namespace
}  // namespace inkcell::ecat_sim
