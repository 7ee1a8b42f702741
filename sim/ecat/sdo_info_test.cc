// The SDO Information service of the simulated drive, over the bus (CoE service 8 through
// SM0/SM1) and at the function level for fragmentation: the exact bytes of Get OD List, Get
// Object Description, Get Entry Description and the error request per ETG.1000.6 §5.6.3.
#include "sim/ecat/sdo_info.h"

#include <string>
#include <vector>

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

using Bytes = std::vector<std::uint8_t>;

class SdoInfoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    SimOptions o;
    o.drives = 1;
    o.io = 0;
    chain_ = std::move(*SlaveChain::Create(o));
    bus_ = std::make_unique<TestBus>(*chain_);
    bus_->Apwr(0, e::reg::kStationAddress, TestBus::U16(Station(0)));
    bus_->ConfigureMailbox(Station(0));
    ASSERT_EQ(bus_->RequestState(Station(0), 0x02).first, 0x02);
  }
  // Sends an SDO Information request, returns the CoE payloads of every reply message.
  std::vector<Bytes> Ask(const Bytes& request) {
    std::vector<Bytes> out;
    for (e::CoeMailbox& m : bus_->MailboxAll(Station(0), sdo_info::kCoeService, request)) {
      EXPECT_EQ(m.service, sdo_info::kCoeService);
      out.push_back(std::move(m.sdo));
    }
    return out;
  }
  std::unique_ptr<SlaveChain> chain_;
  std::unique_ptr<TestBus> bus_;
};

Bytes Header(std::uint8_t opcode, std::uint16_t fragments_left) {
  return {opcode, 0, static_cast<std::uint8_t>(fragments_left),
          static_cast<std::uint8_t>(fragments_left >> 8)};
}
Bytes Cat(Bytes a, const Bytes& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}
Bytes Text(const std::string& s) { return Bytes(s.begin(), s.end()); }

const std::vector<std::uint16_t> kAllObjects = {
    0x1000, 0x1008, 0x100A, 0x1018, 0x1600, 0x1A00, 0x1C00, 0x1C12, 0x1C13, 0x1C32,
    0x2000, 0x603F, 0x6040, 0x6041, 0x605A, 0x6060, 0x6061, 0x6064, 0x6065, 0x6066,
    0x607A, 0x607D, 0x607F, 0x6085, 0x608F, 0x6091, 0x6092, 0x60C2, 0x60F4, 0x6502};

TEST_F(SdoInfoTest, OdListCountsAndAllObjects) {
  std::vector<Bytes> r = Ask({0x01, 0, 0, 0, 0x00, 0x00});
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0], Cat(Header(0x02, 0), {0, 0, 30, 0, 3, 0, 5, 0, 0, 0, 0, 0}))
      << "30 objects, 3 RxPDO-mappable, 5 TxPDO-mappable, no backup or startup lists";
  r = Ask({0x01, 0, 0, 0, 0x01, 0x00});
  ASSERT_EQ(r.size(), 1u);
  Bytes want = Cat(Header(0x02, 0), {1, 0});
  for (std::uint16_t i : kAllObjects)
    want = Cat(want, {static_cast<std::uint8_t>(i), static_cast<std::uint8_t>(i >> 8)});
  EXPECT_EQ(r[0], want);
  r = Ask({0x01, 0, 0, 0, 0x02, 0x00});
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0], Cat(Header(0x02, 0), {2, 0, 0x40, 0x60, 0x60, 0x60, 0x7A, 0x60}));
}

TEST_F(SdoInfoTest, ObjectAndEntryDescriptions) {
  std::vector<Bytes> r = Ask({0x03, 0, 0, 0, 0x18, 0x10});
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0], Cat(Cat(Header(0x04, 0), {0x18, 0x10, 0x23, 0x00, 4, 9}), Text("Identity")))
      << "index, data type IDENTITY, max subindex 4, RECORD, name";
  r = Ask({0x03, 0, 0, 0, 0x41, 0x60});
  EXPECT_EQ(r.at(0), Cat(Cat(Header(0x04, 0), {0x41, 0x60, 0x06, 0x00, 0, 7}), Text("Statusword")));
  // Controlword: UINT16, 16 bits, read all + write all + RxPDO-mappable.
  r = Ask({0x05, 0, 0, 0, 0x40, 0x60, 0x00, 0x00});
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0], Cat(Cat(Header(0x06, 0), {0x40, 0x60, 0, 0, 0x06, 0, 16, 0, 0x7F, 0}),
                      Text("Controlword")));
  // Position actual: INT32, read only, TxPDO-mappable.
  r = Ask({0x05, 0, 0, 0, 0x64, 0x60, 0x00, 0x00});
  EXPECT_EQ(r.at(0), Cat(Cat(Header(0x06, 0), {0x64, 0x60, 0, 0, 0x04, 0, 32, 0, 0x87, 0}),
                         Text("Position actual value")));
  // A PDO assignment entry: writable in PRE-OP only.
  r = Ask({0x05, 0, 0, 0, 0x12, 0x1C, 0x01, 0x00});
  EXPECT_EQ(r.at(0), Cat(Cat(Header(0x06, 0), {0x12, 0x1C, 1, 0, 0x06, 0, 16, 0, 0x0F, 0}),
                         Text("SubIndex 001")));
  r = Ask({0x05, 0, 0, 0, 0x18, 0x10, 0x01, 0x00});
  EXPECT_EQ(r.at(0), Cat(Cat(Header(0x06, 0), {0x18, 0x10, 1, 0, 0x07, 0, 32, 0, 0x07, 0}),
                         Text("Vendor ID")));
}

TEST_F(SdoInfoTest, ErrorsAreSdoInfoErrorRequests) {
  EXPECT_EQ(Ask({0x03, 0, 0, 0, 0x00, 0x50}).at(0), (Bytes{0x07, 0, 0, 0, 0x00, 0x00, 0x02, 0x06}));
  EXPECT_EQ(Ask({0x05, 0, 0, 0, 0x40, 0x60, 0x09, 0x00}).at(0),
            (Bytes{0x07, 0, 0, 0, 0x11, 0x00, 0x09, 0x06}));
  EXPECT_EQ(Ask({0x01, 0, 0, 0, 0x09, 0x00}).at(0), (Bytes{0x07, 0, 0, 0, 0x30, 0x00, 0x09, 0x06}));
  EXPECT_EQ(Ask({0x11, 0, 0, 0, 0x00, 0x00}).at(0), (Bytes{0x07, 0, 0, 0, 0x01, 0x00, 0x04, 0x05}));
  // The SDO service still works after them.
  std::vector<std::uint8_t> v;
  EXPECT_EQ(bus_->SdoRead(Station(0), e::obj::kDeviceType, 0, v), 0u);
  EXPECT_EQ(v, (Bytes{0x92, 0x01, 0x02, 0x00}));
}

TEST_F(SdoInfoTest, LongRepliesComeInFragmentsCountingDown) {
  // 62 bytes of list (type + 30 indexes) in fragments of 16 data bytes: 4 fragments.
  const std::vector<Bytes> f = SdoInfoReply(chain_->drive(0).od(), Bytes{0x01, 0, 0, 0, 1, 0}, 20);
  ASSERT_EQ(f.size(), 4u);
  Bytes joined;
  for (std::size_t k = 0; k < f.size(); ++k) {
    const bool last = k + 1 == f.size();
    EXPECT_EQ(f[k][0], last ? 0x02 : 0x82) << "incomplete bit on all but the last";
    EXPECT_EQ(f[k][1], 0);
    EXPECT_EQ(e::GetU16(f[k].data() + 2), 3 - k) << "fragments left";
    EXPECT_EQ(f[k].size(), last ? 4u + 14u : 20u);
    joined.insert(joined.end(), f[k].begin() + 4, f[k].end());
  }
  ASSERT_EQ(joined.size(), 62u);
  EXPECT_EQ(e::GetU16(joined.data()), 1) << "the list type, in the first fragment only";
  for (std::size_t i = 0; i < kAllObjects.size(); ++i) {
    EXPECT_EQ(e::GetU16(joined.data() + 2 + 2 * i), kAllObjects[i]);
  }
}

}  // namespace
}  // namespace inkcell::ecat_sim
