#include "services/motion/ethercat/esi.h"

#include <tinyxml2.h>

#include <charconv>
#include <limits>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/file_util.h"
#include "common/status_macros.h"

namespace inkcell::ethercat {

namespace {

using tinyxml2::XMLElement;

// The element name without a namespace prefix.
absl::string_view LocalName(const XMLElement& e) {
  absl::string_view n = e.Name();
  const std::size_t colon = n.find(':');
  return colon == absl::string_view::npos ? n : n.substr(colon + 1);
}

const XMLElement* Child(const XMLElement& e, absl::string_view name) {
  for (const XMLElement* c = e.FirstChildElement(); c != nullptr; c = c->NextSiblingElement()) {
    if (LocalName(*c) == name) return c;
  }
  return nullptr;
}

std::vector<const XMLElement*> Children(const XMLElement& e, absl::string_view name) {
  std::vector<const XMLElement*> out;
  for (const XMLElement* c = e.FirstChildElement(); c != nullptr; c = c->NextSiblingElement()) {
    if (LocalName(*c) == name) out.push_back(c);
  }
  return out;
}

std::string Quoted(absl::string_view v) {
  return absl::StrCat("'", v.substr(0, 40), v.size() > 40 ? "…" : "", "'");
}

// An ETG.2000 HexDecValue ("#x1A00" or decimal, optionally negative) within [lo, hi].
absl::StatusOr<std::int64_t> EsiNumber(absl::string_view text, const std::string& field,
                                       std::int64_t lo, std::int64_t hi) {
  absl::string_view t = absl::StripAsciiWhitespace(text);
  std::int64_t v = 0;
  std::from_chars_result r{};
  if (t.size() > 2 && t[0] == '#' && (t[1] == 'x' || t[1] == 'X')) {
    std::uint64_t u = 0;
    r = std::from_chars(t.data() + 2, t.data() + t.size(), u, 16);
    if (r.ec == std::errc() &&
        u > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) {
      r.ec = std::errc::result_out_of_range;
    }
    v = static_cast<std::int64_t>(u);
  } else {
    r = std::from_chars(t.data(), t.data() + t.size(), v, 10);
  }
  if (t.empty() || r.ec == std::errc::invalid_argument || r.ptr != t.data() + t.size()) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": ", Quoted(text), " is not a number"));
  }
  if (r.ec == std::errc::result_out_of_range || v < lo || v > hi) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ": ", Quoted(text), " is outside [", lo, ", ", hi, "]"));
  }
  return v;
}

// The text of child `name` as a number; absent: `fallback`, or INVALID_ARGUMENT when required.
absl::StatusOr<std::int64_t> ChildNumber(const XMLElement& e, absl::string_view name,
                                         const std::string& path, std::int64_t lo, std::int64_t hi,
                                         bool required, std::int64_t fallback = 0) {
  const XMLElement* c = Child(e, name);
  const std::string field = absl::StrCat(path, " ", name);
  if (c == nullptr) {
    if (required) return absl::InvalidArgumentError(absl::StrCat(field, ": missing"));
    return fallback;
  }
  return EsiNumber(c->GetText() != nullptr ? c->GetText() : "", field, lo, hi);
}

absl::StatusOr<std::int64_t> AttrNumber(const XMLElement& e, const char* name,
                                        const std::string& path, std::int64_t lo, std::int64_t hi,
                                        bool required, std::int64_t fallback = 0) {
  const char* a = e.Attribute(name);
  const std::string field = absl::StrCat(path, " ", name);
  if (a == nullptr) {
    if (required) return absl::InvalidArgumentError(absl::StrCat(field, ": missing"));
    return fallback;
  }
  return EsiNumber(a, field, lo, hi);
}

// xs:boolean as ETG.2000 uses it ("1"/"0"/"true"/"false"); absent: false.
absl::StatusOr<bool> AttrBool(const XMLElement& e, const char* name, const std::string& path) {
  const char* a = e.Attribute(name);
  if (a == nullptr) return false;
  const absl::string_view v = absl::StripAsciiWhitespace(a);
  if (v == "1" || v == "true") return true;
  if (v == "0" || v == "false") return false;
  return absl::InvalidArgumentError(
      absl::StrCat(path, " ", name, ": ", Quoted(a), " is not a boolean"));
}

std::string Text(const XMLElement* e) {
  if (e == nullptr || e->GetText() == nullptr) return "";
  return std::string(absl::StripAsciiWhitespace(e->GetText()));
}

std::uint8_t DataTypeCode(absl::string_view t) {
  static constexpr struct {
    const char* name;
    std::uint8_t code;
  } kTypes[] = {{"BOOL", 1},     {"BIT", 1},      {"SINT", 2},     {"INT", 3},
                {"DINT", 4},     {"USINT", 5},    {"UINT", 6},     {"UDINT", 7},
                {"REAL", 8},     {"INT24", 0x10}, {"LREAL", 0x11}, {"LINT", 0x15},
                {"ULINT", 0x1B}, {"BYTE", 5},     {"WORD", 6},     {"DWORD", 7}};
  for (const auto& d : kTypes) {
    if (t == d.name) return d.code;
  }
  return 0;
}

absl::StatusOr<SiiSmType> SmType(absl::string_view text, const std::string& path) {
  if (text == "MBoxOut") return SiiSmType::kMailboxOut;
  if (text == "MBoxIn") return SiiSmType::kMailboxIn;
  if (text == "Outputs") return SiiSmType::kOutputs;
  if (text == "Inputs") return SiiSmType::kInputs;
  if (text.empty() || text == "Unused") return SiiSmType::kUnused;
  return absl::InvalidArgumentError(absl::StrCat(
      path, ": ", Quoted(text), " is not a sync manager use (MBoxOut, MBoxIn, Outputs, Inputs)"));
}

absl::StatusOr<SiiFmmuUse> FmmuUse(absl::string_view text, const std::string& path) {
  if (text == "Outputs") return SiiFmmuUse::kOutputs;
  if (text == "Inputs") return SiiFmmuUse::kInputs;
  if (text == "MBoxState") return SiiFmmuUse::kSmStatus;
  if (text.empty() || text == "Unused") return SiiFmmuUse::kUnused;
  return absl::InvalidArgumentError(
      absl::StrCat(path, ": ", Quoted(text), " is not an FMMU use (Outputs, Inputs, MBoxState)"));
}

absl::StatusOr<SiiPdo> ParsePdo(const XMLElement& p, const std::string& path, int sm_count) {
  SiiPdo pdo;
  INKCELL_ASSIGN_OR_RETURN(std::int64_t index, ChildNumber(p, "Index", path, 0, 0xFFFF, true));
  pdo.index = static_cast<std::uint16_t>(index);
  pdo.name = Text(Child(p, "Name"));
  INKCELL_ASSIGN_OR_RETURN(std::int64_t sm, AttrNumber(p, "Sm", path, 0, 15, false, 0xFF));
  if (sm != 0xFF && sm >= sm_count) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, " Sm: ", sm, " names no sync manager (", sm_count, " described)"));
  }
  pdo.sm = static_cast<std::uint8_t>(sm);
  INKCELL_ASSIGN_OR_RETURN(bool fixed, AttrBool(p, "Fixed", path));
  INKCELL_ASSIGN_OR_RETURN(bool mandatory, AttrBool(p, "Mandatory", path));
  pdo.flags = static_cast<std::uint16_t>((mandatory ? 0x0001 : 0) | (fixed ? 0x0010 : 0) |
                                         (sm != 0xFF ? 0x0002 : 0));
  const std::vector<const XMLElement*> entries = Children(p, "Entry");
  if (entries.size() > 255) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": ", entries.size(), " entries, at most 255"));
  }
  for (std::size_t k = 0; k < entries.size(); ++k) {
    const XMLElement& en = *entries[k];
    const std::string ep = absl::StrCat(path, " Entry[", k, "]");
    SiiPdoEntry e;
    INKCELL_ASSIGN_OR_RETURN(std::int64_t ei, ChildNumber(en, "Index", ep, 0, 0xFFFF, true));
    e.index = static_cast<std::uint16_t>(ei);
    // A gap (Index 0) has no SubIndex.
    INKCELL_ASSIGN_OR_RETURN(std::int64_t sub, ChildNumber(en, "SubIndex", ep, 0, 255, ei != 0));
    e.subindex = static_cast<std::uint8_t>(sub);
    INKCELL_ASSIGN_OR_RETURN(std::int64_t bits, ChildNumber(en, "BitLen", ep, 1, 255, true));
    e.bits = static_cast<std::uint8_t>(bits);
    e.name = Text(Child(en, "Name"));
    e.data_type = DataTypeCode(Text(Child(en, "DataType")));
    pdo.entries.push_back(std::move(e));
  }
  return pdo;
}

absl::StatusOr<SiiDcMode> ParseOpMode(const XMLElement& m, const std::string& path) {
  SiiDcMode d;
  d.name = Text(Child(m, "Name"));
  INKCELL_ASSIGN_OR_RETURN(std::int64_t aa,
                           ChildNumber(m, "AssignActivate", path, 0, 0xFFFF, true));
  d.assign_activate = static_cast<std::uint16_t>(aa);
  constexpr std::int64_t kI32 = std::numeric_limits<std::int32_t>::max();
  if (const XMLElement* c = Child(m, "CycleTimeSync0"); c != nullptr) {
    const std::string f = absl::StrCat(path, " CycleTimeSync0");
    INKCELL_ASSIGN_OR_RETURN(std::int64_t t, EsiNumber(Text(c), f, 0, 0xFFFFFFFF));
    d.cycle_time0_ns = static_cast<std::uint32_t>(t);
    INKCELL_ASSIGN_OR_RETURN(std::int64_t fac,
                             AttrNumber(*c, "Factor", f, -32768, 32767, false, 1));
    d.sync0_cycle_factor = static_cast<std::int16_t>(fac);
  }
  if (const XMLElement* c = Child(m, "CycleTimeSync1"); c != nullptr) {
    const std::string f = absl::StrCat(path, " CycleTimeSync1");
    INKCELL_ASSIGN_OR_RETURN(std::int64_t fac,
                             AttrNumber(*c, "Factor", f, -32768, 32767, false, 0));
    d.sync1_cycle_factor = static_cast<std::int16_t>(fac);
  }
  INKCELL_ASSIGN_OR_RETURN(std::int64_t s0,
                           ChildNumber(m, "ShiftTimeSync0", path, -kI32 - 1, kI32, false));
  d.shift_time0_ns = static_cast<std::int32_t>(s0);
  INKCELL_ASSIGN_OR_RETURN(std::int64_t s1,
                           ChildNumber(m, "ShiftTimeSync1", path, -kI32 - 1, kI32, false));
  d.shift_time1_ns = static_cast<std::int32_t>(s1);
  return d;
}

std::uint16_t PhysicsPorts(absl::string_view physics) {
  std::uint16_t ports = 0;
  for (std::size_t i = 0; i < physics.size() && i < 4; ++i) {
    const int code = physics[i] == 'Y' ? 1 : physics[i] == 'H' ? 2 : physics[i] == 'K' ? 3 : 0;
    ports = static_cast<std::uint16_t>(ports | (code << (4 * i)));
  }
  return ports;
}

absl::StatusOr<EsiDevice> ParseDevice(const XMLElement& d, int n, std::uint32_t vendor) {
  EsiDevice dev;
  dev.vendor = vendor;
  std::string path = absl::StrCat("Device[", n, "]");
  const XMLElement* type = Child(d, "Type");
  if (type == nullptr) return absl::InvalidArgumentError(absl::StrCat(path, " Type: missing"));
  dev.type = Text(type);
  if (!dev.type.empty()) absl::StrAppend(&path, " (", dev.type.substr(0, 40), ")");
  const std::string tp = absl::StrCat(path, " Type");
  INKCELL_ASSIGN_OR_RETURN(std::int64_t product,
                           AttrNumber(*type, "ProductCode", tp, 0, 0xFFFFFFFF, true));
  INKCELL_ASSIGN_OR_RETURN(std::int64_t rev,
                           AttrNumber(*type, "RevisionNo", tp, 0, 0xFFFFFFFF, true));
  dev.product = static_cast<std::uint32_t>(product);
  dev.revision = static_cast<std::uint32_t>(rev);
  dev.name = Text(Child(d, "Name"));
  dev.group = Text(Child(d, "GroupType"));
  if (const char* ph = d.Attribute("Physics"); ph != nullptr) dev.physical_ports = PhysicsPorts(ph);

  const std::vector<const XMLElement*> fmmus = Children(d, "Fmmu");
  if (fmmus.size() > 16) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": ", fmmus.size(), " Fmmu, at most 16"));
  }
  for (std::size_t k = 0; k < fmmus.size(); ++k) {
    INKCELL_ASSIGN_OR_RETURN(SiiFmmuUse u,
                             FmmuUse(Text(fmmus[k]), absl::StrCat(path, " Fmmu[", k, "]")));
    dev.fmmus.push_back(u);
  }
  const std::vector<const XMLElement*> sms = Children(d, "Sm");
  if (sms.size() > 16) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": ", sms.size(), " Sm, at most 16"));
  }
  for (std::size_t k = 0; k < sms.size(); ++k) {
    const XMLElement& s = *sms[k];
    const std::string sp = absl::StrCat(path, " Sm[", k, "]");
    SiiSyncManager sm;
    sm.index = static_cast<int>(k);
    INKCELL_ASSIGN_OR_RETURN(sm.type, SmType(Text(&s), sp));
    INKCELL_ASSIGN_OR_RETURN(std::int64_t start,
                             AttrNumber(s, "StartAddress", sp, 0, 0xFFFF, true));
    INKCELL_ASSIGN_OR_RETURN(std::int64_t size, AttrNumber(s, "DefaultSize", sp, 0, 0xFFFF, false));
    INKCELL_ASSIGN_OR_RETURN(std::int64_t ctrl, AttrNumber(s, "ControlByte", sp, 0, 0xFF, true));
    INKCELL_ASSIGN_OR_RETURN(std::int64_t en, AttrNumber(s, "Enable", sp, 0, 0xFF, false));
    sm.start = static_cast<std::uint16_t>(start);
    sm.length = static_cast<std::uint16_t>(size);
    sm.control = static_cast<std::uint8_t>(ctrl);
    sm.enable = static_cast<std::uint8_t>(en);
    if ((sm.type == SiiSmType::kMailboxOut || sm.type == SiiSmType::kMailboxIn) && sm.length == 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(sp, " DefaultSize: a mailbox sync manager needs its size"));
    }
    dev.sync_managers.push_back(sm);
  }
  const int sm_count = static_cast<int>(dev.sync_managers.size());
  for (const bool rx : {true, false}) {
    const std::vector<const XMLElement*> pdos = Children(d, rx ? "RxPdo" : "TxPdo");
    if (pdos.size() > 512) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": ", pdos.size(), " PDOs, at most 512"));
    }
    for (std::size_t k = 0; k < pdos.size(); ++k) {
      INKCELL_ASSIGN_OR_RETURN(
          SiiPdo p,
          ParsePdo(*pdos[k], absl::StrCat(path, rx ? " RxPdo[" : " TxPdo[", k, "]"), sm_count));
      (rx ? dev.rx_pdos : dev.tx_pdos).push_back(std::move(p));
    }
  }
  if (const XMLElement* mb = Child(d, "Mailbox"); mb != nullptr) {
    const std::string mp = absl::StrCat(path, " Mailbox");
    INKCELL_ASSIGN_OR_RETURN(bool dll, AttrBool(*mb, "DataLinkLayer", mp));
    if (dll) dev.flags |= general_flags::kMailboxDataLinkLayer;
    static constexpr struct {
      const char* name;
      std::uint16_t bit;
    } kProtocols[] = {{"AoE", 0x01}, {"EoE", 0x02}, {"CoE", 0x04},
                      {"FoE", 0x08}, {"SoE", 0x10}, {"VoE", 0x20}};
    for (const auto& p : kProtocols) {
      if (Child(*mb, p.name) != nullptr) dev.mailbox_protocols |= p.bit;
    }
    if (const XMLElement* coe = Child(*mb, "CoE"); coe != nullptr) {
      const std::string cp = absl::StrCat(mp, " CoE");
      dev.coe_details = coe_details::kSdo;
      static constexpr struct {
        const char* name;
        std::uint8_t bit;
      } kDetails[] = {{"SdoInfo", coe_details::kSdoInfo},
                      {"PdoAssign", coe_details::kPdoAssign},
                      {"PdoConfig", coe_details::kPdoConfig},
                      {"PdoUpload", coe_details::kUploadAtStartup},
                      {"CompleteAccess", coe_details::kSdoCompleteAccess}};
      for (const auto& dt : kDetails) {
        INKCELL_ASSIGN_OR_RETURN(bool on, AttrBool(*coe, dt.name, cp));
        if (on) dev.coe_details |= dt.bit;
      }
    }
    const bool has_mbx_sms = sm_count >= 2 && dev.sync_managers[0].type == SiiSmType::kMailboxOut &&
                             dev.sync_managers[1].type == SiiSmType::kMailboxIn;
    if (dev.mailbox_protocols != 0 && !has_mbx_sms) {
      return absl::InvalidArgumentError(
          absl::StrCat(mp, ": a mailbox needs Sm[0] MBoxOut and Sm[1] MBoxIn"));
    }
  }
  if (const XMLElement* dc = Child(d, "Dc"); dc != nullptr) {
    const std::vector<const XMLElement*> modes = Children(*dc, "OpMode");
    if (modes.size() > 16) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, " Dc: ", modes.size(), " OpMode, at most 16"));
    }
    for (std::size_t k = 0; k < modes.size(); ++k) {
      INKCELL_ASSIGN_OR_RETURN(SiiDcMode m,
                               ParseOpMode(*modes[k], absl::StrCat(path, " Dc OpMode[", k, "]")));
      dev.dc_modes.push_back(std::move(m));
    }
  }
  return dev;
}

}  // namespace

std::vector<std::uint32_t> EsiDevice::EntriesOf(bool rx) const {
  std::vector<std::uint32_t> out;
  for (const SiiPdo& p : rx ? rx_pdos : tx_pdos) {
    if (p.sm == 0xFF) continue;
    for (const SiiPdoEntry& e : p.entries) {
      out.push_back((static_cast<std::uint32_t>(e.index) << 16) |
                    (static_cast<std::uint32_t>(e.subindex) << 8) | e.bits);
    }
  }
  return out;
}

const SiiDcMode* EsiDevice::Sync0Mode() const {
  for (const SiiDcMode& m : dc_modes) {
    if (m.assign_activate & 0x0200) return &m;
  }
  return nullptr;
}

absl::StatusOr<const EsiDevice*> EsiFile::Find(std::uint32_t product, std::uint32_t revision,
                                               std::uint32_t revision_mask) const {
  std::string have;
  for (const EsiDevice& d : devices) {
    if (d.product == product && (d.revision & revision_mask) == (revision & revision_mask)) {
      return &d;
    }
    absl::StrAppendFormat(&have, "%sproduct 0x%08x revision 0x%08x", have.empty() ? "" : ", ",
                          d.product, d.revision);
  }
  return absl::NotFoundError(absl::StrFormat(
      "no device product 0x%08x revision 0x%08x (mask 0x%08x) in the ESI file, which has %s",
      product, revision, revision_mask, have));
}

absl::StatusOr<EsiFile> ParseEsi(absl::string_view xml) {
  if (xml.size() > kMaxEsiBytes) {
    return absl::InvalidArgumentError(
        absl::StrCat("ESI: ", xml.size(), " bytes, more than ", kMaxEsiBytes));
  }
  tinyxml2::XMLDocument doc;
  if (doc.Parse(xml.data(), xml.size()) != tinyxml2::XML_SUCCESS) {
    return absl::InvalidArgumentError(
        absl::StrCat("ESI: malformed XML at line ", doc.ErrorLineNum(), ": ", doc.ErrorName()));
  }
  const XMLElement* root = doc.RootElement();
  if (root == nullptr || LocalName(*root) != "EtherCATInfo") {
    return absl::InvalidArgumentError(
        absl::StrCat("ESI: the root element is ",
                     root == nullptr ? "missing" : Quoted(root->Name()), ", not EtherCATInfo"));
  }
  EsiFile f;
  const XMLElement* vendor = Child(*root, "Vendor");
  if (vendor == nullptr) return absl::InvalidArgumentError("ESI Vendor: missing");
  INKCELL_ASSIGN_OR_RETURN(std::int64_t vid,
                           ChildNumber(*vendor, "Id", "ESI Vendor", 0, 0xFFFFFFFF, true));
  f.vendor = static_cast<std::uint32_t>(vid);
  f.vendor_name = Text(Child(*vendor, "Name"));
  const XMLElement* desc = Child(*root, "Descriptions");
  const XMLElement* devices = desc != nullptr ? Child(*desc, "Devices") : nullptr;
  if (devices == nullptr) return absl::InvalidArgumentError("ESI Descriptions Devices: missing");
  const std::vector<const XMLElement*> list = Children(*devices, "Device");
  if (list.empty()) return absl::InvalidArgumentError("ESI Descriptions Devices: no Device");
  for (std::size_t k = 0; k < list.size(); ++k) {
    absl::StatusOr<EsiDevice> d = ParseDevice(*list[k], static_cast<int>(k), f.vendor);
    if (!d.ok()) return absl::InvalidArgumentError(absl::StrCat("ESI ", d.status().message()));
    f.devices.push_back(*std::move(d));
  }
  return f;
}

absl::StatusOr<EsiFile> LoadEsiFile(const std::string& path) {
  INKCELL_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path, kMaxEsiBytes));
  absl::StatusOr<EsiFile> f = ParseEsi(text);
  if (!f.ok()) return absl::InvalidArgumentError(absl::StrCat(path, ": ", f.status().message()));
  return f;
}

}  // namespace inkcell::ethercat
