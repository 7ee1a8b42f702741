#include "sim/ecat/sii_image.h"

#include <algorithm>
#include <string>

#include "services/motion/ethercat/registers.h"
#include "sim/ecat/le_bytes.h"

namespace inkcell::ecat_sim {

namespace e = ::inkcell::ethercat;

namespace {

constexpr std::size_t kHeaderWords = 0x40;
constexpr std::uint16_t kBootstrapMailbox = 0x0014;
constexpr std::uint16_t kEepromSize = 0x003E;
constexpr std::uint16_t kEepromVersion = 0x003F;
constexpr std::uint16_t kPdiControl = 0x0005;        // SPI slave PDI
constexpr std::uint16_t kSyncImpulse10ns = 100;      // 1 µs SYNC pulses
constexpr std::uint16_t kPdoFlagMandatory = 0x0001;  // ETG.2010 PDO flags
constexpr std::uint16_t kPdoFlagDefault = 0x0002;
constexpr std::uint16_t kPdoFlagFixed = 0x0010;

// The strings category's table: 1-based indexes, 0 for the empty string.
class StringTable {
 public:
  std::uint8_t Index(const std::string& s) {
    if (s.empty()) return 0;
    auto it = std::find(strings_.begin(), strings_.end(), s);
    if (it != strings_.end()) return static_cast<std::uint8_t>(it - strings_.begin() + 1);
    strings_.push_back(s.substr(0, 255));
    return static_cast<std::uint8_t>(strings_.size());
  }
  std::vector<std::uint8_t> Bytes() const {
    std::vector<std::uint8_t> b = {static_cast<std::uint8_t>(strings_.size())};
    for (const std::string& s : strings_) {
      b.push_back(static_cast<std::uint8_t>(s.size()));
      b.insert(b.end(), s.begin(), s.end());
    }
    return b;
  }

 private:
  std::vector<std::string> strings_;
};

void PutWords32(std::vector<std::uint16_t>& w, std::size_t at, std::uint32_t v) {
  w[at] = static_cast<std::uint16_t>(v & 0xffff);
  w[at + 1] = static_cast<std::uint16_t>(v >> 16);
}

// Appends category `type` with `data` (padded to whole words).
void AddCategory(std::vector<std::uint16_t>& w, std::uint16_t type,
                 std::vector<std::uint8_t> data) {
  if (data.size() % 2) data.push_back(0);
  w.push_back(type);
  w.push_back(static_cast<std::uint16_t>(data.size() / 2));
  for (std::size_t i = 0; i < data.size(); i += 2) {
    w.push_back(static_cast<std::uint16_t>(data[i] | (data[i + 1] << 8)));
  }
}

std::vector<std::uint8_t> PdoBytes(const std::vector<SiiPdo>& pdos, StringTable& strings) {
  std::vector<std::uint8_t> b;
  for (const SiiPdo& p : pdos) {
    AppendLe16(b, p.index);
    b.push_back(static_cast<std::uint8_t>(p.entries.size()));
    b.push_back(p.sm);
    b.push_back(0);  // synchronization (DC sync unit): none
    b.push_back(strings.Index(p.name));
    AppendLe16(b,
               static_cast<std::uint16_t>((p.mandatory ? kPdoFlagMandatory | kPdoFlagDefault : 0) |
                                          (p.fixed ? kPdoFlagFixed : 0)));
    for (const SiiPdoEntry& en : p.entries) {
      AppendLe16(b, en.index);
      b.push_back(en.sub);
      b.push_back(strings.Index(en.name));
      b.push_back(en.data_type);
      b.push_back(en.bits);
      AppendLe16(b, 0);  // entry flags
    }
  }
  return b;
}

}  // namespace

std::uint8_t SiiConfigCrc(const std::vector<std::uint16_t>& words) {
  std::uint8_t crc = 0xff;
  for (int i = 0; i < 7; ++i) {
    for (int b = 0; b < 2; ++b) {
      crc ^= static_cast<std::uint8_t>(words[static_cast<std::size_t>(i)] >> (8 * b));
      for (int k = 0; k < 8; ++k) {
        crc = (crc & 0x80) ? static_cast<std::uint8_t>((crc << 1) ^ 0x07)
                           : static_cast<std::uint8_t>(crc << 1);
      }
    }
  }
  return crc;
}

std::vector<std::uint16_t> BuildSiiImage(const DeviceDescription& d) {
  const EscIdentity& id = d.esc;
  std::vector<std::uint16_t> w(kHeaderWords, 0);
  w[0] = kPdiControl;
  w[2] = kSyncImpulse10ns;
  PutWords32(w, e::sii::kVendorId, id.vendor);
  PutWords32(w, e::sii::kProductCode, id.product);
  PutWords32(w, e::sii::kRevision, id.revision);
  PutWords32(w, e::sii::kSerial, id.serial);
  if (id.mailbox) {
    for (std::size_t base :
         {std::size_t{kBootstrapMailbox}, std::size_t{e::sii::kRxMailboxOffset}}) {
      w[base] = id.mbx_out_start;
      w[base + 1] = id.mbx_out_size;
      w[base + 2] = id.mbx_in_start;
      w[base + 3] = id.mbx_in_size;
    }
    w[e::sii::kMailboxProtocols] = e::sii::kProtocolCoe;
  }
  w[kEepromVersion] = 0x0001;
  w[7] = SiiConfigCrc(w);

  // The strings are collected while the other categories are built; Strings goes first.
  StringTable strings;
  const std::uint8_t name = strings.Index(id.name);
  const std::uint8_t group = strings.Index(d.group);
  const std::uint8_t order = strings.Index(d.order);
  std::vector<std::uint8_t> general(32, 0);
  general[0] = group;
  general[2] = order;
  general[3] = name;
  general[5] = id.mailbox ? d.coe_details : 0;
  general[11] = d.flags;
  general[12] = static_cast<std::uint8_t>(d.ebus_current_ma);
  general[13] = static_cast<std::uint8_t>(static_cast<std::uint16_t>(d.ebus_current_ma) >> 8);
  general[16] = static_cast<std::uint8_t>(d.physical_ports);
  general[17] = static_cast<std::uint8_t>(d.physical_ports >> 8);
  std::vector<std::uint8_t> fmmu;
  for (SiiFmmuUse u : d.fmmus) fmmu.push_back(static_cast<std::uint8_t>(u));
  if (fmmu.size() % 2) fmmu.push_back(0xff);  // ETG.2010 pads the FMMU list with 0xFF
  std::vector<std::uint8_t> syncm;
  for (const SiiSyncManager& sm : d.sync_managers) {
    AppendLe16(syncm, sm.start);
    AppendLe16(syncm, sm.length);
    syncm.push_back(sm.control);
    syncm.push_back(0);  // status: don't care
    syncm.push_back(sm.enable ? 0x01 : 0x00);
    syncm.push_back(static_cast<std::uint8_t>(sm.type));
  }
  const std::vector<std::uint8_t> rx = PdoBytes(d.rx_pdos, strings);
  const std::vector<std::uint8_t> tx = PdoBytes(d.tx_pdos, strings);
  std::vector<std::uint8_t> dc;
  for (const SiiDcMode& m : d.dc_modes) {
    AppendLe32(dc, m.cycle_time0_ns);
    AppendLe32(dc, static_cast<std::uint32_t>(m.shift_time0_ns));
    AppendLe32(dc, static_cast<std::uint32_t>(m.shift_time1_ns));
    AppendLe16(dc, static_cast<std::uint16_t>(m.sync1_cycle_factor));
    AppendLe16(dc, m.assign_activate);
    AppendLe16(dc, static_cast<std::uint16_t>(m.sync0_cycle_factor));
    dc.push_back(strings.Index(m.name));
    dc.push_back(0);    // description string
    AppendLe32(dc, 0);  // reserved
  }

  AddCategory(w, sii_category::kStrings, strings.Bytes());
  AddCategory(w, sii_category::kGeneral, general);
  if (!fmmu.empty()) AddCategory(w, sii_category::kFmmu, fmmu);
  if (!syncm.empty()) AddCategory(w, sii_category::kSyncM, syncm);
  if (!d.rx_pdos.empty()) AddCategory(w, sii_category::kRxPdo, rx);
  if (!d.tx_pdos.empty()) AddCategory(w, sii_category::kTxPdo, tx);
  if (!dc.empty()) AddCategory(w, sii_category::kDc, dc);
  w.push_back(sii_category::kEnd);
  // EEPROM size in Kbit (a power of two, at least 2), stored as Kbit − 1; the rest of the EEPROM
  // reads 0xFFFF.
  std::size_t kbit = 2;
  while (kbit * 64 < w.size()) kbit *= 2;
  w[kEepromSize] = static_cast<std::uint16_t>(kbit - 1);
  w.resize(kbit * 64, 0xffff);
  return w;
}

}  // namespace inkcell::ecat_sim
