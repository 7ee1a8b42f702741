#include "services/motion/ethercat/cell_bus.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/status_macros.h"
#include "services/motion/ethercat/esi.h"
#include "services/motion/ethercat/frame.h"
#include "services/motion/ethercat/sdo_client.h"

namespace inkcell::ethercat {

namespace {

std::string Hex8(std::uint32_t v) { return absl::StrFormat("0x%08x", v); }

template <typename T>
std::vector<std::uint8_t> Le(T v) {
  std::vector<std::uint8_t> b(sizeof(T));
  for (std::size_t i = 0; i < sizeof(T); ++i) {
    b[i] = static_cast<std::uint8_t>(static_cast<std::uint64_t>(v) >> (8 * i));
  }
  return b;
}

absl::Status Write(EthercatBus& bus, int slave, std::uint16_t index, std::uint8_t sub,
                   const std::vector<std::uint8_t>& data) {
  return bus.SdoDownload(slave, index, sub, data);
}

// The PDO mapping of one direction: clear the assignment, write the mapping entries, set the
// count, then assign the PDO (ETG.1020 order). Without `reassign` (the slave's SII does not offer
// PDO assignment) only the mapping of the PDO already assigned is rewritten.
absl::Status MapPdo(EthercatBus& bus, int slave, std::uint16_t assign, std::uint16_t pdo,
                    const std::vector<std::uint32_t>& entries, bool reassign) {
  if (reassign) INKCELL_RETURN_IF_ERROR(Write(bus, slave, assign, 0, Le<std::uint8_t>(0)));
  INKCELL_RETURN_IF_ERROR(Write(bus, slave, pdo, 0, Le<std::uint8_t>(0)));
  for (std::size_t i = 0; i < entries.size(); ++i) {
    INKCELL_RETURN_IF_ERROR(
        Write(bus, slave, pdo, static_cast<std::uint8_t>(i + 1), Le<std::uint32_t>(entries[i])));
  }
  INKCELL_RETURN_IF_ERROR(
      Write(bus, slave, pdo, 0, Le<std::uint8_t>(static_cast<std::uint8_t>(entries.size()))));
  if (!reassign) return absl::OkStatus();
  INKCELL_RETURN_IF_ERROR(Write(bus, slave, assign, 1, Le<std::uint16_t>(pdo)));
  return Write(bus, slave, assign, 0, Le<std::uint8_t>(1));
}

std::string StateError(const SlaveInfo& s, AlState want, const SlaveState& st) {
  return absl::StrFormat("%s refused %s: AL status code 0x%04x %s (state %s)",
                         SlaveName(s.position, s.station), AlStateName(want), st.al_code,
                         AlCodeText(st.al_code), AlStateName(st.state));
}

std::string IdentityText(const SlaveIdentity& id) {
  return absl::StrCat("vendor ", Hex8(id.vendor), " product ", Hex8(id.product), " revision ",
                      Hex8(id.revision));
}

std::string RoleText(const SlaveSpec& spec) {
  switch (spec.role) {
    case SlaveRole::kAxis:
      return absl::StrCat("axis q", spec.axis + 1);
    case SlaveRole::kValveIo:
      return "the valve I/O";
    case SlaveRole::kEstopInput:
      return "the e-stop input";
  }
  return "?";
}

std::string EntriesText(const std::vector<std::uint32_t>& e) {
  std::string t;
  for (std::uint32_t v : e) absl::StrAppend(&t, t.empty() ? "" : " ", Hex8(v));
  return t.empty() ? "nothing" : t;
}

// Reads an unsigned value of up to 4 bytes by SDO.
absl::StatusOr<std::uint32_t> UploadUnsigned(EthercatBus& bus, int slave, std::uint16_t index,
                                             std::uint8_t sub) {
  INKCELL_ASSIGN_OR_RETURN(std::vector<std::uint8_t> b, bus.SdoUpload(slave, index, sub));
  if (b.empty() || b.size() > 4) {
    return absl::FailedPreconditionError(
        absl::StrFormat("%s: object 0x%04x:%02x has %d bytes, expected 1..4",
                        SlaveName(slave, bus.slaves()[slave].station), index, sub, b.size()));
  }
  std::uint32_t v = 0;
  for (std::size_t i = b.size(); i-- > 0;) v = (v << 8) | b[i];
  return v;
}

// The entries of every PDO assigned in `assign` (0x1C12/0x1C13), in order; an SDO abort on the
// assignment itself is NOT_FOUND (the caller falls back to the SII's PDOs).
absl::StatusOr<std::vector<std::uint32_t>> ReadAssignedEntries(EthercatBus& bus, int slave,
                                                               std::uint16_t assign) {
  const std::string name = SlaveName(slave, bus.slaves()[slave].station);
  absl::StatusOr<std::uint32_t> n = UploadUnsigned(bus, slave, assign, 0);
  if (!n.ok()) {
    if (absl::IsFailedPrecondition(n.status())) return absl::NotFoundError(n.status().message());
    return n.status();
  }
  if (*n > 16) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "%s: 0x%04x assigns %d PDOs, more than the 16 the master takes", name, assign, *n));
  }
  std::vector<std::uint32_t> entries;
  for (std::uint32_t k = 1; k <= *n; ++k) {
    INKCELL_ASSIGN_OR_RETURN(std::uint32_t pdo,
                             UploadUnsigned(bus, slave, assign, static_cast<std::uint8_t>(k)));
    INKCELL_ASSIGN_OR_RETURN(std::uint32_t m,
                             UploadUnsigned(bus, slave, static_cast<std::uint16_t>(pdo), 0));
    if (m > 64) {
      return absl::FailedPreconditionError(
          absl::StrFormat("%s: PDO 0x%04x maps %d entries, more than 64", name, pdo, m));
    }
    for (std::uint32_t e = 1; e <= m; ++e) {
      INKCELL_ASSIGN_OR_RETURN(std::uint32_t v,
                               UploadUnsigned(bus, slave, static_cast<std::uint16_t>(pdo),
                                              static_cast<std::uint8_t>(e)));
      entries.push_back(v);
    }
  }
  return entries;
}

// The SII's PDO entries of one direction on SM `sm` (for slaves without CoE assignment).
std::vector<std::uint32_t> SiiEntries(const SiiInfo& sii, bool rx, int sm) {
  std::vector<std::uint32_t> e;
  for (const SiiPdo& p : rx ? sii.rx_pdos : sii.tx_pdos) {
    if (p.sm != sm) continue;
    for (const SiiPdoEntry& en : p.entries) {
      e.push_back((static_cast<std::uint32_t>(en.index) << 16) |
                  (static_cast<std::uint32_t>(en.subindex) << 8) | en.bits);
    }
  }
  return e;
}

std::size_t EntryBits(const std::vector<std::uint32_t>& entries) {
  std::size_t bits = 0;
  for (std::uint32_t e : entries) bits += e & 0xFF;
  return bits;
}

// Byte offset of object `index`:00 of `bits` in the mapping, -1 when not mapped;
// INVALID_ARGUMENT when mapped at a bit offset or with another size.
absl::StatusOr<int> FindObject(const std::vector<std::uint32_t>& entries, std::uint16_t index,
                               int bits, const std::string& name) {
  std::size_t at = 0;
  for (std::uint32_t e : entries) {
    if ((e >> 16) == index && ((e >> 8) & 0xFF) == 0) {
      if (static_cast<int>(e & 0xFF) != bits || at % 8 != 0) {
        return absl::FailedPreconditionError(absl::StrFormat(
            "%s: object 0x%04x is mapped with %d bits at bit %d, the master needs %d bits on a "
            "byte boundary",
            name, index, e & 0xFF, at, bits));
      }
      return static_cast<int>(at / 8);
    }
    at += e & 0xFF;
  }
  return -1;
}

// Process data SM `type` of the slave from its SII (index, start, control), or the defaults.
void SmFromSii(const SiiInfo& sii, SiiSmType type, int& index, std::uint16_t& start,
               std::uint8_t& control, std::uint16_t fallback_start) {
  if (const SiiSyncManager* m = sii.FindSm(type); m != nullptr) {
    index = m->index;
    start = m->start;
    control = m->control;
    return;
  }
  start = fallback_start;
}

// The PDO mapping of one direction of `slave`: the wanted entries written where the SII lets
// the master configure them, then the assignment read back (the SII's PDOs without CoE).
absl::StatusOr<std::vector<std::uint32_t>> SetUpMapping(EthercatBus& bus, const SlaveInfo& s,
                                                        bool rx, int sm,
                                                        const std::vector<std::uint32_t>& want) {
  const std::uint16_t assign = rx ? obj::kRxPdoAssign : obj::kTxPdoAssign;
  std::uint16_t pdo = rx ? obj::kRxPdoMap : obj::kTxPdoMap;
  for (const SiiPdo& p : rx ? s.sii.rx_pdos : s.sii.tx_pdos) {
    if (p.sm == sm) {
      pdo = p.index;
      break;
    }
  }
  if (s.has_coe() && !want.empty()) {
    const SiiPdo* sp = s.sii.FindPdo(pdo);
    const bool configurable =
        (!s.sii.has_general || s.sii.general.pdo_config()) && (sp == nullptr || !sp->fixed());
    const bool reassign = !s.sii.has_general || s.sii.general.pdo_assign();
    if (configurable) {
      INKCELL_RETURN_IF_ERROR(MapPdo(bus, s.position, assign, pdo, want, reassign));
    }
  }
  if (s.has_coe()) {
    absl::StatusOr<std::vector<std::uint32_t>> e = ReadAssignedEntries(bus, s.position, assign);
    if (e.ok() || !absl::IsNotFound(e.status())) return e;
  }
  return SiiEntries(s.sii, rx, sm);
}

}  // namespace

const char* SlaveRoleName(SlaveRole role) {
  switch (role) {
    case SlaveRole::kAxis:
      return "axis";
    case SlaveRole::kValveIo:
      return "valve_io";
    case SlaveRole::kEstopInput:
      return "estop_input";
  }
  return "unknown";
}

int ChooseSyncType(bool dc, int supported) {
  if (supported < 0) return dc ? 2 : 0;
  if (dc && (supported & 0x0004)) return 2;  // bits 2..4 = 001: DC SYNC0
  if (supported & 0x0001) return 0;          // free run
  if (supported & 0x0002) return 1;          // synchronous with the SM2 event
  return -1;
}

std::vector<SlaveSpec> BusConfig::Chain() const {
  if (!slaves.empty()) return slaves;
  std::vector<SlaveSpec> chain;
  for (int i = 0; i < drives; ++i) {
    SlaveSpec d;
    d.role = SlaveRole::kAxis;
    d.axis = i;
    d.identity = kDriveIdentity;
    d.rx_entries.assign(std::begin(kDefaultRxEntries), std::end(kDefaultRxEntries));
    d.tx_entries.assign(std::begin(kDefaultTxEntries), std::end(kDefaultTxEntries));
    d.axis_name_object = 0x2000;
    chain.push_back(d);
  }
  for (int i = 0; i < io_slaves; ++i) {
    SlaveSpec io;
    io.role = i == 0 ? SlaveRole::kValveIo : SlaveRole::kEstopInput;
    io.identity = kIoIdentity;
    chain.push_back(io);
  }
  return chain;
}

int BusConfig::SlaveOfAxis(int axis) const {
  if (slaves.empty()) return axis >= 0 && axis < drives ? axis : -1;
  for (std::size_t i = 0; i < slaves.size(); ++i) {
    if (slaves[i].role == SlaveRole::kAxis && slaves[i].axis == axis) return static_cast<int>(i);
  }
  return -1;
}

absl::Status BusConfig::Validate() const {
  if (drives < 1 || drives > 64) {
    return absl::InvalidArgumentError(absl::StrCat("bus.drives: ", drives, " is outside [1, 64]"));
  }
  if (io_slaves < 0 || io_slaves > 8) {
    return absl::InvalidArgumentError(
        absl::StrCat("bus.io_slaves: ", io_slaves, " is outside [0, 8]"));
  }
  if (cycle_ns < 100'000 || cycle_ns > 100'000'000) {
    return absl::InvalidArgumentError(
        absl::StrCat("bus.cycle_ns: ", cycle_ns, " is outside [100000, 100000000]"));
  }
  if (!drive_settings.empty() && static_cast<int>(drive_settings.size()) != drives) {
    return absl::InvalidArgumentError(absl::StrCat("bus.drive_settings: ", drive_settings.size(),
                                                   " entries for ", drives, " drives"));
  }
  if (!slaves.empty()) {
    if (slaves.size() > 72) {
      return absl::InvalidArgumentError(
          absl::StrCat("bus.slaves: ", slaves.size(), " slaves, at most 72"));
    }
    std::vector<int> seen(drives, 0);
    int axes = 0;
    for (std::size_t i = 0; i < slaves.size(); ++i) {
      const SlaveSpec& sp = slaves[i];
      const std::string f = absl::StrCat("bus.slaves[", i, "].");
      if (sp.role == SlaveRole::kAxis) {
        if (sp.axis < 0 || sp.axis >= drives || seen[sp.axis]++) {
          return absl::InvalidArgumentError(
              absl::StrCat(f, "axis: ", sp.axis + 1, " is outside 1..", drives, " or given twice"));
        }
        ++axes;
        if (sp.axis_name_object != 0 &&
            (sp.axis_name_object < 0x2000 || sp.axis_name_object > 0x5FFF)) {
          return absl::InvalidArgumentError(
              absl::StrFormat("%saxis_name_object: 0x%04x is not a vendor object (0x2000..0x5FFF)",
                              f, sp.axis_name_object));
        }
      }
      if (sp.valve_bit < 0 || sp.valve_bit > 8 * 1024 || sp.estop_bit < -1 ||
          sp.estop_bit > 8 * 1024) {
        return absl::InvalidArgumentError(absl::StrCat(f, "valve_bit/estop_bit: ", sp.valve_bit,
                                                       "/", sp.estop_bit, " out of range"));
      }
    }
    if (axes != drives) {
      return absl::InvalidArgumentError(
          absl::StrCat("bus.slaves: ", axes, " axis slaves for ", drives, " axes"));
    }
  }
  for (int i = 0; i < drives; ++i) {
    const DriveSettings d = Drive(i);
    const std::string f = absl::StrCat("bus.drive_settings[", i, "].");
    if (d.axis_name.empty() || d.axis_name.size() > 32) {
      return absl::InvalidArgumentError(
          absl::StrCat(f, "axis_name: '", d.axis_name, "' must have 1..32 bytes"));
    }
    if (d.following_error_window_counts == 0xFFFFFFFFu || d.following_error_window_counts == 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(f, "following_error_window_counts: ", d.following_error_window_counts,
                       " (0 or 0xFFFFFFFF would disable the check)"));
    }
    if (d.following_error_timeout_ms == 0) {
      return absl::InvalidArgumentError(absl::StrCat(f, "following_error_timeout_ms: 0"));
    }
    if (d.min_position_counts >= d.max_position_counts) {
      return absl::InvalidArgumentError(absl::StrCat(
          f, "min_position_counts: ", d.min_position_counts, " >= max ", d.max_position_counts));
    }
  }
  return absl::OkStatus();
}

DriveSettings BusConfig::Drive(int i) const {
  if (!drive_settings.empty()) return drive_settings[i];
  DriveSettings d;
  d.axis_name = absl::StrCat("q", i + 1);
  return d;
}

absl::Status WaitForState(EthercatBus& bus, int slave, AlState state, absl::Duration timeout,
                          const std::function<absl::Status()>& between_polls, Clock* clock) {
  Clock& c = clock != nullptr ? *clock : DefaultMonotonicClock();
  INKCELL_RETURN_IF_ERROR(bus.RequestState(slave, state));
  const std::int64_t deadline_ns = c.NowNs() + absl::ToInt64Nanoseconds(timeout);
  const int n = static_cast<int>(bus.slaves().size());
  std::vector<bool> done(n, false);
  while (true) {
    if (between_polls) INKCELL_RETURN_IF_ERROR(between_polls());
    bool all = true;
    for (int i = 0; i < n; ++i) {
      if ((slave != kAllSlaves && i != slave) || done[i]) continue;
      INKCELL_ASSIGN_OR_RETURN(SlaveState st, bus.ReadState(i));
      if (st.error) {
        return absl::FailedPreconditionError(StateError(bus.slaves()[i], state, st));
      }
      if (st.state == state) {
        done[i] = true;
      } else {
        all = false;
      }
    }
    if (all) return absl::OkStatus();
    if (c.NowNs() >= deadline_ns) {
      for (int i = 0; i < n; ++i) {
        if ((slave != kAllSlaves && i != slave) || done[i]) continue;
        INKCELL_ASSIGN_OR_RETURN(SlaveState st, bus.ReadState(i));
        const SlaveInfo& s = bus.slaves()[i];
        return absl::DeadlineExceededError(absl::StrFormat(
            "%s did not reach %s within %s: state %s, AL status code 0x%04x %s",
            SlaveName(s.position, s.station), AlStateName(state), absl::FormatDuration(timeout),
            AlStateName(st.state), st.al_code, AlCodeText(st.al_code)));
      }
      return absl::OkStatus();
    }
    if (!between_polls) c.SleepForNs(500'000);
  }
}

namespace {

// What the cell's ESI file of slave `i` gives its spec (see SlaveSpec::esi_file). Before the
// scan: a wrong file is INVALID_ARGUMENT naming the bus entry and the file.
absl::Status ApplyEsi(SlaveSpec& spec, int i) {
  if (spec.esi_file.empty()) return absl::OkStatus();
  const std::string f = absl::StrCat("bus.slaves[", i, "].esi");
  absl::StatusOr<EsiFile> esi = LoadEsiFile(spec.esi_file);
  if (!esi.ok()) {
    return absl::Status(esi.status().code(), absl::StrCat(f, ": ", esi.status().message()));
  }
  const EsiDevice* d = nullptr;
  if (spec.identity_from_esi) {
    if (esi->devices.size() != 1) {
      return absl::InvalidArgumentError(
          absl::StrCat(f, ": '", spec.esi_file, "' describes ", esi->devices.size(),
                       " devices; give vendor, product and revision to choose one"));
    }
    d = &esi->devices[0];
    spec.identity = {d->vendor, d->product, d->revision};
  } else {
    if (esi->vendor != spec.identity.vendor) {
      return absl::InvalidArgumentError(absl::StrCat(f, ": '", spec.esi_file, "' is of vendor ",
                                                     Hex8(esi->vendor), ", the entry names vendor ",
                                                     Hex8(spec.identity.vendor)));
    }
    absl::StatusOr<const EsiDevice*> found =
        esi->Find(spec.identity.product, spec.identity.revision, spec.revision_mask);
    if (!found.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat(f, ": '", spec.esi_file, "': ", found.status().message()));
    }
    d = *found;
  }
  if (spec.role == SlaveRole::kAxis) {
    if (spec.rx_entries.empty()) spec.rx_entries = d->EntriesOf(true);
    if (spec.tx_entries.empty()) spec.tx_entries = d->EntriesOf(false);
  }
  if (spec.assign_activate == 0) {
    if (const SiiDcMode* m = d->Sync0Mode(); m != nullptr) {
      spec.assign_activate = m->assign_activate;
      spec.sync1_cycle_factor = m->sync1_cycle_factor;
    }
  }
  return absl::OkStatus();
}

// SYNC0 settings of a DC drive: the cell's (ESI) AssignActivate, else the SII's SYNC0 mode, else
// cyclic unit + SYNC0.
DcSyncSettings SyncSettings(const SlaveSpec& spec, const SlaveInfo& s, std::uint32_t cycle_ns) {
  DcSyncSettings d;
  d.cycle_ns = cycle_ns;
  std::int16_t sync1_factor = spec.sync1_cycle_factor;
  if (spec.assign_activate != 0) {
    d.assign_activate = spec.assign_activate;
  } else {
    for (const SiiDcMode& m : s.sii.dc_modes) {
      if (m.assign_activate & 0x0200) {
        d.assign_activate = m.assign_activate;
        sync1_factor = m.sync1_cycle_factor;
        break;
      }
    }
  }
  if (d.assign_activate & 0x0400) {
    d.sync1_cycle_ns = cycle_ns * static_cast<std::uint32_t>(std::max<int>(1, sync1_factor));
  }
  return d;
}

// Counts per radian from 0x608F (encoder increments / motor revolutions), 0x6091 (motor / shaft
// revolutions) and 0x6092 (feed in user units / shaft revolutions); 0 when the drive has none.
absl::StatusOr<double> DriveCountsPerRad(EthercatBus& bus, int slave) {
  auto ratio = [&](std::uint16_t index) -> absl::StatusOr<double> {
    absl::StatusOr<std::uint32_t> num = UploadUnsigned(bus, slave, index, 1);
    if (!num.ok()) {
      if (absl::IsFailedPrecondition(num.status())) return 0.0;  // not there: optional
      return num.status();
    }
    INKCELL_ASSIGN_OR_RETURN(std::uint32_t den, UploadUnsigned(bus, slave, index, 2));
    if (*num == 0 || den == 0) return 0.0;
    return static_cast<double>(*num) / den;
  };
  constexpr double kTwoPi = 6.283185307179586;
  INKCELL_ASSIGN_OR_RETURN(double feed, ratio(0x6092));
  if (feed > 0) return feed / kTwoPi;
  INKCELL_ASSIGN_OR_RETURN(double encoder, ratio(0x608F));
  if (encoder == 0) return 0.0;
  INKCELL_ASSIGN_OR_RETURN(double gear, ratio(0x6091));
  return encoder * (gear > 0 ? gear : 1.0) / kTwoPi;
}

// CoE configuration of one axis drive in PRE-OP (see the file comment of cell_bus.h).
absl::Status ConfigureDrive(EthercatBus& bus, const BusConfig& config, const SlaveInfo& s,
                            ConfiguredSlave& c, BringUpResult& result) {
  const int i = s.position;
  const DriveSettings d = config.Drive(c.spec.axis);
  const std::string name = SlaveName(i, s.station);
  INKCELL_ASSIGN_OR_RETURN(std::vector<std::uint8_t> type, bus.SdoUpload(i, obj::kDeviceType, 0));
  // Low word: the device profile (402); the high word is the drive's own (type, modules).
  if (type.size() != 4 || (GetU32(type.data()) & 0xFFFF) != (kDriveDeviceType & 0xFFFF)) {
    return absl::FailedPreconditionError(absl::StrCat(
        name, ": device type 0x1000 is ",
        type.size() == 4 ? Hex8(GetU32(type.data())) : absl::StrCat(type.size(), " bytes"),
        ", expected profile 402 (CiA 402 drive, e.g. ", Hex8(kDriveDeviceType), ")"));
  }
  // 0x1008 is optional (ETG.1020): without it the SII's device name.
  absl::StatusOr<std::vector<std::uint8_t>> dev = bus.SdoUpload(i, 0x1008, 0);
  if (!dev.ok() && !absl::IsFailedPrecondition(dev.status())) return dev.status();
  result.device_names[c.spec.axis] =
      dev.ok() ? std::string(dev->begin(), dev->end()) : s.sii.general.name;
  if (c.spec.axis_name_object != 0) {
    const std::vector<std::uint8_t> axis(d.axis_name.begin(), d.axis_name.end());
    INKCELL_RETURN_IF_ERROR(
        bus.SdoDownload(i, c.spec.axis_name_object, 0, axis, /*segmented=*/true));
    INKCELL_ASSIGN_OR_RETURN(std::vector<std::uint8_t> back,
                             bus.SdoUpload(i, c.spec.axis_name_object, 0));
    result.axis_names[c.spec.axis].assign(back.begin(), back.end());
    if (back != axis) {
      return absl::FailedPreconditionError(
          absl::StrFormat("%s: axis name 0x%04x reads back '%s', wrote '%s'", name,
                          c.spec.axis_name_object, result.axis_names[c.spec.axis], d.axis_name));
    }
  }
  INKCELL_RETURN_IF_ERROR(Write(bus, i, obj::kModesOfOperation, 0, Le<std::int8_t>(obj::kModeCsp)));
  INKCELL_RETURN_IF_ERROR(Write(bus, i, obj::kFollowingErrorWindow, 0,
                                Le<std::uint32_t>(d.following_error_window_counts)));
  INKCELL_RETURN_IF_ERROR(Write(bus, i, obj::kFollowingErrorTimeout, 0,
                                Le<std::uint16_t>(d.following_error_timeout_ms)));
  INKCELL_RETURN_IF_ERROR(
      Write(bus, i, obj::kQuickStopOption, 0, Le<std::int16_t>(d.quick_stop_option)));
  INKCELL_RETURN_IF_ERROR(
      Write(bus, i, obj::kSoftwareLimits, 1, Le<std::int32_t>(d.min_position_counts)));
  INKCELL_RETURN_IF_ERROR(
      Write(bus, i, obj::kSoftwareLimits, 2, Le<std::int32_t>(d.max_position_counts)));
  // Sync type: what 0x1C32:04 offers, DC SYNC0 where the ESC has DC.
  absl::StatusOr<std::uint32_t> supported = UploadUnsigned(bus, i, obj::kSyncOutput, 4);
  if (!supported.ok() && !absl::IsFailedPrecondition(supported.status())) {
    return supported.status();
  }
  c.sync_types_supported = supported.ok() ? static_cast<std::uint16_t>(*supported) : 0;
  c.sync_type = ChooseSyncType(s.dc_supported, supported.ok() ? static_cast<int>(*supported) : -1);
  if (c.sync_type < 0) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "%s: 0x1C32:04 = 0x%04x offers neither DC SYNC0 nor free run nor SM-synchronous", name,
        c.sync_types_supported));
  }
  if (supported.ok()) {
    INKCELL_RETURN_IF_ERROR(Write(bus, i, obj::kSyncOutput, 1,
                                  Le<std::uint16_t>(static_cast<std::uint16_t>(c.sync_type))));
    if (c.sync_type == 0) {
      // The local cycle of a free-running drive; read-only on some drives, which is fine.
      absl::Status st = Write(bus, i, obj::kSyncOutput, 2, Le<std::uint32_t>(config.cycle_ns));
      if (!st.ok() && !absl::IsFailedPrecondition(st)) return st;
    }
  }
  INKCELL_ASSIGN_OR_RETURN(c.drive_counts_per_rad, DriveCountsPerRad(bus, i));
  if (c.drive_counts_per_rad > 0 && d.counts_per_rad > 0 &&
      std::abs(c.drive_counts_per_rad - d.counts_per_rad) > 1e-6 * d.counts_per_rad) {
    result.notes.push_back(absl::StrFormat(
        "%s: 0x608F/0x6091/0x6092 give %.3f counts/rad, the cell uses %.3f (the cell's value is "
        "used)",
        name, c.drive_counts_per_rad, d.counts_per_rad));
  }
  INKCELL_ASSIGN_OR_RETURN(std::vector<std::uint8_t> window,
                           bus.SdoUpload(i, obj::kFollowingErrorWindow, 0));
  if (window.size() != 4 || GetU32(window.data()) != d.following_error_window_counts) {
    return absl::FailedPreconditionError(
        absl::StrCat(name, ": following error window 0x6065 did not keep the value written"));
  }
  return absl::OkStatus();
}

// Process data windows and mapping of any slave; the CiA 402 object offsets of an axis.
absl::Status ConfigureProcessData(EthercatBus& bus, const SlaveInfo& s, ConfiguredSlave& c) {
  const std::string name = SlaveName(s.position, s.station);
  const bool axis = c.spec.role == SlaveRole::kAxis;
  SlaveProcessData& pd = c.pd;
  pd.slave = s.position;
  SmFromSii(s.sii, SiiSmType::kOutputs, pd.output_sm, pd.output_start, pd.output_control,
            axis ? kDriveSm2Start : kIoSm2Start);
  SmFromSii(s.sii, SiiSmType::kInputs, pd.input_sm, pd.input_start, pd.input_control,
            axis ? kDriveSm3Start : kIoSm3Start);
  if (int f = s.sii.FindFmmu(SiiFmmuUse::kOutputs); f >= 0) pd.output_fmmu = f;
  if (int f = s.sii.FindFmmu(SiiFmmuUse::kInputs); f >= 0) pd.input_fmmu = f;
  INKCELL_ASSIGN_OR_RETURN(c.rx_entries,
                           SetUpMapping(bus, s, true, pd.output_sm, c.spec.rx_entries));
  INKCELL_ASSIGN_OR_RETURN(c.tx_entries,
                           SetUpMapping(bus, s, false, pd.input_sm, c.spec.tx_entries));
  const std::size_t out_bits = EntryBits(c.rx_entries);
  const std::size_t in_bits = EntryBits(c.tx_entries);
  if (out_bits > 8 * 1024 || in_bits > 8 * 1024) {
    return absl::FailedPreconditionError(absl::StrCat(name, ": process data of ", out_bits, "/",
                                                      in_bits, " bits, more than 1024 bytes"));
  }
  pd.output_bytes = static_cast<std::uint16_t>((out_bits + 7) / 8);
  pd.input_bytes = static_cast<std::uint16_t>((in_bits + 7) / 8);
  if (!s.sii.sync_managers.empty() && s.sii.rx_pdos.empty() && s.sii.tx_pdos.empty() &&
      !s.has_coe()) {
    // No PDO categories: the SM lengths the SII gives.
    if (const SiiSyncManager* m = s.sii.FindSm(SiiSmType::kOutputs)) pd.output_bytes = m->length;
    if (const SiiSyncManager* m = s.sii.FindSm(SiiSmType::kInputs)) pd.input_bytes = m->length;
  }
  if (s.sii.sync_managers.empty() && !axis && pd.output_bytes == 0 && pd.input_bytes == 0) {
    pd.output_bytes = pd.input_bytes = 1;  // an old I/O slave without categories: 1 + 1 byte
  }
  if (axis) {
    const auto need = [&](int off, std::uint16_t index, const char* what,
                          const std::vector<std::uint32_t>& map, bool rx) -> absl::Status {
      if (off >= 0) return absl::OkStatus();
      return absl::FailedPreconditionError(
          absl::StrFormat("%s: the %s mapping (%s) lacks 0x%04x %s", name, rx ? "RxPDO" : "TxPDO",
                          EntriesText(map), index, what));
    };
    INKCELL_ASSIGN_OR_RETURN(c.controlword, FindObject(c.rx_entries, obj::kControlword, 16, name));
    INKCELL_ASSIGN_OR_RETURN(c.target_position,
                             FindObject(c.rx_entries, obj::kTargetPosition, 32, name));
    INKCELL_ASSIGN_OR_RETURN(c.statusword, FindObject(c.tx_entries, obj::kStatusword, 16, name));
    INKCELL_ASSIGN_OR_RETURN(c.position_actual,
                             FindObject(c.tx_entries, obj::kPositionActual, 32, name));
    INKCELL_ASSIGN_OR_RETURN(c.following_error,
                             FindObject(c.tx_entries, obj::kFollowingErrorActual, 32, name));
    INKCELL_RETURN_IF_ERROR(
        need(c.controlword, obj::kControlword, "controlword", c.rx_entries, true));
    INKCELL_RETURN_IF_ERROR(
        need(c.target_position, obj::kTargetPosition, "target position", c.rx_entries, true));
    INKCELL_RETURN_IF_ERROR(
        need(c.statusword, obj::kStatusword, "statusword", c.tx_entries, false));
    INKCELL_RETURN_IF_ERROR(need(c.position_actual, obj::kPositionActual, "position actual value",
                                 c.tx_entries, false));
  }
  if (c.spec.role == SlaveRole::kValveIo && c.spec.valve_bit >= 8 * pd.output_bytes) {
    return absl::FailedPreconditionError(absl::StrCat(name, ": valve bit ", c.spec.valve_bit,
                                                      " is beyond its ", pd.output_bytes,
                                                      " output bytes"));
  }
  if (c.spec.role != SlaveRole::kAxis && c.spec.estop_bit >= 8 * pd.input_bytes) {
    return absl::FailedPreconditionError(absl::StrCat(name, ": e-stop bit ", c.spec.estop_bit,
                                                      " is beyond its ", pd.input_bytes,
                                                      " input bytes"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<BringUpResult> BringUpToSafeOp(EthercatBus& bus, const BusConfig& config) {
  INKCELL_RETURN_IF_ERROR(config.Validate());
  BringUpResult result;
  std::vector<SlaveSpec> chain = config.Chain();
  for (std::size_t i = 0; i < chain.size(); ++i) {
    INKCELL_RETURN_IF_ERROR(ApplyEsi(chain[i], static_cast<int>(i)));
  }
  INKCELL_ASSIGN_OR_RETURN(result.slaves, bus.Scan());
  const int expected = static_cast<int>(chain.size());
  if (static_cast<int>(result.slaves.size()) != expected) {
    return absl::FailedPreconditionError(
        absl::StrCat("expected ", expected, " slaves (", config.drives, " drives + ",
                     expected - config.drives, " I/O), found ", result.slaves.size()));
  }
  // Every identity before any slave leaves INIT.
  for (const SlaveInfo& s : result.slaves) {
    const SlaveSpec& want = chain[s.position];
    const bool same =
        s.identity.vendor == want.identity.vendor && s.identity.product == want.identity.product &&
        (s.identity.revision & want.revision_mask) == (want.identity.revision & want.revision_mask);
    if (!same) {
      return absl::FailedPreconditionError(
          absl::StrCat(SlaveName(s.position, s.station), ": found ", IdentityText(s.identity),
                       ", expected ", RoleText(want), ": ", IdentityText(want.identity), " (mask ",
                       Hex8(want.revision_mask), ")"));
    }
    if (want.role == SlaveRole::kAxis && !s.has_coe()) {
      return absl::FailedPreconditionError(
          absl::StrCat(SlaveName(s.position, s.station), ": the drive has no CoE mailbox"));
    }
  }
  INKCELL_RETURN_IF_ERROR(
      WaitForState(bus, kAllSlaves, AlState::kPreOp, config.state_timeout, {}, config.clock));

  result.device_names.assign(config.drives, "");
  result.axis_names.assign(config.drives, "");
  result.configured.resize(chain.size());
  std::vector<SlaveProcessData> pd;
  for (const SlaveInfo& s : result.slaves) {
    ConfiguredSlave& c = result.configured[s.position];
    c.spec = chain[s.position];
    if (c.spec.role == SlaveRole::kAxis) {
      INKCELL_RETURN_IF_ERROR(ConfigureDrive(bus, config, s, c, result));
    }
    INKCELL_RETURN_IF_ERROR(ConfigureProcessData(bus, s, c));
    pd.push_back(c.pd);
  }
  // One logical image: every slave's outputs, then its inputs, in chain order.
  INKCELL_ASSIGN_OR_RETURN(result.layout, bus.ConfigureProcessImage(pd));
  for (ConfiguredSlave& c : result.configured) {
    if (c.sync_type != 2) continue;
    const DcSyncSettings sync = SyncSettings(c.spec, result.slaves[c.pd.slave], config.cycle_ns);
    c.assign_activate = sync.assign_activate;
    INKCELL_RETURN_IF_ERROR(bus.ConfigureSync0(c.pd.slave, sync));
  }
  INKCELL_RETURN_IF_ERROR(
      WaitForState(bus, kAllSlaves, AlState::kSafeOp, config.state_timeout, {}, config.clock));
  return result;
}

CellImage::CellImage(const BusConfig& config, const BringUpResult& up)
    : drives_(config.drives),
      cw_(config.drives, 0),
      target_(config.drives, 0),
      sw_(config.drives, 0),
      pos_(config.drives, 0),
      fe_(config.drives, -1),
      outputs_(up.layout.output_bytes, 0),
      inputs_(up.layout.input_bytes, 0) {
  for (const ProcessImageLayout::Slave& s : up.layout.slaves) {
    if (s.input_bytes) ++safeop_wkc_min_;
    safeop_wkc_max_ = static_cast<std::uint16_t>(safeop_wkc_max_ + (s.input_bytes ? 1 : 0) +
                                                 (s.output_bytes ? 2 : 0));
    if (s.slave < 0 || s.slave >= static_cast<int>(up.configured.size())) continue;
    const ConfiguredSlave& c = up.configured[s.slave];
    const auto out = [&](int off) { return s.output_offset + static_cast<std::size_t>(off); };
    const auto in = [&](int off) { return s.input_offset + static_cast<std::size_t>(off); };
    switch (c.spec.role) {
      case SlaveRole::kAxis: {
        const int j = c.spec.axis;
        cw_[j] = out(c.controlword);
        target_[j] = out(c.target_position);
        sw_[j] = in(c.statusword);
        pos_[j] = in(c.position_actual);
        if (c.following_error >= 0) fe_[j] = static_cast<std::ptrdiff_t>(in(c.following_error));
        break;
      }
      case SlaveRole::kValveIo:
        if (s.output_bytes) {
          valve_.push_back(
              {out(c.spec.valve_bit / 8), static_cast<std::uint8_t>(1u << (c.spec.valve_bit % 8))});
        }
        [[fallthrough]];
      case SlaveRole::kEstopInput:
        if (c.spec.estop_bit >= 0 && s.input_bytes) {
          estop_.push_back(
              {in(c.spec.estop_bit / 8), static_cast<std::uint8_t>(1u << (c.spec.estop_bit % 8))});
        }
        break;
    }
  }
}

void CellImage::SetDrive(int i, std::uint16_t controlword, std::int32_t target_counts) {
  PutU16(outputs_.data() + cw_[i], controlword);
  PutU32(outputs_.data() + target_[i], static_cast<std::uint32_t>(target_counts));
}

DriveInputs CellImage::Drive(int i) const {
  DriveInputs d;
  d.statusword = GetU16(inputs_.data() + sw_[i]);
  d.position_counts = static_cast<std::int32_t>(GetU32(inputs_.data() + pos_[i]));
  if (fe_[i] >= 0) {
    d.following_error_counts = static_cast<std::int32_t>(GetU32(inputs_.data() + fe_[i]));
  } else {
    // Not mapped (0x60F4 is optional): the setpoint sent minus the actual value.
    const auto target = static_cast<std::int32_t>(GetU32(outputs_.data() + target_[i]));
    d.following_error_counts =
        static_cast<std::int32_t>(static_cast<std::int64_t>(target) - d.position_counts);
  }
  return d;
}

void CellImage::SetValve(bool on) {
  for (const Bit& v : valve_) {
    std::uint8_t& b = outputs_[v.byte];
    b = static_cast<std::uint8_t>(on ? (b | v.mask) : (b & ~v.mask));
  }
}

bool CellImage::valve() const {
  return !valve_.empty() && (outputs_[valve_[0].byte] & valve_[0].mask);
}

bool CellImage::Estop() const {
  for (const Bit& e : estop_) {
    if (inputs_[e.byte] & e.mask) return true;
  }
  return false;
}

absl::Status EnterOp(EthercatBus& bus, const BusConfig& config, CellImage& image,
                     const std::function<void(CellImage&)>& fill_outputs) {
  Clock& clock = config.clock != nullptr ? *config.clock : DefaultMonotonicClock();
  std::int64_t next = clock.NowNs();
  std::int64_t cycles = 0;
  auto cycle = [&]() -> absl::Status {
    next += config.cycle_ns;
    clock.SleepUntilNs(next);
    fill_outputs(image);
    absl::StatusOr<CycleResult> r = bus.Exchange(image.outputs(), image.inputs());
    ++cycles;
    // A lost frame while entering OP is tolerated (config phase); the state poll decides.
    if (!r.ok() && !absl::IsDeadlineExceeded(r.status())) return r.status();
    const std::int64_t now = clock.NowNs();
    if (now > next + 10 * static_cast<std::int64_t>(config.cycle_ns)) next = now;
    return absl::OkStatus();
  };
  // A few cycles in SAFE-OP first so the slaves see valid outputs before OP.
  for (int i = 0; i < 10; ++i) INKCELL_RETURN_IF_ERROR(cycle());
  return WaitForState(
      bus, kAllSlaves, AlState::kOp, config.state_timeout,
      [&]() -> absl::Status {
        for (int i = 0; i < 5; ++i) INKCELL_RETURN_IF_ERROR(cycle());
        return absl::OkStatus();
      },
      config.clock);
}

}  // namespace inkcell::ethercat
