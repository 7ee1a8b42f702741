#include "services/motion/ethercat/sii.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace inkcell::ethercat {

namespace {

// The bytes of one category, with bounds-checked little-endian readers.
class Bytes {
 public:
  Bytes(std::vector<std::uint8_t> b, std::uint16_t type, std::size_t word)
      : b_(std::move(b)), type_(type), word_(word) {}
  std::size_t size() const { return b_.size(); }
  bool Has(std::size_t at, std::size_t n) const { return at <= b_.size() && n <= b_.size() - at; }
  std::uint8_t U8(std::size_t at) const { return b_[at]; }
  std::uint16_t U16(std::size_t at) const {
    return static_cast<std::uint16_t>(b_[at] | (b_[at + 1] << 8));
  }
  std::uint32_t U32(std::size_t at) const {
    return U16(at) | (static_cast<std::uint32_t>(U16(at + 2)) << 16);
  }
  const std::vector<std::uint8_t>& raw() const { return b_; }
  absl::Status Error(const std::string& what) const {
    return absl::InvalidArgumentError(
        absl::StrFormat("SII category %d at word 0x%04x: %s", type_, word_, what));
  }

 private:
  std::vector<std::uint8_t> b_;
  std::uint16_t type_;
  std::size_t word_;
};

std::uint32_t Word32(std::span<const std::uint16_t> w, std::size_t at) {
  return w[at] | (static_cast<std::uint32_t>(w[at + 1]) << 16);
}

absl::Status ParseStrings(const Bytes& c, std::vector<std::string>& out) {
  if (c.size() < 1) return c.Error("empty strings category");
  const int n = c.U8(0);
  std::size_t at = 1;
  for (int i = 0; i < n; ++i) {
    if (!c.Has(at, 1)) return c.Error(absl::StrCat("string ", i + 1, " of ", n, " is cut off"));
    const std::size_t len = c.U8(at);
    if (!c.Has(at + 1, len)) {
      return c.Error(absl::StrCat("string ", i + 1, " of ", len, " bytes runs past the end"));
    }
    out.emplace_back(c.raw().begin() + static_cast<std::ptrdiff_t>(at + 1),
                     c.raw().begin() + static_cast<std::ptrdiff_t>(at + 1 + len));
    at += 1 + len;
  }
  return absl::OkStatus();
}

// String `index` (1-based, 0 = none) of the table.
absl::StatusOr<std::string> StringAt(const Bytes& c, const std::vector<std::string>& strings,
                                     std::uint8_t index) {
  if (index == 0) return std::string();
  if (index > strings.size()) {
    return c.Error(absl::StrCat("string index ", index, " beyond the ", strings.size(),
                                " strings of the table"));
  }
  return strings[index - 1u];
}

absl::Status ParsePdos(const Bytes& c, const std::vector<std::string>& strings,
                       std::vector<SiiPdo>& out) {
  std::size_t at = 0;
  while (at < c.size()) {
    if (!c.Has(at, 8)) return c.Error(absl::StrCat("PDO header at byte ", at, " is cut off"));
    SiiPdo p;
    p.index = c.U16(at);
    const int n = c.U8(at + 2);
    p.sm = c.U8(at + 3);
    p.dc_sync = c.U8(at + 4);
    auto name = StringAt(c, strings, c.U8(at + 5));
    if (!name.ok()) return name.status();
    p.name = *std::move(name);
    p.flags = c.U16(at + 6);
    at += 8;
    if (!c.Has(at, 8 * static_cast<std::size_t>(n))) {
      return c.Error(absl::StrFormat("PDO 0x%04x: %d entries run past the end", p.index, n));
    }
    for (int i = 0; i < n; ++i, at += 8) {
      SiiPdoEntry e;
      e.index = c.U16(at);
      e.subindex = c.U8(at + 2);
      auto en = StringAt(c, strings, c.U8(at + 3));
      if (!en.ok()) return en.status();
      e.name = *std::move(en);
      e.data_type = c.U8(at + 4);
      e.bits = c.U8(at + 5);
      p.entries.push_back(std::move(e));
    }
    out.push_back(std::move(p));
  }
  return absl::OkStatus();
}

}  // namespace

std::size_t SiiPdo::bits() const {
  std::size_t b = 0;
  for (const SiiPdoEntry& e : entries) b += e.bits;
  return b;
}

const SiiSyncManager* SiiInfo::FindSm(SiiSmType type) const {
  for (const SiiSyncManager& s : sync_managers) {
    if (s.type == type) return &s;
  }
  return nullptr;
}

int SiiInfo::FindFmmu(SiiFmmuUse use) const {
  for (std::size_t i = 0; i < fmmus.size(); ++i) {
    if (fmmus[i] == use) return static_cast<int>(i);
  }
  return -1;
}

std::size_t SiiInfo::PdoBits(bool rx, int sm) const {
  std::size_t b = 0;
  for (const SiiPdo& p : rx ? rx_pdos : tx_pdos) {
    if (p.sm == sm) b += p.bits();
  }
  return b;
}

const SiiPdo* SiiInfo::FindPdo(std::uint16_t index) const {
  for (const auto* list : {&rx_pdos, &tx_pdos}) {
    for (const SiiPdo& p : *list) {
      if (p.index == index) return &p;
    }
  }
  return nullptr;
}

absl::StatusOr<std::size_t> SiiChainEnd(std::span<const std::uint16_t> words, std::size_t limit) {
  std::size_t at = kSiiHeaderWords;
  while (true) {
    if (at + 1 >= limit) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "SII: no end marker within the %d words of the EEPROM (chain at word 0x%04x)", limit,
          at));
    }
    if (at >= words.size()) return at + 1;
    if (words[at] == sii_cat::kEnd) return at;
    if (at + 1 >= words.size()) return at + 2;
    at += 2 + static_cast<std::size_t>(words[at + 1]);
  }
}

absl::StatusOr<SiiInfo> ParseSii(std::span<const std::uint16_t> w) {
  if (w.size() < kSiiHeaderWords) {
    return absl::InvalidArgumentError(
        absl::StrCat("SII: ", w.size(), " words, the header alone has ", kSiiHeaderWords));
  }
  SiiInfo s;
  s.vendor = Word32(w, 0x08);
  s.product = Word32(w, 0x0A);
  s.revision = Word32(w, 0x0C);
  s.serial = Word32(w, 0x0E);
  s.rx_mailbox_start = w[0x18];
  s.rx_mailbox_bytes = w[0x19];
  s.tx_mailbox_start = w[0x1A];
  s.tx_mailbox_bytes = w[0x1B];
  s.mailbox_protocols = w[0x1C];
  s.eeprom_kbit = static_cast<std::uint32_t>(w[kSiiSizeWord]) + 1;

  // First pass: the chain, with the strings (the other categories refer to them by index).
  struct Raw {
    std::uint16_t type;
    std::size_t word;
    Bytes bytes;
  };
  std::vector<Raw> cats;
  std::size_t at = kSiiHeaderWords;
  while (at < w.size() && w[at] != sii_cat::kEnd) {
    const std::uint16_t type = w[at];
    if (at + 1 >= w.size()) {
      return absl::InvalidArgumentError(
          absl::StrFormat("SII category %d at word 0x%04x: size word missing", type, at));
    }
    const std::size_t n = w[at + 1];
    if (n > w.size() - at - 2) {
      return absl::InvalidArgumentError(
          absl::StrFormat("SII category %d at word 0x%04x: %d words run past the %d words read",
                          type, at, n, w.size()));
    }
    std::vector<std::uint8_t> b;
    b.reserve(2 * n);
    for (std::size_t i = 0; i < n; ++i) {
      b.push_back(static_cast<std::uint8_t>(w[at + 2 + i]));
      b.push_back(static_cast<std::uint8_t>(w[at + 2 + i] >> 8));
    }
    s.categories.push_back(type);
    cats.push_back({type, at, Bytes(std::move(b), type, at)});
    at += 2 + n;
  }
  for (const Raw& c : cats) {
    if (c.type == sii_cat::kStrings && s.strings.empty()) {
      if (absl::Status st = ParseStrings(c.bytes, s.strings); !st.ok()) return st;
    }
  }
  // One category of each type counts (the first), as ETG.2010 has one; PDO categories add up.
  std::vector<std::uint16_t> done;
  for (const Raw& r : cats) {
    const Bytes& c = r.bytes;
    if (r.type != sii_cat::kTxPdo && r.type != sii_cat::kRxPdo) {
      if (std::find(done.begin(), done.end(), r.type) != done.end()) continue;
      done.push_back(r.type);
    }
    switch (r.type) {
      case sii_cat::kGeneral: {
        if (!c.Has(0, 18)) return c.Error(absl::StrCat("General has ", c.size(), " bytes, < 18"));
        auto group = StringAt(c, s.strings, c.U8(0));
        auto order = StringAt(c, s.strings, c.U8(2));
        auto name = StringAt(c, s.strings, c.U8(3));
        for (auto* v : {&group, &order, &name}) {
          if (!v->ok()) return v->status();
        }
        s.has_general = true;
        s.general.group = *group;
        s.general.order = *order;
        s.general.name = *name;
        s.general.coe_details = c.U8(5);
        s.general.foe_details = c.U8(6);
        s.general.eoe_details = c.U8(7);
        s.general.flags = c.U8(11);
        s.general.ebus_current_ma = static_cast<std::int16_t>(c.U16(12));
        s.general.physical_ports = c.U16(16);
        break;
      }
      case sii_cat::kFmmu:
        for (std::size_t i = 0; i < c.size(); ++i) {
          const std::uint8_t u = c.U8(i);
          if (u == 0xFF) continue;  // padding to whole words
          s.fmmus.push_back(u <= 3 ? static_cast<SiiFmmuUse>(u) : SiiFmmuUse::kUnused);
        }
        break;
      case sii_cat::kSyncM:
        if (c.size() % 8 != 0) {
          return c.Error(absl::StrCat("SyncM has ", c.size(), " bytes, not 8 per SM"));
        }
        for (std::size_t i = 0; i < c.size(); i += 8) {
          SiiSyncManager m;
          m.index = static_cast<int>(i / 8);
          m.start = c.U16(i);
          m.length = c.U16(i + 2);
          m.control = c.U8(i + 4);
          m.enable = c.U8(i + 6);
          const std::uint8_t t = c.U8(i + 7);
          m.type = t <= 4 ? static_cast<SiiSmType>(t) : SiiSmType::kUnused;
          s.sync_managers.push_back(m);
        }
        break;
      case sii_cat::kTxPdo:
      case sii_cat::kRxPdo:
        if (absl::Status st =
                ParsePdos(c, s.strings, r.type == sii_cat::kRxPdo ? s.rx_pdos : s.tx_pdos);
            !st.ok()) {
          return st;
        }
        break;
      case sii_cat::kDc:
        if (c.size() % 24 != 0) {
          return c.Error(absl::StrCat("DC has ", c.size(), " bytes, not 24 per mode"));
        }
        for (std::size_t i = 0; i < c.size(); i += 24) {
          SiiDcMode m;
          m.cycle_time0_ns = c.U32(i);
          m.shift_time0_ns = static_cast<std::int32_t>(c.U32(i + 4));
          m.shift_time1_ns = static_cast<std::int32_t>(c.U32(i + 8));
          m.sync1_cycle_factor = static_cast<std::int16_t>(c.U16(i + 12));
          m.assign_activate = c.U16(i + 14);
          m.sync0_cycle_factor = static_cast<std::int16_t>(c.U16(i + 16));
          auto name = StringAt(c, s.strings, c.U8(i + 18));
          if (!name.ok()) return name.status();
          m.name = *std::move(name);
          s.dc_modes.push_back(std::move(m));
        }
        break;
      default:
        break;  // strings done above; vendor and other categories are not used
    }
  }
  return s;
}

}  // namespace inkcell::ethercat
