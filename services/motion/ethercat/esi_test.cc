#include "services/motion/ethercat/esi.h"

#include <string>

#include "absl/strings/str_replace.h"
#include "gtest/gtest.h"

namespace inkcell::ethercat {
namespace {

std::string TestData(const char* name) {
  return std::string(INKCELL_SOURCE_DIR) + "/services/motion/ethercat/testdata/" + name;
}

TEST(EsiTest, ServoLineFileHasBothRevisionsWithSmsPdosAndSyncModes) {
  absl::StatusOr<EsiFile> f = LoadEsiFile(TestData("esi_servo_line.xml"));
  ASSERT_TRUE(f.ok()) << f.status();
  EXPECT_EQ(f->vendor, 0x00E5A001u);
  EXPECT_EQ(f->vendor_name, "Testbench Servo Systems");
  ASSERT_EQ(f->devices.size(), 2u);
  absl::StatusOr<const EsiDevice*> d3 = f->Find(0x200, 0x00010003);
  ASSERT_TRUE(d3.ok()) << d3.status();
  const EsiDevice& d = **d3;
  EXPECT_EQ(d.vendor, 0x00E5A001u);
  EXPECT_EQ(d.type, "TSD-200");
  EXPECT_EQ(d.name, "TSD-200 servo drive (CoE, CSP)");
  EXPECT_EQ(d.group, "TSD Servo");
  EXPECT_EQ(d.physical_ports, 0x0011);
  ASSERT_EQ(d.fmmus.size(), 3u);
  EXPECT_EQ(d.fmmus[2], SiiFmmuUse::kSmStatus);
  ASSERT_EQ(d.sync_managers.size(), 4u);
  EXPECT_EQ(d.sync_managers[0].start, 0x1000);
  EXPECT_EQ(d.sync_managers[0].length, 256);
  EXPECT_EQ(d.sync_managers[0].control, 0x26);
  EXPECT_EQ(d.sync_managers[0].enable, 1);
  EXPECT_EQ(d.sync_managers[1].type, SiiSmType::kMailboxIn);
  EXPECT_EQ(d.sync_managers[2].start, 0x1800);
  EXPECT_EQ(d.sync_managers[2].length, 0);  // sized by the mapping
  EXPECT_EQ(d.sync_managers[2].control, 0x64);
  EXPECT_EQ(d.sync_managers[3].start, 0x1C00);
  EXPECT_EQ(d.sync_managers[3].type, SiiSmType::kInputs);
  ASSERT_EQ(d.rx_pdos.size(), 2u);
  EXPECT_EQ(d.rx_pdos[0].index, 0x1600);
  EXPECT_EQ(d.rx_pdos[0].sm, 2);
  EXPECT_FALSE(d.rx_pdos[0].fixed());
  EXPECT_EQ(d.rx_pdos[0].flags & 0x0001, 0x0001);  // mandatory
  EXPECT_EQ(d.rx_pdos[1].sm, 0xFF);                // an alternative, not assigned
  EXPECT_TRUE(d.rx_pdos[1].fixed());
  ASSERT_EQ(d.rx_pdos[0].entries.size(), 2u);
  EXPECT_EQ(d.rx_pdos[0].entries[1].index, 0x607A);
  EXPECT_EQ(d.rx_pdos[0].entries[1].bits, 32);
  EXPECT_EQ(d.rx_pdos[0].entries[1].data_type, 4);  // DINT
  EXPECT_EQ(d.rx_pdos[0].entries[1].name, "Target position");
  EXPECT_EQ(d.EntriesOf(true), (std::vector<std::uint32_t>{0x60400010, 0x607A0020}));
  EXPECT_EQ(d.EntriesOf(false), (std::vector<std::uint32_t>{0x60410010, 0x60640020, 0x60F40020}));
  EXPECT_EQ(d.mailbox_protocols, 0x0004);
  EXPECT_EQ(d.coe_details, coe_details::kSdo | coe_details::kSdoInfo | coe_details::kPdoAssign |
                               coe_details::kPdoConfig);
  EXPECT_EQ(d.flags, general_flags::kMailboxDataLinkLayer);
  ASSERT_EQ(d.dc_modes.size(), 2u);
  EXPECT_EQ(d.dc_modes[0].assign_activate, 0x0300);
  EXPECT_EQ(d.dc_modes[0].sync0_cycle_factor, 1);
  EXPECT_EQ(d.dc_modes[1].name, "FreeRun");
  ASSERT_NE(d.Sync0Mode(), nullptr);
  EXPECT_EQ(d.Sync0Mode()->name, "DC");

  absl::StatusOr<const EsiDevice*> d4 = f->Find(0x200, 0x00010004);
  ASSERT_TRUE(d4.ok()) << d4.status();
  EXPECT_EQ((*d4)->Sync0Mode()->assign_activate, 0x0700);
  EXPECT_EQ((*d4)->dc_modes[0].sync1_cycle_factor, 1);
  EXPECT_TRUE((*d4)->rx_pdos[0].fixed());
  EXPECT_EQ((*d4)->coe_details, coe_details::kSdo | coe_details::kSdoInfo);
  // Any revision of the product: the first in the file.
  EXPECT_EQ(*f->Find(0x200, 0, 0), &f->devices[0]);
  absl::StatusOr<const EsiDevice*> none = f->Find(0x201, 1);
  EXPECT_EQ(none.status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(none.status().message(),
            "no device product 0x00000201 revision 0x00000001 (mask 0xffffffff) in the ESI file, "
            "which has product 0x00000200 revision 0x00010003, product 0x00000200 revision "
            "0x00010004");
}

TEST(EsiTest, TerminalWithoutMailboxHasGapsAndDecimalVendor) {
  absl::StatusOr<EsiFile> f = LoadEsiFile(TestData("esi_io_terminal.xml"));
  ASSERT_TRUE(f.ok()) << f.status();
  EXPECT_EQ(f->vendor, 0x00E5A001u);
  const EsiDevice& d = f->devices.at(0);
  EXPECT_EQ(d.mailbox_protocols, 0);
  EXPECT_TRUE(d.dc_modes.empty());
  EXPECT_EQ(d.Sync0Mode(), nullptr);
  ASSERT_EQ(d.sync_managers.size(), 2u);
  EXPECT_EQ(d.sync_managers[0].type, SiiSmType::kOutputs);
  EXPECT_EQ(d.sync_managers[0].start, 0x0F00);
  EXPECT_EQ(d.EntriesOf(true), (std::vector<std::uint32_t>{0x70000101, 0x00000007}));
  EXPECT_EQ(d.EntriesOf(false), (std::vector<std::uint32_t>{0x60000101, 0x60000201, 0x00000006}));
}

constexpr char kMinimal[] = R"(<?xml version="1.0"?>
<esi:EtherCATInfo xmlns:esi="urn:example:etg2000">
  <esi:Vendor><esi:Id>#x2</esi:Id></esi:Vendor>
  <esi:Descriptions><esi:Devices>
    <esi:Device>
      <esi:Type ProductCode="#x10" RevisionNo="1">X</esi:Type>
      <esi:Sm StartAddress="#x1000" ControlByte="#x26" DefaultSize="128" Enable="1">MBoxOut</esi:Sm>
      <esi:Sm StartAddress="#x1080" ControlByte="#x22" DefaultSize="128" Enable="1">MBoxIn</esi:Sm>
      <esi:RxPdo Sm="1"><esi:Index>#x1600</esi:Index>
        <esi:Entry><esi:Index>#x6040</esi:Index><esi:SubIndex>0</esi:SubIndex><esi:BitLen>16</esi:BitLen></esi:Entry>
      </esi:RxPdo>
      <esi:Mailbox><esi:CoE/></esi:Mailbox>
    </esi:Device>
  </esi:Devices></esi:Descriptions>
</esi:EtherCATInfo>)";

TEST(EsiTest, NamespacePrefixesAreIgnored) {
  absl::StatusOr<EsiFile> f = ParseEsi(kMinimal);
  ASSERT_TRUE(f.ok()) << f.status();
  EXPECT_EQ(f->devices[0].product, 0x10u);
  EXPECT_EQ(f->devices[0].EntriesOf(true), (std::vector<std::uint32_t>{0x60400010}));
  EXPECT_EQ(f->devices[0].coe_details, coe_details::kSdo);
}

TEST(EsiTest, BadFieldsAreNamed) {
  const struct {
    const char* from;
    const char* to;
    const char* message;
  } kCases[] = {
      {"ProductCode=\"#x10\"", "ProductCode=\"#xZZ\"",
       "ESI Device[0] (X) Type ProductCode: '#xZZ' is not a number"},
      {"ProductCode=\"#x10\"", "", "ESI Device[0] (X) Type ProductCode: missing"},
      {"RevisionNo=\"1\"", "RevisionNo=\"#x100000000\"",
       "ESI Device[0] (X) Type RevisionNo: '#x100000000' is outside [0, 4294967295]"},
      {"<esi:BitLen>16", "<esi:BitLen>0",
       "ESI Device[0] (X) RxPdo[0] Entry[0] BitLen: '0' is outside [1, 255]"},
      {"<esi:SubIndex>0</esi:SubIndex>", "",
       "ESI Device[0] (X) RxPdo[0] Entry[0] SubIndex: missing"},
      {"RxPdo Sm=\"1\"", "RxPdo Sm=\"7\"",
       "ESI Device[0] (X) RxPdo[0] Sm: 7 names no sync manager (2 described)"},
      {">MBoxIn<", ">Mailbox<",
       "ESI Device[0] (X) Sm[1]: 'Mailbox' is not a sync manager use (MBoxOut, MBoxIn, Outputs, "
       "Inputs)"},
      {"ControlByte=\"#x22\"", "ControlByte=\"#x122\"",
       "ESI Device[0] (X) Sm[1] ControlByte: '#x122' is outside [0, 255]"},
      {"DefaultSize=\"128\" Enable", "Enable",
       "ESI Device[0] (X) Sm[0] DefaultSize: a mailbox sync manager needs its size"},
      {">MBoxOut<", ">Outputs<",
       "ESI Device[0] (X) Mailbox: a mailbox needs Sm[0] MBoxOut and Sm[1] MBoxIn"},
      {"<esi:Id>#x2</esi:Id>", "", "ESI Vendor Id: missing"},
      {"<esi:Mailbox><esi:CoE/>", "<esi:Mailbox DataLinkLayer=\"yes\"><esi:CoE/>",
       "ESI Device[0] (X) Mailbox DataLinkLayer: 'yes' is not a boolean"},
      {"</esi:EtherCATInfo>", "", "ESI: malformed XML at line 2: XML_ERROR_PARSING"},
  };
  for (const auto& c : kCases) {
    const std::string xml = absl::StrReplaceAll(kMinimal, {{c.from, c.to}});
    absl::StatusOr<EsiFile> f = ParseEsi(xml);
    ASSERT_FALSE(f.ok()) << c.to;
    EXPECT_EQ(f.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_EQ(std::string(f.status().message()), c.message) << c.to;
  }
  EXPECT_EQ(ParseEsi("").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseEsi("<Other/>").status().message(),
            "ESI: the root element is 'Other', not EtherCATInfo");
  EXPECT_EQ(LoadEsiFile("/nonexistent/esi.xml").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(LoadEsiFile("/dev/zero").status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace inkcell::ethercat
