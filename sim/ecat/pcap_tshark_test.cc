// The simulator's frames as a packet capture that Wireshark's EtherCAT dissectors read: an
// in-process exchange (slave count, station address, DL status, SII reads through 0x0502/
// 0x0504/0x0508, mailbox set-up, SDO uploads expedited and segmented, SDO Information requests
// and replies) is written as a libpcap file (global header, one record per frame, link type 1
// Ethernet, EtherType 0x88A4), each frame as the master sends it and as it comes back, then
// `tshark -r FILE -V` (and -T pdml for the field names) must decode it without a malformed
// packet and show the expected fields. Skipped, saying so, where tshark is not installed
// (INKCELL_TSHARK names another binary). INKCELL_KEEP_PCAP=PATH keeps a copy of the capture.
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "services/motion/ethercat/frame.h"
#include "services/motion/ethercat/mailbox.h"
#include "sim/ecat/sdo_info.h"
#include "sim/ecat/slave_chain.h"
#include "sim/ecat/test_bus.h"

namespace inkcell::ecat_sim {
namespace {

namespace e = ::inkcell::ethercat;
using Bytes = std::vector<std::uint8_t>;

// A libpcap file (the classic format, microsecond timestamps).
class PcapWriter {
 public:
  void Add(const Bytes& frame, std::int64_t t_ns) {
    const auto sec = static_cast<std::uint32_t>(t_ns / 1000000000);
    const auto usec = static_cast<std::uint32_t>(t_ns % 1000000000 / 1000);
    Put32(records_, sec);
    Put32(records_, usec);
    Put32(records_, static_cast<std::uint32_t>(frame.size()));  // captured
    Put32(records_, static_cast<std::uint32_t>(frame.size()));  // on the wire
    records_.insert(records_.end(), frame.begin(), frame.end());
    ++count_;
  }
  bool Write(const std::string& path) const {
    Bytes b;
    Put32(b, 0xa1b2c3d4);  // magic: microseconds, written in host (little-endian) order
    Put16(b, 2);           // version 2.4
    Put16(b, 4);
    Put32(b, 0);      // thiszone
    Put32(b, 0);      // sigfigs
    Put32(b, 65535);  // snaplen
    Put32(b, 1);      // LINKTYPE_ETHERNET
    b.insert(b.end(), records_.begin(), records_.end());
    std::ofstream f(path, std::ios::binary);
    f.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
    return static_cast<bool>(f);
  }
  int count() const { return count_; }

 private:
  static void Put16(Bytes& b, std::uint16_t v) {
    b.push_back(static_cast<std::uint8_t>(v));
    b.push_back(static_cast<std::uint8_t>(v >> 8));
  }
  static void Put32(Bytes& b, std::uint32_t v) {
    Put16(b, static_cast<std::uint16_t>(v));
    Put16(b, static_cast<std::uint16_t>(v >> 16));
  }
  Bytes records_;
  int count_ = 0;
};

std::string RunCommand(const std::string& command) {
  std::string out;
  FILE* p = popen(command.c_str(), "r");
  if (p == nullptr) return out;
  char buf[4096];
  while (std::size_t n = fread(buf, 1, sizeof buf, p)) out.append(buf, n);
  pclose(p);
  return out;
}

std::string Tshark() {
  if (const char* t = std::getenv("INKCELL_TSHARK")) return t;
  return "/usr/bin/tshark";
}

TEST(PcapTsharkTest, WiresharkDecodesSiiSdoAndSdoInformationWithoutMalformedFrames) {
  const std::string tshark = Tshark();
  if (access(tshark.c_str(), X_OK) != 0) {
    GTEST_SKIP() << tshark << " is not installed (Debian package tshark); set INKCELL_TSHARK";
  }
  SimOptions o;
  o.drives = 1;
  o.io = 1;
  std::unique_ptr<SlaveChain> chain = std::move(*SlaveChain::Create(o));
  testing::TestBus bus(*chain);
  PcapWriter pcap;
  bus.on_frame = [&](const Bytes& frame, std::int64_t t_ns) { pcap.Add(frame, t_ns); };
  constexpr std::uint16_t kStation = 0x1001;
  EXPECT_EQ(bus.Brd(e::reg::kType, 2).wkc, 2);
  bus.Apwr(0, e::reg::kStationAddress, {0x01, 0x10});
  bus.Apwr(1, e::reg::kStationAddress, {0x02, 0x10});
  EXPECT_EQ(e::GetU16(bus.Fprd(kStation, e::reg::kDlStatus, 2).data.data()), 0x5A33);
  // Identity, mailbox words and the first categories from the SII.
  EXPECT_EQ(bus.SiiRead32(kStation, e::sii::kVendorId), 0x00000ACEu);
  EXPECT_EQ(bus.SiiRead32(kStation, e::sii::kProductCode), 0x00402001u);
  bus.SiiRead32(kStation, e::sii::kRxMailboxOffset);
  bus.SiiRead32(kStation, e::sii::kTxMailboxOffset);
  bus.SiiRead32(kStation, e::sii::kMailboxProtocols);
  EXPECT_EQ(bus.SiiRead32(kStation, e::sii::kCategories) & 0xFFFF, 10u);
  // Mailbox sync managers, PRE-OP.
  bus.ConfigureMailbox(kStation);
  EXPECT_EQ(bus.RequestState(kStation, 0x02).first, 0x02);
  // SDO uploads: expedited (vendor id), segmented (device name).
  std::vector<e::CoeMailbox> r =
      bus.MailboxAll(kStation, e::coe::kSdoRequest, e::SdoUploadRequest(0x1018, 1));
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0].sdo[0], 0x43);
  r = bus.MailboxAll(kStation, e::coe::kSdoRequest, e::SdoUploadRequest(0x1008, 0));
  ASSERT_EQ(r.size(), 1u);
  bool toggle = false;
  for (int i = 0; i < 4; ++i, toggle = !toggle) {
    r = bus.MailboxAll(kStation, e::coe::kSdoRequest, e::SdoUploadSegmentRequest(toggle));
    ASSERT_EQ(r.size(), 1u);
    if (r[0].sdo[0] & e::sdo::kLastSegment) break;
  }
  // SDO Information: OD list (all objects), object description, entry description.
  r = bus.MailboxAll(kStation, sdo_info::kCoeService, {0x01, 0, 0, 0, 0x01, 0x00});
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0].sdo[0], sdo_info::kGetOdListResponse);
  r = bus.MailboxAll(kStation, sdo_info::kCoeService, {0x03, 0, 0, 0, 0x18, 0x10});
  ASSERT_EQ(r.size(), 1u);
  r = bus.MailboxAll(kStation, sdo_info::kCoeService, {0x05, 0, 0, 0, 0x40, 0x60, 0x00, 0x00});
  ASSERT_EQ(r.size(), 1u);
  r = bus.MailboxAll(kStation, sdo_info::kCoeService, {0x03, 0, 0, 0, 0x00, 0x50});
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0].sdo[0], sdo_info::kErrorRequest);

  const std::string path = ::testing::TempDir() + "/inkcell_ecat_sim.pcap";
  ASSERT_TRUE(pcap.Write(path));
  if (const char* keep = std::getenv("INKCELL_KEEP_PCAP")) pcap.Write(keep);
  const std::string verbose = RunCommand(tshark + " -r " + path + " -V 2>&1");
  ASSERT_NE(verbose.find("EtherCAT"), std::string::npos) << verbose.substr(0, 2000);
  EXPECT_EQ(verbose.find("Malformed"), std::string::npos) << verbose;
  for (const char* line : {
           "EEPROM Ctrl/Status (0x502): 0x0100, Read access",
           "EEPROM Address Lo (0x504): 0x0040",
           "Type: SDO Information (8)",
           "Info OpCode: List Res (2)",
           "Info OpCode: Obj Res (4)",
           "Info OpCode: Entry Res (6)",
           "Info Name: Identity",
           "Info Name: Controlword",
           "Info Error Code: 0x06020000",
       }) {
    EXPECT_NE(verbose.find(line), std::string::npos) << line;
  }
  const std::string count =
      RunCommand(tshark + " -r " + path + " -T fields -e frame.number 2>/dev/null");
  EXPECT_EQ(std::count(count.begin(), count.end(), '\n'), pcap.count());
  const std::string pdml = RunCommand(tshark + " -r " + path + " -T pdml 2>/dev/null");
  for (const char* field : {
           "\"ecat.cmd\"", "\"ecat.adp\"", "\"ecat.ado\"", "\"ecat.cnt\"",  // datagrams
           "\"ecat_mailbox.length\"", "\"ecat_mailbox.type\"",              // mailbox header
           "\"ecat_mailbox.coe.type\"",                                     // CoE service
           "\"ecat_mailbox.coe.sdoccsiu\"",                                 // SDO upload request
           "\"ecat_mailbox.coe.sdoidx\"",                                   // SDO index
           "\"ecat_mailbox.coe.sdoinfoopcode\"",                            // SDO info opcode
           "\"ecat_mailbox.coe.sdoinfofrag\"",                              // fragments left
           "\"ecat_mailbox.coe.sdoinfoindex\"",                             // object index
           "\"ecat_mailbox.coe.sdoinfoname\"",                              // object name
           "\"ecat_mailbox.coe.sdoinfoerrorcode\"",                         // SDO info error
       }) {
    EXPECT_NE(pdml.find(std::string("name=") + field), std::string::npos) << field;
  }
}

}  // namespace
}  // namespace inkcell::ecat_sim
