// The non-default device profiles brought up the way a master that reads the SII would: the
// compact drive with its own mailbox and process data addresses, fixed PDOs without 0x60F4,
// outputs counted in SAFE-OP and SDO Information replies in fragments through its 64-byte
// mailbox; the valve terminal with process data on SM0/SM1 and no mailbox. Also the profile
// options (parsing, validation) and that the defaults are unchanged.
#include "sim/ecat/device_profiles.h"

#include <vector>

#include "gtest/gtest.h"
#include "services/motion/ethercat/mailbox.h"
#include "sim/ecat/drive_slave.h"
#include "sim/ecat/io_slave.h"
#include "sim/ecat/sdo_info.h"
#include "sim/ecat/slave_chain.h"
#include "sim/ecat/test_bus.h"

namespace inkcell::ecat_sim {
namespace {

using testing::Station;
using testing::TestBus;
namespace e = ::inkcell::ethercat;
using Bytes = std::vector<std::uint8_t>;

constexpr testing::MailboxLayout kCompact{0x1800, 0x1840, 64};

// A chain of one slave of profile `p`.
std::unique_ptr<SlaveChain> OneSlave(DeviceProfile p) {
  SimOptions o;
  o.drives = IsDriveProfile(p) ? 1 : 0;
  o.io = IsDriveProfile(p) ? 0 : 1;
  o.profiles = {p};
  return std::move(*SlaveChain::Create(o));
}

std::vector<e::CoeMailbox> Mailbox(TestBus& bus, std::uint8_t service, Bytes payload) {
  return bus.MailboxAll(Station(0), service, std::move(payload), kCompact);
}

std::uint32_t AbortOf(const std::vector<e::CoeMailbox>& r) {
  if (r.size() != 1 || r[0].sdo.empty() || r[0].sdo[0] != e::sdo::kAbort) return 0;
  return e::GetU32(r[0].sdo.data() + 4);
}

// Process data SMs at `out`/`in` and their FMMUs: outputs at the logical base, inputs after.
void ConfigureProcessData(TestBus& bus, int first_sm, std::uint16_t out, std::uint16_t out_len,
                          std::uint8_t out_control, std::uint16_t in, std::uint16_t in_len,
                          std::uint8_t in_control) {
  Bytes sm = testing::SmBlock(out, out_len, out_control);
  const Bytes sm_in = testing::SmBlock(in, in_len, in_control);
  sm.insert(sm.end(), sm_in.begin(), sm_in.end());
  EXPECT_EQ(bus.Fpwr(Station(0), e::reg::Sm(first_sm), sm).wkc, 1);
  Bytes fm = testing::FmmuBlock(testing::kLogicalBase, out_len, out, 2);
  const Bytes fm_in = testing::FmmuBlock(testing::kLogicalBase + out_len, in_len, in, 1);
  fm.insert(fm.end(), fm_in.begin(), fm_in.end());
  EXPECT_EQ(bus.Fpwr(Station(0), e::reg::Fmmu(0), fm).wkc, 1);
}

TEST(DeviceProfilesTest, NamesParseAndTheDefaultsAreUnchanged) {
  for (const char* n : {"csp-drive", "compact-drive", "valve-io", "terminal-io"}) {
    absl::StatusOr<DeviceProfile> p = ParseDeviceProfile(n);
    ASSERT_TRUE(p.ok()) << p.status();
    EXPECT_STREQ(DeviceProfileName(*p), n);
  }
  EXPECT_FALSE(ParseDeviceProfile("servo").ok());
  SimOptions o;
  EXPECT_EQ(o.ProfileAt(0), DeviceProfile::kCspDrive);
  EXPECT_EQ(o.ProfileAt(7), DeviceProfile::kValveIo);
  ASSERT_TRUE(ParseProfileSpec("2=compact-drive", o).ok());
  ASSERT_TRUE(ParseProfileSpec("8=terminal-io", o).ok());
  EXPECT_EQ(o.profiles.size(), 8u);
  EXPECT_EQ(o.ProfileAt(1), DeviceProfile::kCompactDrive);
  EXPECT_EQ(o.ProfileAt(0), DeviceProfile::kCspDrive);
  EXPECT_TRUE(o.Validate().ok()) << o.Validate();
  EXPECT_FALSE(ParseProfileSpec("9=valve-io", o).ok()) << "beyond the chain";
  EXPECT_FALSE(ParseProfileSpec("x=valve-io", o).ok());
  ASSERT_TRUE(ParseProfileSpec("1=valve-io", o).ok());
  EXPECT_FALSE(o.Validate().ok()) << "an I/O profile on a drive position";
  // The default descriptions: what our master is configured for.
  const DeviceDescription d = ProfileDescription(DeviceProfile::kCspDrive, 0);
  EXPECT_EQ(d.esc.mbx_out_start, 0x1000);
  EXPECT_EQ(d.esc.mbx_in_start, 0x1080);
  EXPECT_EQ(d.sync_managers.at(2).start, 0x1100);
  EXPECT_EQ(d.sync_managers.at(3).start, 0x1180);
  EXPECT_FALSE(d.esc.outputs_in_safeop);
}

TEST(DeviceProfilesTest, CompactDriveFromItsSiiAddresses) {
  auto chain = OneSlave(DeviceProfile::kCompactDrive);
  TestBus bus(*chain);
  bus.Apwr(0, e::reg::kStationAddress, TestBus::U16(Station(0)));
  EXPECT_EQ(bus.SiiRead32(Station(0), e::sii::kProductCode), 0x00402002u);
  EXPECT_EQ(bus.SiiRead32(Station(0), e::sii::kRxMailboxOffset), 0x00401800u);
  EXPECT_EQ(bus.SiiRead32(Station(0), e::sii::kTxMailboxOffset), 0x00401840u);
  // Today's fixed mailbox layout is refused; the SII's is accepted.
  bus.ConfigureMailbox(Station(0));
  EXPECT_EQ(bus.RequestState(Station(0), 0x02).second, e::al_code::kInvalidMailboxConfig);
  bus.ConfigureMailbox(Station(0), kCompact);
  EXPECT_EQ(bus.RequestState(Station(0), 0x12).first, 0x02);
  // Fixed PDOs: mapping and assignment are read-only; there is no 0x60F4.
  EXPECT_EQ(AbortOf(Mailbox(bus, e::coe::kSdoRequest,
                            e::SdoDownloadExpedited(e::obj::kTxPdoMap, 0, Bytes{0}))),
            e::sdo::kAbortReadOnly);
  EXPECT_EQ(AbortOf(Mailbox(bus, e::coe::kSdoRequest,
                            e::SdoDownloadExpedited(e::obj::kTxPdoAssign, 0, Bytes{0}))),
            e::sdo::kAbortReadOnly);
  EXPECT_EQ(AbortOf(Mailbox(bus, e::coe::kSdoRequest,
                            e::SdoUploadRequest(e::obj::kFollowingErrorActual, 0))),
            e::sdo::kAbortNoObject);
  std::vector<e::CoeMailbox> r =
      Mailbox(bus, e::coe::kSdoRequest, e::SdoUploadRequest(e::obj::kTxPdoMap, 0));
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0].sdo[4], 2) << "statusword + position actual";
  // SDO Information: the OD list (2 + 28 × 2 bytes) does not fit one 64-byte mailbox message.
  r = Mailbox(bus, sdo_info::kCoeService, {0x01, 0, 0, 0, 0x01, 0x00});
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r[0].sdo[0], 0x82) << "incomplete";
  EXPECT_EQ(e::GetU16(r[0].sdo.data() + 2), 1) << "one fragment left";
  EXPECT_EQ(r[1].sdo[0], 0x02);
  EXPECT_EQ(e::GetU16(r[1].sdo.data() + 2), 0);
  EXPECT_EQ(r[0].sdo.size() - 4 + r[1].sdo.size() - 4, 2u + 2u * 28u);
  // Mode CSP, process data at SM2 0x1000 (6 bytes) and SM3 0x1200 (6 bytes).
  r = Mailbox(bus, e::coe::kSdoRequest,
              e::SdoDownloadExpedited(e::obj::kModesOfOperation, 0, Bytes{8}));
  ASSERT_EQ(r.size(), 1u);
  // The compact drive echoes the request's reserved bits (0x2F → 0x6F): the specifier is 3.
  EXPECT_EQ(r[0].sdo[0], e::sdo::kDownloadResponse | 0x0F);
  ConfigureProcessData(bus, 2, 0x1000, 6, e::sm::kOutputs, 0x1200, 6, e::sm::kInputs);
  EXPECT_EQ(bus.RequestState(Station(0), 0x04).first, 0x04);
  Bytes image(12, 0);
  EXPECT_EQ(testing::Lrw(bus, image).wkc, 3) << "outputs counted in SAFE-OP too";
  testing::EnableSync0(bus, 1);
  EXPECT_EQ(bus.RequestState(Station(0), 0x08).first, 0x08);
  EXPECT_EQ(testing::SwitchOn(bus, image).wkc, 3);
  EXPECT_EQ(chain->drive(0).model().state(), Cia402State::kOperationEnabled);
  testing::Reply back = testing::Lrw(bus, image);
  EXPECT_EQ(e::GetU16(back.data.data() + 6) & 0x6F, 0x27) << "statusword: Operation enabled";
}

TEST(DeviceProfilesTest, TerminalHasItsProcessDataOnSm0AndSm1) {
  auto chain = OneSlave(DeviceProfile::kTerminalIo);
  TestBus bus(*chain);
  bus.Apwr(0, e::reg::kStationAddress, TestBus::U16(Station(0)));
  EXPECT_EQ(bus.SiiRead32(Station(0), e::sii::kProductCode), 0x00001002u);
  EXPECT_EQ(bus.SiiRead32(Station(0), e::sii::kRxMailboxOffset), 0u) << "no mailbox";
  EXPECT_EQ(bus.RequestState(Station(0), 0x02).first, 0x02) << "no mailbox SMs to check";
  ConfigureProcessData(bus, 0, 0x0F00, 1, 0x44, 0x1000, 1, 0x00);
  EXPECT_EQ(bus.RequestState(Station(0), 0x04).first, 0x04);
  EXPECT_EQ(testing::Lrw(bus, {1, 0}).wkc, 3) << "outputs counted in SAFE-OP";
  EXPECT_FALSE(chain->io(0).valve_on()) << "but not applied";
  EXPECT_EQ(bus.RequestState(Station(0), 0x08).first, 0x08);
  testing::Reply r = testing::Lrw(bus, {1, 0});
  EXPECT_EQ(r.wkc, 3);
  EXPECT_TRUE(chain->io(0).valve_on());
  EXPECT_EQ(testing::Lrw(bus, {1, 0}).data[1] & kIoValveEchoBit, kIoValveEchoBit);
  // The SM0 watchdog guards its outputs.
  bus.Advance(200000000);
  chain->CheckWatchdogs(bus.now());
  EXPECT_EQ(chain->slave(0).al_code(), e::al_code::kSmWatchdog);
  EXPECT_FALSE(chain->io(0).valve_on());
}

}  // namespace
}  // namespace inkcell::ecat_sim
