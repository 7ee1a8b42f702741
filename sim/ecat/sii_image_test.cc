// The SII images of the simulated slaves, read back over the bus (0x0502/0x0504/0x0508) and
// decoded by the master's ETG.2010 parser (services/motion/ethercat/sii.h): header words, the
// configuration CRC (test_sii_reader.h), the category chain and the content of Strings, General,
// FMMU, SyncM, RxPDO/TxPDO and DC, compared with exact values.
#include "sim/ecat/sii_image.h"

#include <string>
#include <tuple>
#include <vector>

#include "gtest/gtest.h"
#include "services/motion/ethercat/sii.h"
#include "sim/ecat/device_profiles.h"
#include "sim/ecat/drive_slave.h"
#include "sim/ecat/io_slave.h"
#include "sim/ecat/slave_chain.h"
#include "sim/ecat/test_bus.h"
#include "sim/ecat/test_sii_reader.h"

namespace inkcell::ecat_sim {
namespace {

namespace e = ::inkcell::ethercat;
using testing::Crc;
using testing::ReadOverBus;
using testing::Station;
using testing::TestBus;

e::SiiInfo Parse(const std::vector<std::uint16_t>& w) {
  absl::StatusOr<e::SiiInfo> s = e::ParseSii(w);
  EXPECT_TRUE(s.ok()) << s.status();
  return s.ok() ? *std::move(s) : e::SiiInfo{};
}

// One sync manager as (start, length, control, enable, type) for exact comparison.
using Sm = std::tuple<int, int, int, int, int>;
std::vector<Sm> Sms(const e::SiiInfo& s) {
  std::vector<Sm> out;
  for (const e::SiiSyncManager& m : s.sync_managers) {
    out.emplace_back(m.start, m.length, m.control, m.enable, static_cast<int>(m.type));
  }
  return out;
}

// A PDO entry as (index, subindex, name, data type, bits).
using Entry = std::tuple<int, int, std::string, int, int>;
Entry E(const e::SiiPdoEntry& en) {
  return {en.index, en.subindex, en.name, en.data_type, en.bits};
}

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
  const e::SiiInfo p = Parse(w);
  // Header: configuration CRC, identity, standard mailbox, protocols, size and version.
  EXPECT_EQ(w[7] & 0xFF, Crc(w));
  EXPECT_EQ(p.vendor, 0x00000ACEu);
  EXPECT_EQ(p.product, 0x00402001u);
  EXPECT_EQ(p.revision, 1u);
  EXPECT_EQ(p.serial, 2u) << "serial = position + 1";
  EXPECT_EQ(p.rx_mailbox_start, 0x1000);
  EXPECT_EQ(p.rx_mailbox_bytes, 128);
  EXPECT_EQ(p.tx_mailbox_start, 0x1080);
  EXPECT_EQ(p.tx_mailbox_bytes, 128);
  EXPECT_EQ(p.mailbox_protocols, 0x0004) << "CoE";
  EXPECT_EQ(p.eeprom_kbit, 4u) << "the image needs more than the 2 Kbit of the old one";
  EXPECT_EQ(w[0x3F], 1);
  // Category order, ended by the end marker.
  EXPECT_EQ(p.categories, (std::vector<std::uint16_t>{10, 30, 40, 41, 51, 50, 60}));
  ASSERT_TRUE(e::SiiChainEnd(w, w.size()).ok());
  // Strings.
  ASSERT_GE(p.strings.size(), 3u);
  EXPECT_EQ(p.strings[0], "inkcell CSP drive");
  EXPECT_EQ(p.strings[1], "inkcell drives");
  EXPECT_EQ(p.strings[2], "IC-CSP-1");
  // General.
  ASSERT_TRUE(p.has_general);
  EXPECT_EQ(p.general.group, "inkcell drives");
  EXPECT_EQ(p.general.order, "IC-CSP-1");
  EXPECT_EQ(p.general.name, "inkcell CSP drive");
  EXPECT_EQ(p.general.coe_details, 0x0F)
      << "CoE: SDO, SDO info, PDO assign, PDO config; no complete access";
  EXPECT_EQ(p.general.flags, 0x04) << "mailbox data link layer (repeat)";
  EXPECT_EQ(p.general.physical_ports, 0x0011) << "ports 0 and 1 MII";
  // FMMU usage (the 0xFF padding dropped).
  EXPECT_EQ(p.fmmus, (std::vector<e::SiiFmmuUse>{e::SiiFmmuUse::kOutputs, e::SiiFmmuUse::kInputs,
                                                 e::SiiFmmuUse::kSmStatus}));
  // Sync managers: start, length, control, enable, type.
  EXPECT_EQ(Sms(p), (std::vector<Sm>{{0x1000, 128, 0x26, 1, 1},    // SM0 mailbox out
                                     {0x1080, 128, 0x22, 1, 2},    // SM1 mailbox in
                                     {0x1100, 6, 0x64, 1, 3},      // SM2 outputs
                                     {0x1180, 10, 0x20, 1, 4}}));  // SM3 inputs
  // PDOs.
  ASSERT_EQ(p.rx_pdos.size(), 1u);
  EXPECT_EQ(p.rx_pdos[0].index, 0x1600);
  EXPECT_EQ(p.rx_pdos[0].sm, 2);
  EXPECT_EQ(p.rx_pdos[0].name, "Outputs");
  EXPECT_FALSE(p.rx_pdos[0].fixed()) << "configurable";
  ASSERT_EQ(p.rx_pdos[0].entries.size(), 2u);
  EXPECT_EQ(E(p.rx_pdos[0].entries[0]), Entry(0x6040, 0, "Controlword", 6, 16));
  EXPECT_EQ(E(p.rx_pdos[0].entries[1]), Entry(0x607A, 0, "Target position", 4, 32));
  ASSERT_EQ(p.tx_pdos.size(), 1u);
  EXPECT_EQ(p.tx_pdos[0].index, 0x1A00);
  EXPECT_EQ(p.tx_pdos[0].sm, 3);
  ASSERT_EQ(p.tx_pdos[0].entries.size(), 3u);
  EXPECT_EQ(p.PdoBits(false, 3), 80u) << "the SM3 length, 10 bytes";
  EXPECT_EQ(p.tx_pdos[0].entries[2].index, 0x60F4);
  // DC: two operation modes.
  ASSERT_EQ(p.dc_modes.size(), 2u);
  EXPECT_EQ(p.dc_modes[0].cycle_time0_ns, 0u) << "cycle time: the master's";
  EXPECT_EQ(p.dc_modes[0].sync1_cycle_factor, 0) << "SYNC1 factor";
  EXPECT_EQ(p.dc_modes[0].assign_activate, 0x0300) << "AssignActivate: cyclic unit + SYNC0";
  EXPECT_EQ(p.dc_modes[0].sync0_cycle_factor, 1) << "SYNC0 factor";
  EXPECT_EQ(p.dc_modes[0].name, "DC SYNC0");
  EXPECT_EQ(p.dc_modes[1].assign_activate, 0x0000);
  EXPECT_EQ(p.dc_modes[1].name, "Free run");
  // The rest of the EEPROM reads as erased.
  EXPECT_EQ(w.size(), 512u);
  EXPECT_EQ(chain_->slave(1).sii().size(), 256u);
  EXPECT_EQ(w[300], 0xFFFF) << "beyond the EEPROM";
}

TEST_F(SiiImageTest, IoImageDescribesItsOneByteImageAndNoMailboxNorDc) {
  const std::vector<std::uint16_t> w = ReadOverBus(*bus_, Station(2), 256);
  const e::SiiInfo p = Parse(w);
  EXPECT_EQ(w[7] & 0xFF, Crc(w));
  EXPECT_EQ(p.product, 0x00001001u);
  EXPECT_EQ(p.rx_mailbox_start, 0);
  EXPECT_EQ(p.rx_mailbox_bytes, 0);
  EXPECT_EQ(p.mailbox_protocols, 0) << "no mailbox protocol";
  EXPECT_EQ(p.eeprom_kbit, 4u);
  EXPECT_EQ(p.categories, (std::vector<std::uint16_t>{10, 30, 40, 41, 51, 50})) << "no DC";
  EXPECT_EQ(p.strings.at(0), "inkcell valve I/O");
  EXPECT_EQ(p.general.coe_details, 0) << "no CoE";
  EXPECT_EQ(Sms(p), (std::vector<Sm>{{0, 0, 0, 0, 0},             // SM0 unused
                                     {0, 0, 0, 0, 0},             // SM1 unused
                                     {0x1000, 1, 0x64, 1, 3},     // SM2 outputs, 1 byte
                                     {0x1080, 1, 0x20, 1, 4}}));  // SM3 inputs, 1 byte
  ASSERT_EQ(p.rx_pdos.size(), 1u);
  ASSERT_EQ(p.tx_pdos.size(), 1u);
  EXPECT_TRUE(p.rx_pdos[0].fixed());
  EXPECT_EQ(p.PdoBits(true, 2), 8u);
  EXPECT_EQ(p.PdoBits(false, 3), 8u);
  EXPECT_EQ(E(p.rx_pdos[0].entries[0]), Entry(0x7000, 1, "Ink valve", 1, 1));
}

TEST(SiiProfileImageTest, OtherProfilesDescribeTheirOwnLayout) {
  const e::SiiInfo drive =
      Parse(BuildSiiImage(ProfileDescription(DeviceProfile::kCompactDrive, 0)));
  EXPECT_EQ(drive.rx_mailbox_start, 0x1800);
  EXPECT_EQ(drive.rx_mailbox_bytes, 64);
  EXPECT_EQ(drive.tx_mailbox_start, 0x1840);
  EXPECT_EQ(drive.tx_mailbox_bytes, 64);
  EXPECT_EQ(drive.general.coe_details, 0x03)
      << "SDO + SDO info; PDOs neither assignable nor configurable";
  EXPECT_EQ(Sms(drive), (std::vector<Sm>{{0x1800, 64, 0x26, 1, 1},
                                         {0x1840, 64, 0x22, 1, 2},
                                         {0x1000, 6, 0x64, 1, 3},
                                         {0x1200, 6, 0x20, 1, 4}}));
  ASSERT_EQ(drive.tx_pdos.size(), 1u);
  EXPECT_TRUE(drive.tx_pdos[0].fixed());
  EXPECT_EQ(drive.tx_pdos[0].entries.size(), 2u) << "no 0x60F4";
  const e::SiiInfo io = Parse(BuildSiiImage(ProfileDescription(DeviceProfile::kTerminalIo, 7)));
  EXPECT_EQ(Sms(io), (std::vector<Sm>{{0x0F00, 1, 0x44, 1, 3},     // SM0 outputs
                                      {0x1000, 1, 0x00, 1, 4}}));  // SM1 inputs
  EXPECT_EQ(io.rx_pdos.at(0).sm, 0);
  EXPECT_EQ(io.tx_pdos.at(0).sm, 1);
}

}  // namespace
}  // namespace inkcell::ecat_sim
