// The SII parser against the simulator's EEPROM images of every device profile (the
// DeviceDescription each image was built from is the ground truth) and against broken images:
// every length is checked, nothing is read outside the words given.
#include "services/motion/ethercat/sii.h"

#include <algorithm>
#include <vector>

#include "gtest/gtest.h"
#include "sim/ecat/device_profiles.h"
#include "sim/ecat/sii_image.h"

namespace inkcell::ethercat {
namespace {

using ecat_sim::DeviceDescription;
using ecat_sim::DeviceProfile;

class SiiProfileTest : public ::testing::TestWithParam<DeviceProfile> {};

TEST_P(SiiProfileTest, DecodesWhatTheDescriptionSays) {
  const DeviceDescription d = ecat_sim::ProfileDescription(GetParam(), 2);
  const std::vector<std::uint16_t> words = ecat_sim::BuildSiiImage(d);
  absl::StatusOr<SiiInfo> s = ParseSii(words);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->vendor, d.esc.vendor);
  EXPECT_EQ(s->product, d.esc.product);
  EXPECT_EQ(s->revision, d.esc.revision);
  EXPECT_EQ(s->serial, 3u);
  EXPECT_EQ(s->eeprom_kbit * 64, words.size());
  EXPECT_EQ(s->mailbox_protocols != 0, d.esc.mailbox);
  ASSERT_TRUE(s->has_general);
  EXPECT_EQ(s->general.name, d.esc.name);
  EXPECT_EQ(s->general.order, d.order);
  EXPECT_EQ(s->general.group, d.group);
  EXPECT_EQ(s->general.coe_details, d.esc.mailbox ? d.coe_details : 0);
  EXPECT_EQ(s->general.physical_ports, d.physical_ports);
  ASSERT_EQ(s->fmmus.size(), d.fmmus.size());
  for (std::size_t i = 0; i < d.fmmus.size(); ++i) {
    EXPECT_EQ(static_cast<int>(s->fmmus[i]), static_cast<int>(d.fmmus[i])) << i;
  }
  ASSERT_EQ(s->sync_managers.size(), d.sync_managers.size());
  for (std::size_t i = 0; i < d.sync_managers.size(); ++i) {
    const auto& want = d.sync_managers[i];
    const SiiSyncManager& got = s->sync_managers[i];
    EXPECT_EQ(got.index, static_cast<int>(i));
    EXPECT_EQ(got.start, want.start) << i;
    EXPECT_EQ(got.length, want.length) << i;
    EXPECT_EQ(got.control, want.control) << i;
    EXPECT_EQ(got.enable & 1, want.enable ? 1 : 0) << i;
    EXPECT_EQ(static_cast<int>(got.type), static_cast<int>(want.type)) << i;
  }
  for (const bool rx : {true, false}) {
    const auto& want = rx ? d.rx_pdos : d.tx_pdos;
    const auto& got = rx ? s->rx_pdos : s->tx_pdos;
    ASSERT_EQ(got.size(), want.size());
    for (std::size_t p = 0; p < want.size(); ++p) {
      EXPECT_EQ(got[p].index, want[p].index);
      EXPECT_EQ(got[p].sm, want[p].sm);
      EXPECT_EQ(got[p].name, want[p].name);
      EXPECT_EQ(got[p].fixed(), want[p].fixed);
      ASSERT_EQ(got[p].entries.size(), want[p].entries.size());
      std::size_t bits = 0;
      for (std::size_t e = 0; e < want[p].entries.size(); ++e) {
        EXPECT_EQ(got[p].entries[e].index, want[p].entries[e].index);
        EXPECT_EQ(got[p].entries[e].subindex, want[p].entries[e].sub);
        EXPECT_EQ(got[p].entries[e].bits, want[p].entries[e].bits);
        EXPECT_EQ(got[p].entries[e].data_type, want[p].entries[e].data_type);
        EXPECT_EQ(got[p].entries[e].name, want[p].entries[e].name);
        bits += want[p].entries[e].bits;
      }
      EXPECT_EQ(s->PdoBits(rx, want[p].sm), bits);
    }
  }
  ASSERT_EQ(s->dc_modes.size(), d.dc_modes.size());
  for (std::size_t m = 0; m < d.dc_modes.size(); ++m) {
    EXPECT_EQ(s->dc_modes[m].assign_activate, d.dc_modes[m].assign_activate);
    EXPECT_EQ(s->dc_modes[m].name, d.dc_modes[m].name);
    EXPECT_EQ(s->dc_modes[m].sync0_cycle_factor, d.dc_modes[m].sync0_cycle_factor);
  }
  // The chain ends where the image's end marker is.
  absl::StatusOr<std::size_t> end = SiiChainEnd(words, words.size());
  ASSERT_TRUE(end.ok()) << end.status();
  EXPECT_EQ(words[*end], 0xFFFF);
  EXPECT_EQ(s->categories.back(), d.dc_modes.empty() ? sii_cat::kTxPdo : sii_cat::kDc);
}

INSTANTIATE_TEST_SUITE_P(Profiles, SiiProfileTest,
                         ::testing::Values(DeviceProfile::kCspDrive, DeviceProfile::kCompactDrive,
                                           DeviceProfile::kValveIo, DeviceProfile::kTerminalIo),
                         [](const ::testing::TestParamInfo<DeviceProfile>& i) {
                           std::string n = ecat_sim::DeviceProfileName(i.param);
                           n.erase(std::remove(n.begin(), n.end(), '-'), n.end());
                           return n;
                         });

// A header followed by `cats` (type, words...) and the end marker.
std::vector<std::uint16_t> Image(const std::vector<std::vector<std::uint16_t>>& cats) {
  std::vector<std::uint16_t> w(kSiiHeaderWords, 0);
  w[0x08] = 0x0ACE;
  for (const auto& c : cats) w.insert(w.end(), c.begin(), c.end());
  w.push_back(0xFFFF);
  return w;
}

TEST(SiiParseTest, RefusesLengthsBeyondTheWordsWithTheCategoryAndAddress) {
  // A SyncM category claiming 100 words with 4 present.
  auto s = ParseSii(Image({{41, 100, 0x1000, 0x0080, 0x0026, 0x0101}}));
  EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(s.status().message(),
            "SII category 41 at word 0x0040: 100 words run past the 71 words read");
  // Strings: 1 string of 9 bytes in 2 words.
  s = ParseSii(Image({{10, 2, 0x0901, 0x4141}}));
  EXPECT_EQ(s.status().message(),
            "SII category 10 at word 0x0040: string 1 of 9 bytes runs past the end");
  // A General category naming string 3 of an empty table.
  s = ParseSii(Image({{30, 9, 0x0003, 0, 0, 0, 0, 0, 0, 0, 0}}));
  EXPECT_EQ(s.status().message(),
            "SII category 30 at word 0x0040: string index 3 beyond the 0 strings of the table");
  // A PDO with 5 entries and room for 1.
  s = ParseSii(Image({{51, 8, 0x1600, 0x0205, 0, 0, 0x6040, 0x0000, 0x1006, 0}}));
  EXPECT_EQ(s.status().message(),
            "SII category 51 at word 0x0040: PDO 0x1600: 5 entries run past the end");
  // SyncM not a multiple of 8 bytes; DC not a multiple of 24.
  s = ParseSii(Image({{41, 3, 0, 0, 0}}));
  EXPECT_EQ(s.status().message(),
            "SII category 41 at word 0x0040: SyncM has 6 bytes, not 8 per SM");
  s = ParseSii(Image({{60, 4, 0, 0, 0, 0}}));
  EXPECT_EQ(s.status().message(),
            "SII category 60 at word 0x0040: DC has 8 bytes, not 24 per mode");
  // Fewer words than the header.
  EXPECT_EQ(ParseSii(std::vector<std::uint16_t>(10, 0)).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(SiiParseTest, SkipsUnknownCategoriesAndAcceptsAChainWithoutEndMarker) {
  std::vector<std::uint16_t> w = Image({{0x0800, 2, 0xdead, 0xbeef},  // vendor category
                                        {40, 1, 0xFF01}});            // FMMU0 outputs, padding
  absl::StatusOr<SiiInfo> s = ParseSii(w);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->vendor, 0x0ACEu);
  ASSERT_EQ(s->fmmus.size(), 1u);
  EXPECT_EQ(s->fmmus[0], SiiFmmuUse::kOutputs);
  EXPECT_EQ(s->FindFmmu(SiiFmmuUse::kOutputs), 0);
  EXPECT_EQ(s->FindFmmu(SiiFmmuUse::kInputs), -1);
  EXPECT_EQ((s->categories), (std::vector<std::uint16_t>{0x0800, 40}));
  w.pop_back();  // no end marker: the chain ends with the words
  EXPECT_TRUE(ParseSii(w).ok());
}

TEST(SiiChainEndTest, SaysHowManyWordsToReadAndStopsAtTheLimit) {
  std::vector<std::uint16_t> w(kSiiHeaderWords, 0);
  EXPECT_EQ(*SiiChainEnd(w, 4096), 0x41u);  // the first category header is needed
  w.push_back(41);
  EXPECT_EQ(*SiiChainEnd(w, 4096), 0x42u);  // its size word
  w.push_back(4);
  EXPECT_EQ(*SiiChainEnd(w, 4096), 0x47u);  // 4 data words, then the next type word
  w.resize(0x46, 0);
  w.push_back(0xFFFF);
  EXPECT_EQ(*SiiChainEnd(w, 4096), 0x46u);
  // A size that jumps past the EEPROM.
  std::vector<std::uint16_t> big(kSiiHeaderWords, 0);
  big.push_back(41);
  big.push_back(0xFFF0);
  absl::StatusOr<std::size_t> e = SiiChainEnd(big, 256);
  EXPECT_EQ(e.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(e.status().message().find("no end marker within the 256 words"), std::string::npos)
      << e.status();
}

}  // namespace
}  // namespace inkcell::ethercat
