// The SII images of the simulated slaves, read back over the bus (0x0502/0x0504/0x0508) and
// parsed by a small independent ETG.2010 reader written for the tests (test_sii_reader.h): header
// words, the configuration CRC, the category chain (type, word size, data) and the content of
// Strings, General, FMMU, SyncM, RxPDO/TxPDO and DC, compared with exact values.
#include "sim/ecat/sii_image.h"

#include <map>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "sim/ecat/device_profiles.h"
#include "sim/ecat/drive_slave.h"
#include "sim/ecat/io_slave.h"
#include "sim/ecat/slave_chain.h"
#include "sim/ecat/test_bus.h"
#include "sim/ecat/test_sii_reader.h"

namespace inkcell::ecat_sim {
namespace {

using testing::Category;
using testing::Crc;
using testing::Le16;
using testing::Le32;
using testing::Parse;
using testing::ParsedSii;
using testing::Pdo;
using testing::Pdos;
using testing::ReadOverBus;
using testing::Station;
using testing::Strings;
using testing::TestBus;

class SiiImageTest : public ::testing::Test {
 protected:
  void SetUp() override {
    SimOptions o;
    o.drives = 2;
    o.io = 1;
    chain_ = std::move(*SlaveChain::Create(o));
    bus_ = std::make_unique<TestBus>(*chain_);
    for (int p = 0; p < 3; ++p)
      bus_->Apwr(p, ethercat::reg::kStationAddress, TestBus::U16(Station(p)));
  }
  std::unique_ptr<SlaveChain> chain_;
  std::unique_ptr<TestBus> bus_;
};

TEST_F(SiiImageTest, DriveImageHasEveryCategoryAMasterNeeds) {
  const std::vector<std::uint16_t> w = ReadOverBus(*bus_, Station(1), 512);
  const ParsedSii p = Parse(w);
  // Header.
  EXPECT_EQ(p.header[7] & 0xFF, Crc(w));
  EXPECT_EQ(p.header[0x08] | (p.header[0x09] << 16), 0x00000ACEu);
  EXPECT_EQ(p.header[0x0A] | (p.header[0x0B] << 16), 0x00402001u);
  EXPECT_EQ(p.header[0x0C] | (p.header[0x0D] << 16), 1u);
  EXPECT_EQ(p.header[0x0E] | (p.header[0x0F] << 16), 2u) << "serial = position + 1";
  EXPECT_EQ(p.header[0x18], 0x1000);
  EXPECT_EQ(p.header[0x19], 128);
  EXPECT_EQ(p.header[0x1A], 0x1080);
  EXPECT_EQ(p.header[0x1B], 128);
  EXPECT_EQ(p.header[0x1C], 0x0004) << "CoE";
  const int kbit = p.header[0x3E] + 1;
  EXPECT_EQ(kbit, 4) << "the image needs more than the 2 Kbit of the old one";
  EXPECT_EQ(p.header[0x3F], 1);
  ASSERT_TRUE(p.ended);
  // Category order and sizes.
  std::vector<std::uint16_t> types;
  for (const Category& c : p.categories) types.push_back(c.type);
  EXPECT_EQ(types, (std::vector<std::uint16_t>{10, 30, 40, 41, 51, 50, 60}));
  // Strings.
  const std::vector<std::string> str = Strings(*p.Find(10));
  ASSERT_GE(str.size(), 3u);
  EXPECT_EQ(str[0], "inkcell CSP drive");
  EXPECT_EQ(str[1], "inkcell drives");
  EXPECT_EQ(str[2], "IC-CSP-1");
  // General.
  const Category& g = *p.Find(30);
  ASSERT_EQ(g.data.size(), 32u);
  EXPECT_EQ(g.data[0], 2) << "group";
  EXPECT_EQ(g.data[2], 3) << "order";
  EXPECT_EQ(g.data[3], 1) << "name";
  EXPECT_EQ(g.data[5], 0x0F) << "CoE: SDO, SDO info, PDO assign, PDO config; no complete access";
  EXPECT_EQ(g.data[11], 0x04) << "mailbox data link layer (repeat)";
  EXPECT_EQ(Le16(g.data, 16), 0x0011) << "ports 0 and 1 MII";
  // FMMU usage.
  EXPECT_EQ(p.Find(40)->data, (std::vector<std::uint8_t>{1, 2, 3, 0xFF}));
  // Sync managers: start, length, control, status, enable, type.
  EXPECT_EQ(p.Find(41)->data, (std::vector<std::uint8_t>{
                                  0x00, 0x10, 128, 0, 0x26, 0, 1, 1,  // SM0 mailbox out
                                  0x80, 0x10, 128, 0, 0x22, 0, 1, 2,  // SM1 mailbox in
                                  0x00, 0x11, 6,   0, 0x64, 0, 1, 3,  // SM2 outputs
                                  0x80, 0x11, 10,  0, 0x20, 0, 1, 4,  // SM3 inputs
                              }));
  // PDOs.
  const std::vector<Pdo> rx = Pdos(*p.Find(51), str);
  ASSERT_EQ(rx.size(), 1u);
  EXPECT_EQ(rx[0].index, 0x1600);
  EXPECT_EQ(rx[0].sm, 2);
  EXPECT_EQ(rx[0].name, "Outputs");
  EXPECT_EQ(rx[0].flags & 0x0010, 0) << "configurable";
  ASSERT_EQ(rx[0].e.size(), 2u);
  EXPECT_EQ(rx[0].e[0],
            std::make_tuple(std::uint16_t{0x6040}, 0, std::string("Controlword"), 6, 16));
  EXPECT_EQ(rx[0].e[1],
            std::make_tuple(std::uint16_t{0x607A}, 0, std::string("Target position"), 4, 32));
  const std::vector<Pdo> tx = Pdos(*p.Find(50), str);
  ASSERT_EQ(tx.size(), 1u);
  EXPECT_EQ(tx[0].index, 0x1A00);
  EXPECT_EQ(tx[0].sm, 3);
  ASSERT_EQ(tx[0].e.size(), 3u);
  int tx_bits = 0;
  for (const auto& en : tx[0].e) tx_bits += std::get<4>(en);
  EXPECT_EQ(tx_bits, 80) << "the SM3 length, 10 bytes";
  EXPECT_EQ(std::get<0>(tx[0].e[2]), 0x60F4);
  // DC: 24 bytes per operation mode.
  const Category& dc = *p.Find(60);
  ASSERT_EQ(dc.data.size(), 48u);
  EXPECT_EQ(Le32(dc.data, 0), 0u) << "cycle time: the master's";
  EXPECT_EQ(Le16(dc.data, 12), 0) << "SYNC1 factor";
  EXPECT_EQ(Le16(dc.data, 14), 0x0300) << "AssignActivate: cyclic unit + SYNC0";
  EXPECT_EQ(Le16(dc.data, 16), 1) << "SYNC0 factor";
  EXPECT_EQ(str.at(dc.data[18] - 1u), "DC SYNC0");
  EXPECT_EQ(Le16(dc.data, 24 + 14), 0x0000);
  EXPECT_EQ(str.at(dc.data[24 + 18] - 1u), "Free run");
  // The rest of the EEPROM reads as erased.
  EXPECT_EQ(w.size(), 512u);
  EXPECT_EQ(chain_->slave(1).sii().size(), 256u);
  EXPECT_EQ(w[300], 0xFFFF) << "beyond the EEPROM";
}

TEST_F(SiiImageTest, IoImageDescribesItsOneByteImageAndNoMailboxNorDc) {
  const std::vector<std::uint16_t> w = ReadOverBus(*bus_, Station(2), 256);
  const ParsedSii p = Parse(w);
  EXPECT_EQ(p.header[7] & 0xFF, Crc(w));
  EXPECT_EQ(p.header[0x0A] | (p.header[0x0B] << 16), 0x00001001u);
  EXPECT_EQ(p.header[0x18], 0);
  EXPECT_EQ(p.header[0x19], 0);
  EXPECT_EQ(p.header[0x1C], 0) << "no mailbox protocol";
  EXPECT_EQ(p.header[0x3E], 3) << "4 Kbit";
  ASSERT_TRUE(p.ended);
  std::vector<std::uint16_t> types;
  for (const Category& c : p.categories) types.push_back(c.type);
  EXPECT_EQ(types, (std::vector<std::uint16_t>{10, 30, 40, 41, 51, 50})) << "no DC category";
  const std::vector<std::string> str = Strings(*p.Find(10));
  EXPECT_EQ(str.at(0), "inkcell valve I/O");
  EXPECT_EQ(p.Find(30)->data[5], 0) << "no CoE";
  EXPECT_EQ(p.Find(41)->data, (std::vector<std::uint8_t>{
                                  0,    0,    0, 0, 0,    0, 0, 0,  // SM0 unused
                                  0,    0,    0, 0, 0,    0, 0, 0,  // SM1 unused
                                  0x00, 0x10, 1, 0, 0x64, 0, 1, 3,  // SM2 outputs, 1 byte
                                  0x80, 0x10, 1, 0, 0x20, 0, 1, 4,  // SM3 inputs, 1 byte
                              }));
  const std::vector<Pdo> rx = Pdos(*p.Find(51), str);
  const std::vector<Pdo> tx = Pdos(*p.Find(50), str);
  ASSERT_EQ(rx.size(), 1u);
  ASSERT_EQ(tx.size(), 1u);
  EXPECT_EQ(rx[0].flags & 0x0010, 0x0010) << "fixed";
  int rx_bits = 0;
  int tx_bits = 0;
  for (const auto& en : rx[0].e) rx_bits += std::get<4>(en);
  for (const auto& en : tx[0].e) tx_bits += std::get<4>(en);
  EXPECT_EQ(rx_bits, 8);
  EXPECT_EQ(tx_bits, 8);
  EXPECT_EQ(rx[0].e[0], std::make_tuple(std::uint16_t{0x7000}, 1, std::string("Ink valve"), 1, 1));
}

TEST(SiiProfileImageTest, OtherProfilesDescribeTheirOwnLayout) {
  const ParsedSii drive = Parse(BuildSiiImage(ProfileDescription(DeviceProfile::kCompactDrive, 0)));
  EXPECT_EQ(drive.header[0x18], 0x1800);
  EXPECT_EQ(drive.header[0x19], 64);
  EXPECT_EQ(drive.header[0x1A], 0x1840);
  EXPECT_EQ(drive.header[0x1B], 64);
  EXPECT_EQ(drive.Find(30)->data[5], 0x03) << "SDO + SDO info; PDOs neither assignable nor "
                                              "configurable";
  EXPECT_EQ(drive.Find(41)->data, (std::vector<std::uint8_t>{
                                      0x00, 0x18, 64, 0, 0x26, 0, 1, 1,  // SM0
                                      0x40, 0x18, 64, 0, 0x22, 0, 1, 2,  // SM1
                                      0x00, 0x10, 6,  0, 0x64, 0, 1, 3,  // SM2
                                      0x00, 0x12, 6,  0, 0x20, 0, 1, 4,  // SM3
                                  }));
  const std::vector<std::string> str = Strings(*drive.Find(10));
  const std::vector<Pdo> tx = Pdos(*drive.Find(50), str);
  ASSERT_EQ(tx.size(), 1u);
  EXPECT_EQ(tx[0].flags & 0x0010, 0x0010) << "fixed";
  EXPECT_EQ(tx[0].e.size(), 2u) << "no 0x60F4";
  const ParsedSii io = Parse(BuildSiiImage(ProfileDescription(DeviceProfile::kTerminalIo, 7)));
  EXPECT_EQ(io.Find(41)->data, (std::vector<std::uint8_t>{
                                   0x00, 0x0F, 1, 0, 0x44, 0, 1, 3,  // SM0 outputs
                                   0x00, 0x10, 1, 0, 0x00, 0, 1, 4,  // SM1 inputs
                               }));
  EXPECT_EQ(Pdos(*io.Find(51), Strings(*io.Find(10))).at(0).sm, 0);
  EXPECT_EQ(Pdos(*io.Find(50), Strings(*io.Find(10))).at(0).sm, 1);
}

}  // namespace
}  // namespace inkcell::ecat_sim
