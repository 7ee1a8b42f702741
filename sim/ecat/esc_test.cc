// ESC behaviour through hand-built frames: addressing and working counters per command type,
// SII reads, AL transitions (accepted, refused with their codes, error acknowledge), mailbox
// full/empty semantics, FMMU mapping of the LRW image, DC registers and the SM watchdog.
#include "sim/ecat/esc.h"

#include "gtest/gtest.h"
#include "sim/ecat/drive_slave.h"
#include "sim/ecat/io_slave.h"
#include "sim/ecat/slave_chain.h"
#include "sim/ecat/test_bus.h"

namespace inkcell::ecat_sim {
namespace {

using testing::BringUp;
using testing::Image;
using testing::Lrw;
using testing::Station;
using testing::TestBus;
namespace e = ::inkcell::ethercat;

std::pair<std::uint16_t, std::uint16_t> AlPair(std::uint16_t status, std::uint16_t code) {
  return {status, code};
}

std::unique_ptr<SlaveChain> MakeChain(int drives = 7, int io = 1) {
  SimOptions o;
  o.drives = drives;
  o.io = io;
  absl::StatusOr<std::unique_ptr<SlaveChain>> c = SlaveChain::Create(o);
  EXPECT_TRUE(c.ok()) << c.status();
  return std::move(*c);
}

TEST(EscTest, BroadcastCountsSlavesAndAutoIncrementAddressesEach) {
  auto chain = MakeChain();
  TestBus bus(*chain);
  testing::Reply r = bus.Brd(e::reg::kType, 2);
  EXPECT_EQ(r.wkc, 8);
  EXPECT_EQ(r.address & 0xffff, 8u) << "ADP counted up once per slave";
  for (int p = 0; p < 8; ++p) {
    testing::Reply w = bus.Apwr(p, e::reg::kStationAddress, TestBus::U16(Station(p)));
    EXPECT_EQ(w.wkc, 1);
    EXPECT_EQ(w.address & 0xffff, static_cast<std::uint16_t>(-p + 8));
  }
  for (int p = 0; p < 8; ++p) {
    EXPECT_EQ(bus.Aprd(p, e::reg::kStationAddress, 2).u16(), Station(p));
    EXPECT_EQ(bus.Fprd(Station(p), e::reg::kStationAddress, 2).u16(), Station(p));
  }
  EXPECT_EQ(bus.Fprd(0x2000, e::reg::kStationAddress, 2).wkc, 0) << "no such station";
  EXPECT_EQ(bus.Aprd(8, e::reg::kType, 2).wkc, 0) << "position beyond the chain";
  // DC feature only on the drives.
  EXPECT_EQ(bus.Fprd(Station(0), e::reg::kFeatures, 2).u16() & 0x0004, 0x0004);
  EXPECT_EQ(bus.Fprd(Station(7), e::reg::kFeatures, 2).u16() & 0x0004, 0);
  // BWR reaches all, BRD ORs.
  EXPECT_EQ(bus.Bwr(e::reg::kAlControl, TestBus::U16(0x0011)).wkc, 8);
  EXPECT_EQ(bus.Brd(e::reg::kAlStatus, 2).u16(), 0x0001);
}

TEST(EscTest, ReadWriteAndMultipleWriteCommandsCountPerEscRules) {
  auto chain = MakeChain(3, 1);
  TestBus bus(*chain);
  for (int p = 0; p < 4; ++p) bus.Apwr(p, e::reg::kStationAddress, TestBus::U16(Station(p)));
  // FPRW: +1 read, +2 write; the old value comes back, the new one is stored.
  bus.Fpwr(Station(1), e::reg::kDcSystemTimeDelay, TestBus::U32(111));
  testing::Reply rw =
      bus.Send(e::Command::kFprw, TestBus::Phys(Station(1), 0x0928), TestBus::U32(222));
  EXPECT_EQ(rw.wkc, 3);
  EXPECT_EQ(rw.u32(), 111u);
  EXPECT_EQ(bus.Fprd(Station(1), 0x0928, 4).u32(), 222u);
  EXPECT_EQ(bus.Send(e::Command::kAprw, TestBus::Phys(static_cast<std::uint16_t>(-2), 0x0928),
                     TestBus::U32(5))
                .wkc,
            3);
  EXPECT_EQ(bus.Send(e::Command::kBrw, TestBus::Phys(0, 0x0928), TestBus::U32(7)).wkc, 12);
  // FRMW at the first drive: it reads (+1), the 3 other slaves write (+1 each).
  testing::Reply fr = bus.Send(e::Command::kFrmw, TestBus::Phys(Station(0), e::reg::kDcSystemTime),
                               std::vector<std::uint8_t>(8, 0));
  EXPECT_EQ(fr.wkc, 4);
  EXPECT_GT(e::GetU64(fr.data.data()), 0u);
  testing::Reply ar = bus.Send(e::Command::kArmw,
                               TestBus::Phys(static_cast<std::uint16_t>(-1), e::reg::kDcSystemTime),
                               std::vector<std::uint8_t>(8, 0));
  EXPECT_EQ(ar.wkc, 4) << "ARMW at position 1: one reader + 3 writers";
  testing::Reply fr2 = bus.Send(e::Command::kFrmw, TestBus::Phys(Station(2), e::reg::kDcSystemTime),
                                std::vector<std::uint8_t>(8, 0));
  EXPECT_EQ(fr2.wkc, 4) << "FRMW at position 2: one reader + 3 writers";
  // NOP touches nobody.
  EXPECT_EQ(bus.Send(e::Command::kNop, 0, {0, 0}).wkc, 0);
}

TEST(EscTest, SiiReadsTheSoemWay) {
  auto chain = MakeChain(1, 1);
  TestBus bus(*chain);
  bus.Apwr(0, e::reg::kStationAddress, TestBus::U16(Station(0)));
  bus.Apwr(1, e::reg::kStationAddress, TestBus::U16(Station(1)));
  EXPECT_EQ(bus.SiiRead32(Station(0), e::sii::kVendorId), 0x00000ACEu);
  EXPECT_EQ(bus.SiiRead32(Station(0), e::sii::kProductCode), 0x00402001u);
  EXPECT_EQ(bus.SiiRead32(Station(0), e::sii::kRevision), 1u);
  const std::uint32_t rx = bus.SiiRead32(Station(0), e::sii::kRxMailboxOffset);
  EXPECT_EQ(rx & 0xffff, 0x1000u);
  EXPECT_EQ(rx >> 16, 128u);
  const std::uint32_t tx = bus.SiiRead32(Station(0), e::sii::kTxMailboxOffset);
  EXPECT_EQ(tx & 0xffff, 0x1080u);
  EXPECT_EQ(tx >> 16, 128u);
  EXPECT_EQ(bus.SiiRead32(Station(0), e::sii::kMailboxProtocols) & 0xffff, e::sii::kProtocolCoe);
  EXPECT_EQ(bus.SiiRead32(Station(0), e::sii::kCategories) & 0xffff, 10u) << "strings first";
  EXPECT_EQ(bus.SiiRead32(Station(1), e::sii::kVendorId), 0x00000ACEu);
  EXPECT_EQ(bus.SiiRead32(Station(1), e::sii::kProductCode), 0x00001001u);
  EXPECT_EQ(bus.SiiRead32(Station(1), e::sii::kMailboxProtocols) & 0xffff, 0u);
  EXPECT_EQ(bus.SiiRead32(Station(1), 0x0400), 0xFFFFFFFFu) << "beyond the EEPROM";
}

TEST(EscTest, AlTransitionsFollowTheRulesAndReportCodes) {
  auto chain = MakeChain(1, 1);
  TestBus bus(*chain);
  const std::uint16_t d = Station(0);
  const std::uint16_t io = Station(1);
  bus.Apwr(0, e::reg::kStationAddress, TestBus::U16(d));
  bus.Apwr(1, e::reg::kStationAddress, TestBus::U16(io));
  // INIT → SAFE-OP skips PRE-OP: refused, error flag, 0x0011.
  EXPECT_EQ(bus.RequestState(d, 0x04), AlPair(0x11, 0x11));
  // Unacknowledged error: a request to go up is ignored.
  EXPECT_EQ(bus.RequestState(d, 0x02).first, 0x11);
  // Acknowledged, but the mailbox SMs are not configured: 0x0016.
  EXPECT_EQ(bus.RequestState(d, 0x12), AlPair(0x11, 0x16));
  bus.ConfigureMailbox(d);
  EXPECT_EQ(bus.RequestState(d, 0x12), AlPair(0x02, 0));
  EXPECT_EQ(bus.RequestState(d, 0x08).second, 0x11) << "PRE-OP → OP is not allowed";
  EXPECT_EQ(bus.RequestState(d, 0x15).second, 0x12) << "unknown state 5";
  // SAFE-OP with no process-data SMs: outputs refused first (0x001D).
  EXPECT_EQ(bus.RequestState(d, 0x14), AlPair(0x12, 0x1D));
  // SM2 right, SM3 with the wrong length: 0x001E.
  std::vector<std::uint8_t> sm = testing::ProcessDataSms(0x1100, 6, 0x1180, 8);
  bus.Fpwr(d, e::reg::Sm(2), sm);
  EXPECT_EQ(bus.RequestState(d, 0x14).second, 0x1E);
  e::PutU16(sm.data() + 10, 10);
  bus.Fpwr(d, e::reg::Sm(2), sm);
  EXPECT_EQ(bus.RequestState(d, 0x14), AlPair(0x04, 0));
  // OP needs SYNC0.
  EXPECT_EQ(bus.RequestState(d, 0x08), AlPair(0x14, 0x30));
  testing::EnableSync0(bus, 1);
  EXPECT_EQ(bus.RequestState(d, 0x18), AlPair(0x08, 0));
  // Down is always allowed; INIT empties the mailbox state.
  EXPECT_EQ(bus.RequestState(d, 0x02).first, 0x02);
  EXPECT_EQ(bus.RequestState(d, 0x01).first, 0x01);
  // The I/O slave: no mailbox check, its own SM sizes.
  EXPECT_EQ(bus.RequestState(io, 0x02).first, 0x02);
  EXPECT_EQ(bus.RequestState(io, 0x04).second, 0x1D);
  std::vector<std::uint8_t> iosm = testing::ProcessDataSms(0x1000, 1, 0x1080, 1);
  bus.Fpwr(io, e::reg::Sm(2), iosm);
  EXPECT_EQ(bus.RequestState(io, 0x14), AlPair(0x04, 0));
  EXPECT_EQ(bus.RequestState(io, 0x08).first, 0x08) << "no DC needed on the I/O slave";
}

TEST(EscTest, MailboxReadOfEmptySm1DoesNotCount) {
  auto chain = MakeChain(1, 0);
  TestBus bus(*chain);
  bus.Apwr(0, e::reg::kStationAddress, TestBus::U16(Station(0)));
  bus.ConfigureMailbox(Station(0));
  ASSERT_EQ(bus.RequestState(Station(0), 0x02).first, 0x02);
  EXPECT_EQ(bus.Fprd(Station(0), 0x1080, 128).wkc, 0) << "empty mailbox";
  std::vector<std::uint8_t> v;
  EXPECT_EQ(bus.SdoRead(Station(0), e::obj::kDeviceType, 0, v), 0u);
  EXPECT_EQ(bus.Fprd(Station(0), e::reg::Sm(1) + 5, 1).data[0] & 0x08, 0) << "emptied by read";
  EXPECT_EQ(bus.Fprd(Station(0), 0x1080, 128).wkc, 0);
}

TEST(EscTest, LrwMapsTheImageThroughFmmusWithContractWkc) {
  auto chain = MakeChain();
  TestBus bus(*chain);
  Image img = BringUp(bus, 7, 1);
  ASSERT_EQ(img.out_bytes, 43u);
  ASSERT_EQ(img.in_bytes, 71u);
  std::vector<std::uint8_t> image(img.out_bytes + img.in_bytes, 0);
  image[img.IoOut(7)] = kIoValveBit;
  testing::Reply r = Lrw(bus, image);
  EXPECT_EQ(r.wkc, 24);
  for (int a = 0; a < 7; ++a) {
    const std::uint16_t status = e::GetU16(r.data.data() + img.DriveIn(a));
    EXPECT_EQ(status & 0x4F, 0x40) << "switch on disabled, axis " << a;
  }
  EXPECT_TRUE(chain->io(0).valve_on());
  r = Lrw(bus, image);
  EXPECT_EQ(r.data[img.IoIn(7)] & kIoValveEchoBit, kIoValveEchoBit);
  // LRD and LWR count the one direction each.
  EXPECT_EQ(bus.Send(e::Command::kLrd, testing::kLogicalBase, image).wkc, 8);
  EXPECT_EQ(bus.Send(e::Command::kLwr, testing::kLogicalBase, image).wkc, 8);
  // A datagram covering only part of the image touches only those slaves.
  EXPECT_EQ(bus.Send(e::Command::kLrw, testing::kLogicalBase, std::vector<std::uint8_t>(12, 0)).wkc,
            4);
  // SAFE-OP: inputs only (8).
  for (int p = 0; p < 8; ++p) bus.RequestState(Station(p), 0x04);
  EXPECT_EQ(Lrw(bus, image).wkc, 8);
  EXPECT_FALSE(chain->io(0).valve_on());
}

TEST(EscTest, DcRegistersRunOnTheChainClock) {
  auto chain = MakeChain(2, 0);
  TestBus bus(*chain);
  bus.Apwr(0, e::reg::kStationAddress, TestBus::U16(Station(0)));
  bus.Apwr(1, e::reg::kStationAddress, TestBus::U16(Station(1)));
  const std::uint64_t t0 = e::GetU64(bus.Fprd(Station(0), e::reg::kDcSystemTime, 8).data.data());
  bus.Advance(5000);
  const std::uint64_t t1 = e::GetU64(bus.Fprd(Station(0), e::reg::kDcSystemTime, 8).data.data());
  EXPECT_EQ(t1 - t0, 5000u);
  bus.Fpwr(Station(1), e::reg::kDcSystemTimeOffset,
           std::vector<std::uint8_t>{0x10, 0, 0, 0, 0, 0, 0, 0});
  const std::uint64_t t2 = e::GetU64(bus.Fprd(Station(1), e::reg::kDcSystemTime, 8).data.data());
  EXPECT_EQ(t2, t1 + 150 + 150 + 16)
      << "local clock offset of position 1, one hop of 150 ns, plus the offset";
}

TEST(EscTest, DlStatusAndPortDescriptorFollowTheChainPosition) {
  auto chain = MakeChain(2, 1);
  TestBus bus(*chain);
  for (int p = 0; p < 3; ++p) bus.Apwr(p, e::reg::kStationAddress, TestBus::U16(Station(p)));
  // PDI operational + watchdog ok; port 0 link + communication; port 1 likewise where a
  // neighbour follows, else loop closed; ports 2 and 3 (not implemented) closed.
  EXPECT_EQ(bus.Fprd(Station(0), e::reg::kDlStatus, 2).u16(), 0x5A33) << "first";
  EXPECT_EQ(bus.Fprd(Station(1), e::reg::kDlStatus, 2).u16(), 0x5A33) << "middle";
  EXPECT_EQ(bus.Fprd(Station(2), e::reg::kDlStatus, 2).u16(), 0x5613) << "last";
  for (int p = 0; p < 3; ++p) {
    EXPECT_EQ(bus.Fprd(Station(p), 0x0007, 1).data[0], 0x0F) << "ports 0 and 1 MII, 2 and 3 none";
  }
  auto single = MakeChain(1, 0);
  TestBus one(*single);
  EXPECT_EQ(one.Aprd(0, e::reg::kDlStatus, 2).u16(), 0x5613);
}

// The propagation delays a master measures the ETG.1000.4 way: latch the receive times with a
// write to 0x0900, then per slave delay = parent's delay + (parent's loop time − own loop
// time) / 2, the loop time being port 1 − port 0 receive time (0 at the end of the line).
TEST(EscTest, ReceiveTimesGiveTheConfiguredDelayPerHop) {
  for (std::int64_t hop : {100, 400, 800}) {
    SimOptions o;
    o.drives = 5;
    o.io = 0;
    o.dc_hop_delay_ns = hop;
    auto chain = std::move(*SlaveChain::Create(o));
    TestBus bus(*chain);
    for (int p = 0; p < 5; ++p) bus.Apwr(p, e::reg::kStationAddress, TestBus::U16(Station(p)));
    EXPECT_EQ(bus.Bwr(0x0900, {0, 0, 0, 0}).wkc, 5);
    std::int64_t loop[5];
    for (int p = 0; p < 5; ++p) {
      testing::Reply r = bus.Fprd(Station(p), 0x0900, 8);
      const std::uint32_t t0 = e::GetU32(r.data.data());
      const std::uint32_t t1 = e::GetU32(r.data.data() + 4);
      loop[p] = p < 4 ? static_cast<std::int64_t>(t1 - t0) : 0;
      EXPECT_EQ(p < 4 ? loop[p] : t1, p < 4 ? 2 * (4 - p) * hop : 0) << "position " << p;
    }
    std::int64_t delay = 0;
    for (int p = 1; p < 5; ++p) {
      delay += (loop[p - 1] - loop[p]) / 2;
      EXPECT_EQ(delay, p * hop) << "position " << p;
    }
  }
}

TEST(EscTest, AnEscWithoutDcReadsItsDcRegistersAsZeroAndIgnoresWrites) {
  auto chain = MakeChain(1, 1);
  TestBus bus(*chain);
  for (int p = 0; p < 2; ++p) bus.Apwr(p, e::reg::kStationAddress, TestBus::U16(Station(p)));
  EXPECT_EQ(bus.Bwr(0x0900, {0, 0, 0, 0}).wkc, 2) << "the working counter still counts";
  testing::Reply r = bus.Fprd(Station(1), e::reg::kDcSystemTime, 8);
  EXPECT_EQ(r.wkc, 1);
  EXPECT_EQ(r.data, std::vector<std::uint8_t>(8, 0));
  EXPECT_EQ(bus.Fpwr(Station(1), e::reg::kDcSystemTimeOffset, {1, 2, 3, 4, 5, 6, 7, 8}).wkc, 1);
  EXPECT_EQ(bus.Fprd(Station(1), e::reg::kDcSystemTimeOffset, 8).data,
            std::vector<std::uint8_t>(8, 0));
  EXPECT_EQ(bus.Fprd(Station(1), 0x0900, 16).data, std::vector<std::uint8_t>(16, 0));
  EXPECT_EQ(bus.Fprd(Station(1), e::reg::kDcSync0Cycle, 4).u32(), 0u);
  // FRMW of the reference clock: the drive reads, the I/O slave "writes" (ignored), WKC 2.
  testing::Reply f = bus.Send(e::Command::kFrmw, TestBus::Phys(Station(0), e::reg::kDcSystemTime),
                              std::vector<std::uint8_t>(8, 0));
  EXPECT_EQ(f.wkc, 2);
  EXPECT_NE(e::GetU64(f.data.data()), 0u);
  EXPECT_EQ(bus.Fprd(Station(1), e::reg::kDcSystemTime, 8).data, std::vector<std::uint8_t>(8, 0));
  // BRD of the system time ORs nothing in from the DC-less slave.
  const std::uint64_t drive_time =
      e::GetU64(bus.Fprd(Station(0), e::reg::kDcSystemTime, 8).data.data());
  EXPECT_EQ(e::GetU64(bus.Brd(e::reg::kDcSystemTime, 8).data.data()), drive_time);
}

TEST(EscTest, WatchdogDropsToSafeOpAndStopsOutputs) {
  auto chain = MakeChain(1, 1);
  TestBus bus(*chain);
  Image img = BringUp(bus, 1, 1);
  std::vector<std::uint8_t> image(img.out_bytes + img.in_bytes, 0);
  // Enable the drive and open the valve.
  image[img.IoOut(1)] = 1;
  testing::SwitchOn(bus, image);
  ASSERT_EQ(chain->drive(0).model().state(), Cia402State::kOperationEnabled);
  ASSERT_TRUE(chain->io(0).valve_on());
  EXPECT_EQ(chain->slave(0).WatchdogTimeNs(), 100000000);
  bus.Advance(99000000);  // 99 ms + the LRW's 1 ms: still exactly 100 ms
  chain->CheckWatchdogs(bus.now());
  EXPECT_EQ(chain->slave(0).al_state(), e::AlState::kOp);
  bus.Advance(2000000);
  chain->CheckWatchdogs(bus.now());
  for (int p = 0; p < 2; ++p) {
    EXPECT_EQ(chain->slave(p).al_state(), e::AlState::kSafeOp);
    EXPECT_TRUE(chain->slave(p).al_error());
    EXPECT_EQ(chain->slave(p).al_code(), e::al_code::kSmWatchdog);
  }
  EXPECT_FALSE(chain->io(0).valve_on());
  EXPECT_EQ(Lrw(bus, image).wkc, 2) << "inputs only";
  EXPECT_EQ(chain->drive(0).model().state(), Cia402State::kFault);
  EXPECT_EQ(chain->drive(0).model().error_code(), drive_error::kCommunication);
  // Going back to OP needs the error acknowledged.
  EXPECT_EQ(bus.RequestState(Station(0), 0x08).first, 0x14);
  EXPECT_EQ(bus.RequestState(Station(0), 0x18).first, 0x08);
}

TEST(EscTest, ADriveLeftInInitHasFinishedItsFaultReaction) {
  auto chain = MakeChain(1, 0);
  TestBus bus(*chain);
  Image img = BringUp(bus, 1, 0);
  std::vector<std::uint8_t> image(img.out_bytes + img.in_bytes, 0);
  testing::SwitchOn(bus, image);
  ASSERT_EQ(chain->drive(0).model().state(), Cia402State::kOperationEnabled);
  // The master goes straight to INIT (as a new bring-up does): no LRW follows.
  EXPECT_EQ(bus.RequestState(Station(0), 0x01).first, 0x01);
  EXPECT_EQ(chain->drive(0).model().state(), Cia402State::kFault);
  EXPECT_EQ(chain->drive(0).model().error_code(), drive_error::kCommunication);
  EXPECT_DOUBLE_EQ(chain->drive(0).model().velocity(), 0.0);
  // The statusword over SDO says Fault (0x0008 + remote), not Fault reaction active.
  bus.ConfigureMailbox(Station(0));
  EXPECT_EQ(bus.RequestState(Station(0), 0x02).first, 0x02);
  std::vector<std::uint8_t> sw;
  EXPECT_EQ(bus.SdoRead(Station(0), e::obj::kStatusword, 0, sw), 0u);
  EXPECT_EQ(e::GetU16(sw.data()), 0x0208);
}

// ETG.1000.4 mailbox repeat: the master toggles SM1's repeat request (0x080E bit 1) when a
// mailbox read got lost; the slave puts the last message read back into SM1 (an unread newer
// one waits behind it) and acknowledges with the same value in 0x080F bit 1.
TEST(EscTest, MailboxRepeatPutsTheLastMessageBackAndIsAcknowledged) {
  auto chain = MakeChain(1, 0);
  TestBus bus(*chain);
  bus.Apwr(0, e::reg::kStationAddress, TestBus::U16(Station(0)));
  bus.ConfigureMailbox(Station(0));
  ASSERT_EQ(bus.RequestState(Station(0), 0x02).first, 0x02);
  EXPECT_EQ(bus.Fprd(Station(0), 0x080F, 1).data[0], 0x00);
  std::vector<std::uint8_t> v;
  ASSERT_EQ(bus.SdoRead(Station(0), e::obj::kStatusword, 0, v), 0u);
  // The reply was read (SM1 empty now); as if that read got lost, ask for a repeat.
  EXPECT_EQ(bus.Fprd(Station(0), 0x080D, 1).data[0] & 0x08, 0);
  const std::vector<std::uint8_t> first = [&] {
    // What the master got: recover it through the repeat.
    EXPECT_EQ(bus.Fpwr(Station(0), 0x080E, {0x03}).wkc, 1);
    EXPECT_EQ(bus.Fprd(Station(0), 0x080F, 1).data[0], 0x02) << "acknowledged";
    EXPECT_EQ(bus.Fprd(Station(0), 0x080D, 1).data[0] & 0x08, 0x08) << "SM1 full again";
    return bus.Fprd(Station(0), 0x1080, 128).data;
  }();
  absl::StatusOr<e::CoeMailbox> m = e::DecodeCoeMailbox(first);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->sdo[0], 0x4B) << "the expedited 2-byte upload response";
  EXPECT_EQ(e::GetU16(m->sdo.data() + 1), e::obj::kStatusword);
  // Writing the same value again is no new request.
  EXPECT_EQ(bus.Fpwr(Station(0), 0x080E, {0x03}).wkc, 1);
  EXPECT_EQ(bus.Fprd(Station(0), 0x1080, 128).wkc, 0) << "nothing repeated";
  // A newer unread reply waits behind the repeated one.
  e::CoeMailbox req;
  req.counter = 5;
  req.service = e::coe::kSdoRequest;
  req.sdo = e::SdoUploadRequest(e::obj::kDeviceType, 0);
  std::vector<std::uint8_t> bytes;
  ASSERT_TRUE(e::EncodeCoeMailbox(req, 128, bytes).ok());
  EXPECT_EQ(bus.Fpwr(Station(0), 0x1000, bytes).wkc, 1);
  EXPECT_EQ(bus.Fpwr(Station(0), 0x080E, {0x01}).wkc, 1);  // toggle back: a request too
  EXPECT_EQ(bus.Fprd(Station(0), 0x080F, 1).data[0], 0x00);
  EXPECT_EQ(bus.Fprd(Station(0), 0x1080, 128).data, first);
  absl::StatusOr<e::CoeMailbox> newer = e::DecodeCoeMailbox(bus.Fprd(Station(0), 0x1080, 128).data);
  ASSERT_TRUE(newer.ok()) << newer.status();
  EXPECT_EQ(e::GetU16(newer->sdo.data() + 1), e::obj::kDeviceType);
  // The master cannot overwrite the acknowledge byte.
  std::vector<std::uint8_t> sm1 = testing::SmBlock(0x1080, 128, e::sm::kMailboxIn);
  sm1[6] = 0x03;
  EXPECT_EQ(bus.Fpwr(Station(0), e::reg::Sm(1), sm1).wkc, 1);
  EXPECT_EQ(bus.Fprd(Station(0), 0x080F, 1).data[0], 0x02);
}

// A register FMMU (here the mailbox status, SM1 status 0x080D, as SOEM and IgH map it) works in
// every AL state, bit-exact; process data SMs stay gated by the state.
TEST(EscTest, RegisterFmmusWorkInEveryStateAndBitExact) {
  auto chain = MakeChain(1, 0);
  TestBus bus(*chain);
  bus.Apwr(0, e::reg::kStationAddress, TestBus::U16(Station(0)));
  bus.ConfigureMailbox(Station(0));
  // FMMU 1: logical 0x00090001 bit 5 ← 0x080D bit 3; FMMU 2: logical 0x00090000 ← 0x080D.
  std::vector<std::uint8_t> fm = testing::FmmuBlock(0x00090001, 1, 0x080D, 1, 5, 5, 3);
  const std::vector<std::uint8_t> fm2 = testing::FmmuBlock(0x00090000, 1, 0x080D, 1);
  fm.insert(fm.end(), fm2.begin(), fm2.end());
  EXPECT_EQ(bus.Fpwr(Station(0), e::reg::Fmmu(1), fm).wkc, 1);
  auto lrd = [&] { return bus.Send(e::Command::kLrd, 0x00090000, {0x00, 0x41}); };
  testing::Reply r = lrd();
  EXPECT_EQ(r.wkc, 1) << "INIT";
  EXPECT_EQ(r.data, (std::vector<std::uint8_t>{0x00, 0x41})) << "mailbox empty; other bits kept";
  ASSERT_EQ(bus.RequestState(Station(0), 0x02).first, 0x02);
  // A reply waiting in SM1: status bit 3.
  e::CoeMailbox req;
  req.counter = 1;
  req.service = e::coe::kSdoRequest;
  req.sdo = e::SdoUploadRequest(e::obj::kStatusword, 0);
  std::vector<std::uint8_t> bytes;
  ASSERT_TRUE(e::EncodeCoeMailbox(req, 128, bytes).ok());
  bus.Fpwr(Station(0), 0x1000, bytes);
  r = lrd();
  EXPECT_EQ(r.wkc, 1) << "PRE-OP";
  EXPECT_EQ(r.data[0], bus.Fprd(Station(0), 0x080D, 1).data[0]);
  EXPECT_EQ(r.data[0] & 0x08, 0x08);
  EXPECT_EQ(r.data[1], 0x41 | 0x20) << "bit 3 of 0x080D lands in bit 5";
  bus.Fprd(Station(0), 0x1080, 128);
  r = lrd();
  EXPECT_EQ(r.data, (std::vector<std::uint8_t>{0x00, 0x41})) << "emptied";
  // A write FMMU onto plain memory in PRE-OP.
  const std::vector<std::uint8_t> w = testing::FmmuBlock(0x000A0000, 2, 0x1400, 2);
  bus.Fpwr(Station(0), e::reg::Fmmu(0), w);
  EXPECT_EQ(bus.Send(e::Command::kLwr, 0x000A0000, {0xAB, 0xCD}).wkc, 1);
  EXPECT_EQ(bus.Fprd(Station(0), 0x1400, 2).u16(), 0xCDAB);
}

TEST(EscTest, FreeRunGoesToOpWithoutSync0) {
  auto chain = MakeChain(1, 0);
  TestBus bus(*chain);
  bus.Apwr(0, e::reg::kStationAddress, TestBus::U16(Station(0)));
  bus.ConfigureMailbox(Station(0));
  ASSERT_EQ(bus.RequestState(Station(0), 0x02).first, 0x02);
  std::vector<std::uint8_t> v;
  EXPECT_EQ(bus.SdoRead(Station(0), e::obj::kSyncOutput, 1, v), 0u);
  EXPECT_EQ(v, (std::vector<std::uint8_t>{0x02, 0x00})) << "default: DC SYNC0";
  EXPECT_EQ(bus.SdoRead(Station(0), e::obj::kSyncOutput, 4, v), 0u);
  EXPECT_EQ(v, (std::vector<std::uint8_t>{0x07, 0x00})) << "free run, SM sync, DC SYNC0";
  EXPECT_EQ(bus.SdoWrite(Station(0), e::obj::kModesOfOperation, 0, {8}), 0u);
  testing::Image img;
  testing::ConfigureProcessData(bus, 1, 0, img);
  ASSERT_EQ(bus.RequestState(Station(0), 0x04).first, 0x04);
  // DC SYNC0 configured but not active: refused.
  EXPECT_EQ(bus.RequestState(Station(0), 0x08), AlPair(0x14, e::al_code::kInvalidDcSync));
  EXPECT_EQ(bus.RequestState(Station(0), 0x14).first, 0x04);
  // Free run with a 2 ms local cycle: OP without SYNC0.
  EXPECT_EQ(bus.SdoWrite(Station(0), e::obj::kSyncOutput, 1, TestBus::U16(0)), 0u);
  EXPECT_EQ(bus.SdoWrite(Station(0), e::obj::kSyncOutput, 2, TestBus::U32(2000000)), 0u);
  EXPECT_EQ(bus.RequestState(Station(0), 0x08), AlPair(0x08, 0));
  EXPECT_EQ(chain->drive(0).CycleNs(), 2000000);
  std::vector<std::uint8_t> image(img.out_bytes + img.in_bytes, 0);
  EXPECT_EQ(testing::SwitchOn(bus, image).wkc, 3);
  EXPECT_EQ(chain->drive(0).model().state(), Cia402State::kOperationEnabled);
  // SM-synchronous (1) needs no DC either; SYNC1 (3) needs SYNC0 + SYNC1 activated.
  EXPECT_EQ(bus.RequestState(Station(0), 0x04).first, 0x04);
  EXPECT_EQ(bus.SdoWrite(Station(0), e::obj::kSyncOutput, 1, TestBus::U16(1)), 0u);
  EXPECT_EQ(bus.RequestState(Station(0), 0x08), AlPair(0x08, 0));
  EXPECT_EQ(bus.RequestState(Station(0), 0x04).first, 0x04);
  EXPECT_EQ(bus.SdoWrite(Station(0), e::obj::kSyncOutput, 1, TestBus::U16(3)), 0u);
  testing::EnableSync0(bus, 1);
  EXPECT_EQ(bus.RequestState(Station(0), 0x08), AlPair(0x14, e::al_code::kInvalidDcSync));
  bus.Fpwr(Station(0), e::reg::kDcActivation, {0x07});
  EXPECT_EQ(bus.RequestState(Station(0), 0x18), AlPair(0x08, 0));
}

TEST(EscTest, WatchdogZeroDisablesIt) {
  auto chain = MakeChain(0, 1);
  TestBus bus(*chain);
  Image img = BringUp(bus, 0, 1);
  bus.Fpwr(Station(0), e::reg::kWatchdogProcessData, TestBus::U16(0));
  Lrw(bus, std::vector<std::uint8_t>(2, 0));
  bus.Advance(1000000000);
  chain->CheckWatchdogs(bus.now());
  EXPECT_EQ(chain->slave(0).al_state(), e::AlState::kOp);
  (void)img;
}

}  // namespace
}  // namespace inkcell::ecat_sim
