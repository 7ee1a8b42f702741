// The SDO server and the drive's object dictionary, over the real mailbox path (FPWR SM0 /
// FPRD SM1 through the chain) and directly: expedited and segmented transfers both ways,
// toggle errors, aborts, PDO remapping and its effect on the SAFE-OP check, mailbox retries.
#include "sim/ecat/sdo_server.h"

#include <string>

#include "gtest/gtest.h"
#include "services/motion/ethercat/mailbox.h"
#include "sim/ecat/drive_slave.h"
#include "sim/ecat/slave_chain.h"
#include "sim/ecat/test_bus.h"

namespace inkcell::ecat_sim {
namespace {

using testing::Station;
using testing::TestBus;
namespace e = ::inkcell::ethercat;
namespace sdo = ::inkcell::ethercat::sdo;

class SdoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    SimOptions o;
    o.drives = 2;
    o.io = 0;
    chain_ = std::move(*SlaveChain::Create(o));
    bus_ = std::make_unique<TestBus>(*chain_);
    for (int p = 0; p < 2; ++p) {
      bus_->Apwr(p, e::reg::kStationAddress, TestBus::U16(Station(p)));
      bus_->ConfigureMailbox(Station(p));
      ASSERT_EQ(bus_->RequestState(Station(p), 0x02).first, 0x02);
    }
  }
  std::vector<std::uint8_t> Download(std::uint16_t index, std::uint8_t sub, const std::string& s,
                                     bool data_in_init) {
    std::vector<std::uint8_t> bytes(s.begin(), s.end());
    const std::uint16_t st = Station(0);
    std::vector<std::uint8_t> r;
    if (data_in_init) {
      return bus_->Mailbox(
          st, e::SdoDownloadNormal(index, sub, static_cast<std::uint32_t>(bytes.size()), bytes));
    }
    r = bus_->Mailbox(
        st, e::SdoDownloadNormal(index, sub, static_cast<std::uint32_t>(bytes.size()), {}));
    if (r.empty() || r[0] != sdo::kDownloadResponse) return r;
    bool toggle = false;
    for (std::size_t at = 0; at < bytes.size(); at += 7) {
      const std::size_t n = std::min<std::size_t>(7, bytes.size() - at);
      const bool last = at + n >= bytes.size();
      r = bus_->Mailbox(st, e::SdoDownloadSegment(
                                toggle, last, std::span<const std::uint8_t>(bytes.data() + at, n)));
      if (r.empty() || r[0] == sdo::kAbort) return r;
      EXPECT_EQ(r[0], sdo::kDownloadSegmentResponse | (toggle ? sdo::kToggle : 0));
      toggle = !toggle;
    }
    return r;
  }
  std::string ReadString(std::uint16_t index, std::uint8_t sub) {
    std::vector<std::uint8_t> v;
    EXPECT_EQ(bus_->SdoRead(Station(0), index, sub, v), 0u);
    return std::string(v.begin(), v.end());
  }
  std::unique_ptr<SlaveChain> chain_;
  std::unique_ptr<TestBus> bus_;
};

TEST_F(SdoTest, ExpeditedUploadAndDownload) {
  std::vector<std::uint8_t> v;
  ASSERT_EQ(bus_->SdoRead(Station(0), e::obj::kDeviceType, 0, v), 0u);
  EXPECT_EQ(e::GetU32(v.data()), kDeviceTypeCsp);
  ASSERT_EQ(bus_->SdoRead(Station(1), 0x1018, 4, v), 0u);
  EXPECT_EQ(e::GetU32(v.data()), 2u) << "serial = position + 1";
  EXPECT_EQ(bus_->SdoWrite(Station(0), e::obj::kModesOfOperation, 0, {8}), 0u);
  ASSERT_EQ(bus_->SdoRead(Station(0), e::obj::kModesOfOperation, 0, v), 0u);
  EXPECT_EQ(v, std::vector<std::uint8_t>{8});
  EXPECT_EQ(bus_->SdoWrite(Station(0), e::obj::kFollowingErrorWindow, 0, TestBus::U32(4000)), 0u);
  EXPECT_EQ(chain_->drive(0).od().GetInt(e::obj::kFollowingErrorWindow, 0), 4000);
  EXPECT_EQ(chain_->drive(1).od().GetInt(e::obj::kFollowingErrorWindow, 0), 10000)
      << "each drive has its own dictionary";
  EXPECT_EQ(bus_->SdoWrite(Station(0), e::obj::kSyncOutput, 1, TestBus::U16(2)), 0u);
}

TEST_F(SdoTest, SegmentedUploadOfTheDeviceName) {
  EXPECT_EQ(ReadString(0x1008, 0), "inkcell CSP drive");
  // The init response carries only the size; the data come in 7-byte toggled segments.
  std::vector<std::uint8_t> r = bus_->Mailbox(Station(0), e::SdoUploadRequest(0x1008, 0));
  ASSERT_EQ(r.size(), 8u);
  EXPECT_EQ(r[0], sdo::kUploadResponseNormal);
  EXPECT_EQ(e::GetU32(r.data() + 4), 17u);
  for (int k = 0; k < 3; ++k) {
    r = bus_->Mailbox(Station(0), e::SdoUploadSegmentRequest(k % 2 == 1));
    EXPECT_EQ((r[0] & sdo::kToggle) != 0, k % 2 == 1);
    EXPECT_EQ((r[0] & sdo::kLastSegment) != 0, k == 2);
  }
}

TEST_F(SdoTest, SegmentedDownloadOfTheAxisNameBothWays) {
  EXPECT_EQ(ReadString(0x2000, 0), "q1");
  std::vector<std::uint8_t> r = Download(0x2000, 0, "q3-shoulder-elbow", false);
  ASSERT_FALSE(r.empty());
  EXPECT_NE(r[0], sdo::kAbort);
  EXPECT_EQ(ReadString(0x2000, 0), "q3-shoulder-elbow");
  r = Download(0x2000, 0, "q3", true);  // SOEM style: all data in the init message
  EXPECT_EQ(r[0], sdo::kDownloadResponse);
  EXPECT_EQ(ReadString(0x2000, 0), "q3");
  r = Download(0x2000, 0, std::string(33, 'x'), false);
  ASSERT_EQ(r[0], sdo::kAbort);
  EXPECT_EQ(e::GetU32(r.data() + 4), kAbortLengthTooHigh);
  EXPECT_EQ(ReadString(0x2000, 0), "q3") << "a refused write leaves the value";
}

TEST_F(SdoTest, ToggleErrorsAbort) {
  const std::uint16_t st = Station(0);
  std::vector<std::uint8_t> r = bus_->Mailbox(st, e::SdoDownloadNormal(0x2000, 0, 10, {}));
  ASSERT_EQ(r[0], sdo::kDownloadResponse);
  const std::vector<std::uint8_t> seg = {'a', 'b', 'c', 'd', 'e', 'f', 'g'};
  r = bus_->Mailbox(st, e::SdoDownloadSegment(/*toggle=*/true, false, seg));
  ASSERT_EQ(r[0], sdo::kAbort);
  EXPECT_EQ(e::GetU32(r.data() + 4), sdo::kAbortToggle);
  // The transfer is gone: another segment is out of sequence.
  r = bus_->Mailbox(st, e::SdoDownloadSegment(false, true, seg));
  EXPECT_EQ(e::GetU32(r.data() + 4), sdo::kAbortUnknownCommand);
  // Upload: the second segment must toggle.
  r = bus_->Mailbox(st, e::SdoUploadRequest(0x1008, 0));
  r = bus_->Mailbox(st, e::SdoUploadSegmentRequest(false));
  r = bus_->Mailbox(st, e::SdoUploadSegmentRequest(false));
  ASSERT_EQ(r[0], sdo::kAbort);
  EXPECT_EQ(e::GetU32(r.data() + 4), sdo::kAbortToggle);
}

TEST_F(SdoTest, AbortsForBadAccess) {
  const std::uint16_t st = Station(0);
  std::vector<std::uint8_t> v;
  EXPECT_EQ(bus_->SdoRead(st, 0x5555, 0, v), sdo::kAbortNoObject);
  EXPECT_EQ(bus_->SdoRead(st, e::obj::kSoftwareLimits, 9, v), sdo::kAbortNoSubindex);
  EXPECT_EQ(bus_->SdoWrite(st, e::obj::kStatusword, 0, TestBus::U16(1)), sdo::kAbortReadOnly);
  EXPECT_EQ(bus_->SdoWrite(st, e::obj::kDeviceType, 0, TestBus::U32(1)), sdo::kAbortReadOnly);
  EXPECT_EQ(bus_->SdoWrite(st, e::obj::kModesOfOperation, 0, {1}), sdo::kAbortValueRange);
  EXPECT_EQ(bus_->SdoWrite(st, e::obj::kModesOfOperation, 0, {8, 0}), sdo::kAbortLengthMismatch);
  EXPECT_EQ(bus_->SdoWrite(st, e::obj::kQuickStopOption, 0, TestBus::U16(9)),
            sdo::kAbortValueRange);
  EXPECT_EQ(bus_->SdoWrite(st, 0x7777, 1, {1}), sdo::kAbortNoObject);
  // An RxPDO entry that is not an Rx object, or of the wrong size, cannot be mapped.
  EXPECT_EQ(bus_->SdoWrite(st, e::obj::kRxPdoMap, 1, TestBus::U32(0x60410010)), kAbortNotMappable);
  EXPECT_EQ(bus_->SdoWrite(st, e::obj::kRxPdoMap, 1, TestBus::U32(0x607A0010)), kAbortNotMappable);
  EXPECT_EQ(bus_->SdoWrite(st, e::obj::kRxPdoAssign, 1, TestBus::U16(0x1601)),
            sdo::kAbortValueRange);
  // A client abort needs no answer and ends the transfer.
  EXPECT_TRUE(bus_->Mailbox(st, e::SdoAbortMessage(0x2000, 0, sdo::kAbortGeneral)).empty());
}

TEST_F(SdoTest, MappingWrittenTheContractWaySizesTheProcessData) {
  const std::uint16_t st = Station(0);
  auto w8 = [&](std::uint16_t i, std::uint8_t s, std::uint8_t v) {
    EXPECT_EQ(bus_->SdoWrite(st, i, s, {v}), 0u) << std::hex << i << ":" << int(s);
  };
  w8(e::obj::kTxPdoAssign, 0, 0);
  w8(e::obj::kTxPdoMap, 0, 0);
  EXPECT_EQ(bus_->SdoWrite(st, e::obj::kTxPdoMap, 1, TestBus::U32(0x60410010)), 0u);
  EXPECT_EQ(bus_->SdoWrite(st, e::obj::kTxPdoMap, 2, TestBus::U32(0x60640020)), 0u);
  w8(e::obj::kTxPdoMap, 0, 2);
  EXPECT_EQ(bus_->SdoWrite(st, e::obj::kTxPdoAssign, 1, TestBus::U16(0x1A00)), 0u);
  w8(e::obj::kTxPdoAssign, 0, 1);
  EXPECT_EQ(chain_->drive(0).TxBytes(), 6u);
  EXPECT_EQ(chain_->drive(0).RxBytes(), 6u);
  // A count naming an empty entry is refused.
  EXPECT_EQ(bus_->SdoWrite(st, e::obj::kTxPdoMap, 0, {5}), kAbortNotMappable);
  // SAFE-OP with the old 10-byte SM3 is refused with 0x001E, with 6 bytes accepted.
  std::vector<std::uint8_t> sm = testing::ProcessDataSms(0x1100, 6, 0x1180, 10);
  bus_->Fpwr(st, e::reg::Sm(2), sm);
  EXPECT_EQ(bus_->RequestState(st, 0x04).second, e::al_code::kInvalidInputConfig);
  e::PutU16(sm.data() + 10, 6);
  bus_->Fpwr(st, e::reg::Sm(2), sm);
  EXPECT_EQ(bus_->RequestState(st, 0x14).first, 0x04);
  // Mapping objects are PRE-OP only.
  EXPECT_EQ(bus_->SdoWrite(st, e::obj::kTxPdoMap, 0, {2}), sdo::kAbortStateForbids);
  // Other objects stay writable.
  EXPECT_EQ(bus_->SdoWrite(st, e::obj::kFollowingErrorTimeout, 0, TestBus::U16(20)), 0u);
}

TEST_F(SdoTest, RepeatedMailboxCounterIsAnsweredAgainNotExecutedTwice) {
  const std::uint16_t st = Station(0);
  e::CoeMailbox m;
  m.counter = 5;
  m.service = e::coe::kSdoRequest;
  std::vector<std::uint8_t> bytes;
  auto send = [&]() {
    EXPECT_TRUE(e::EncodeCoeMailbox(m, 128, bytes).ok());
    bus_->Fpwr(st, 0x1000, bytes);
    return e::DecodeCoeMailbox(bus_->Fprd(st, 0x1080, 128).data)->sdo;
  };
  m.sdo = e::SdoUploadRequest(0x1008, 0);
  send();
  m.counter = 6;
  m.sdo = e::SdoUploadSegmentRequest(false);
  const std::vector<std::uint8_t> first = send();
  const std::vector<std::uint8_t> again = send();  // same counter: a retry
  EXPECT_EQ(first, again);
  m.counter = 7;
  m.sdo = e::SdoUploadSegmentRequest(true);
  const std::vector<std::uint8_t> second = send();
  ASSERT_NE(second[0], sdo::kAbort) << "the retry did not advance the transfer";
  EXPECT_EQ(std::string(second.begin() + 1, second.end()), " CSP dr");
  // The same counter with a different request is a new request, not a retry.
  m.sdo = e::SdoUploadRequest(e::obj::kDeviceType, 0);
  const std::vector<std::uint8_t> type = send();
  ASSERT_EQ(type[0] & 0x02, 0x02) << "expedited";
  EXPECT_EQ(e::GetU32(type.data() + 4), kDeviceTypeCsp);
}

TEST(SdoServerTest, DirectUseOnADictionary) {
  ObjectDictionary od;
  od.AddInt(0x6000, 0, OdType::kU16, OdAccess::kReadWrite, 7);
  od.AddString(0x6001, 0, OdAccess::kReadWrite, "", 4);
  SdoServer server(od, /*segment_bytes=*/3);
  std::vector<std::uint8_t> r =
      server.Handle(e::SdoDownloadExpedited(0x6000, 0, TestBus::U16(9)), e::AlState::kPreOp);
  EXPECT_EQ(r[0], sdo::kDownloadResponse);
  EXPECT_EQ(od.GetInt(0x6000, 0), 9);
  // Expedited without size indication: the object's size is taken.
  std::vector<std::uint8_t> msg = e::SdoDownloadExpedited(0x6000, 0, TestBus::U32(0x0000AAAA));
  msg[0] = 0x22;
  r = server.Handle(msg, e::AlState::kOp);
  EXPECT_EQ(r[0], sdo::kDownloadResponse);
  EXPECT_EQ(od.GetInt(0x6000, 0), 0xAAAA);
  // Empty string: a normal response of size 0, no segments.
  r = server.Handle(e::SdoUploadRequest(0x6001, 0), e::AlState::kPreOp);
  EXPECT_EQ(r[0], sdo::kUploadResponseNormal);
  EXPECT_EQ(e::GetU32(r.data() + 4), 0u);
  EXPECT_FALSE(server.busy());
  // Unknown command specifier.
  r = server.Handle(std::vector<std::uint8_t>{0xE0, 0, 0, 0, 0, 0, 0, 0}, e::AlState::kPreOp);
  EXPECT_EQ(e::GetU32(r.data() + 4), sdo::kAbortUnknownCommand);
  // Complete access is not supported.
  std::vector<std::uint8_t> ca = e::SdoUploadRequest(0x6000, 0);
  ca[0] |= 0x10;
  r = server.Handle(ca, e::AlState::kPreOp);
  EXPECT_EQ(e::GetU32(r.data() + 4), sdo::kAbortUnsupportedAccess);
}

}  // namespace
}  // namespace inkcell::ecat_sim
