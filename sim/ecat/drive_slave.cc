#include "sim/ecat/drive_slave.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include "absl/strings/str_cat.h"
#include "services/motion/ethercat/frame.h"
#include "services/motion/ethercat/mailbox.h"
#include "sim/ecat/sdo_info.h"

namespace inkcell::ecat_sim {

namespace e = ::inkcell::ethercat;
namespace obj = ::inkcell::ethercat::obj;

namespace {

constexpr std::uint16_t kAxisName = 0x2000;
constexpr std::uint16_t kQuickStopDecel = 0x6085;
constexpr std::uint16_t kSupportedModes = 0x6502;
constexpr std::uint16_t kEncoderResolution = 0x608F;
constexpr std::uint16_t kGearRatio = 0x6091;
constexpr std::uint16_t kFeedConstant = 0x6092;
constexpr std::uint16_t kIdentity = 0x1018;
constexpr std::uint16_t kDeviceName = 0x1008;
constexpr std::uint16_t kSoftwareVersion = 0x100A;
constexpr int kMaxPdoEntries = 8;
constexpr std::uint16_t kMailboxErrorUnsupportedProtocol = 0x0002;
// 0x1C32:01 synchronization types (ETG.1020) and :04 the supported ones (bit 0 free run, bit 1
// SM-synchronous, bits 2-4 DC: 001 = SYNC0).
constexpr std::int64_t kSyncFreeRun = 0;
constexpr std::int64_t kSyncSm = 1;
constexpr std::int64_t kSyncDc0 = 2;
constexpr std::int64_t kSyncTypesSupported = 0x0007;

std::uint32_t U32Of(std::span<const std::uint8_t> v) {
  std::uint32_t u = 0;
  for (std::size_t i = v.size(); i-- > 0;) u = (u << 8) | v[i];
  return u;
}

}  // namespace

DeviceDescription DriveDescription(int position) {
  DeviceDescription d;
  EscIdentity& id = d.esc;
  id.vendor = kVendorId;
  id.product = kDriveProductCode;
  id.revision = 1;
  id.serial = static_cast<std::uint32_t>(position + 1);
  id.name = kDriveDeviceName;
  id.mailbox = true;
  id.dc = true;
  id.dc_port_delay_ns = 150 * position;
  d.group = "inkcell drives";
  d.order = "IC-CSP-1";
  d.coe_details =
      coe_details::kSdo | coe_details::kSdoInfo | coe_details::kPdoAssign | coe_details::kPdoConfig;
  d.flags = general_flags::kMailboxDataLinkLayer;
  d.fmmus = {SiiFmmuUse::kOutputs, SiiFmmuUse::kInputs, SiiFmmuUse::kSmStatus};
  d.sync_managers = {
      {id.mbx_out_start, id.mbx_out_size, e::sm::kMailboxOut, true, SiiSmType::kMailboxOut},
      {id.mbx_in_start, id.mbx_in_size, e::sm::kMailboxIn, true, SiiSmType::kMailboxIn},
      {kDriveOutputAddress, 6, e::sm::kOutputs, true, SiiSmType::kOutputs},
      {kDriveInputAddress, 10, e::sm::kInputs, true, SiiSmType::kInputs},
  };
  constexpr std::uint8_t kInt32 = 4;
  constexpr std::uint8_t kUint16 = 6;
  d.rx_pdos = {{obj::kRxPdoMap,
                "Outputs",
                2,
                false,
                true,
                {{obj::kControlword, 0, "Controlword", kUint16, 16},
                 {obj::kTargetPosition, 0, "Target position", kInt32, 32}}}};
  d.tx_pdos = {{obj::kTxPdoMap,
                "Inputs",
                3,
                false,
                true,
                {{obj::kStatusword, 0, "Statusword", kUint16, 16},
                 {obj::kPositionActual, 0, "Position actual value", kInt32, 32},
                 {obj::kFollowingErrorActual, 0, "Following error actual value", kInt32, 32}}}};
  d.dc_modes = {{"DC SYNC0", 0, 0, 0, 1, 0, 0x0300}, {"Free run", 0, 0, 0, 0, 0, 0x0000}};
  return d;
}

DriveSlave::DriveSlave(int position, const SimOptions& options)
    : DriveSlave(position, options, DriveDescription(position)) {}

DriveSlave::DriveSlave(int position, const SimOptions& options,
                       const DeviceDescription& description)
    : EmulatedEsc(description),
      position_(position),
      default_cycle_ns_(options.default_cycle_ns),
      sdo_(od_),
      model_([&] {
        Cia402DriveParams p;
        const double q0 = options.initial_position_rad.empty()
                              ? 0.0
                              : options.initial_position_rad[static_cast<std::size_t>(position)];
        p.initial_position_counts = std::round(q0 * options.CountsPerRad());
        p.time_constant_s = options.time_constant_s;
        p.noise_counts = options.noise_counts;
        p.seed = options.seed;
        p.stream = static_cast<std::uint64_t>(position) + 1;
        return p;
      }()) {
  BuildDictionary(options, description);
  model_.Step(0, 0, 0.0);  // power-on: Not ready to switch on → Switch on disabled
  SyncObjects();
}

void DriveSlave::BuildDictionary(const SimOptions& o, const DeviceDescription& d) {
  using T = OdType;
  using A = OdAccess;
  const double cpr_rad = o.CountsPerRad();
  od_.AddInt(obj::kDeviceType, 0, T::kU32, A::kReadOnly, kDeviceTypeCsp);
  od_.AddString(kDeviceName, 0, A::kReadOnly, d.esc.name, 0);
  od_.AddString(kSoftwareVersion, 0, A::kReadOnly, "inkcell-ecat-sim 1", 0);
  od_.AddInt(kIdentity, 0, T::kU8, A::kReadOnly, 4);
  od_.AddInt(kIdentity, 1, T::kU32, A::kReadOnly, d.esc.vendor);
  od_.AddInt(kIdentity, 2, T::kU32, A::kReadOnly, d.esc.product);
  od_.AddInt(kIdentity, 3, T::kU32, A::kReadOnly, d.esc.revision);
  od_.AddInt(kIdentity, 4, T::kU32, A::kReadOnly, position_ + 1);
  od_.AddString(kAxisName, 0, A::kReadWrite, absl::StrCat("q", position_ + 1), 32);

  // Sync manager communication types and PDO assignment / mapping.
  od_.AddInt(obj::kSmComType, 0, T::kU8, A::kReadOnly, 4);
  for (int i = 1; i <= 4; ++i) od_.AddInt(obj::kSmComType, i, T::kU8, A::kReadOnly, i);
  // The default mapping is the description's first RxPDO/TxPDO; fixed PDOs are read-only, so
  // are their assignments.
  struct Pdo {
    std::uint16_t assign, map;
    OdPdo dir;
    std::vector<std::uint32_t> entries;
    bool fixed;
  };
  const auto entries = [](const std::vector<SiiPdo>& pdos) {
    std::vector<std::uint32_t> v;
    if (pdos.empty()) return v;
    for (const SiiPdoEntry& en : pdos[0].entries) {
      v.push_back((static_cast<std::uint32_t>(en.index) << 16) |
                  (static_cast<std::uint32_t>(en.sub) << 8) | en.bits);
    }
    return v;
  };
  const Pdo pdos[] = {
      {obj::kRxPdoAssign, obj::kRxPdoMap, OdPdo::kRx, entries(d.rx_pdos),
       !d.rx_pdos.empty() && d.rx_pdos[0].fixed},
      {obj::kTxPdoAssign, obj::kTxPdoMap, OdPdo::kTx, entries(d.tx_pdos),
       !d.tx_pdos.empty() && d.tx_pdos[0].fixed},
  };
  const A pdo_access = pdos[0].fixed && pdos[1].fixed ? A::kReadOnly : A::kReadWritePreOp;
  for (const Pdo& p : pdos) {
    const std::uint16_t map = p.map;
    const OdPdo dir = p.dir;
    // An entry must name an object of the right direction with its exact size (or be 0).
    auto entry_ok = [this, dir](std::uint32_t v) -> std::uint32_t {
      if (v == 0) return 0;
      const OdEntry* en =
          od_.Find(static_cast<std::uint16_t>(v >> 16), static_cast<std::uint8_t>((v >> 8) & 0xff));
      if (en == nullptr || en->pdo != dir || OdTypeSize(en->type) * 8 != (v & 0xff)) {
        return kAbortNotMappable;
      }
      return 0;
    };
    OdEntry count;
    count.index = map;
    count.sub = 0;
    count.type = T::kU8;
    count.access = p.fixed ? A::kReadOnly : A::kReadWritePreOp;
    count.check = [this, map, entry_ok](std::span<const std::uint8_t> v) -> std::uint32_t {
      if (v[0] > kMaxPdoEntries) return e::sdo::kAbortValueRange;
      for (int i = 1; i <= v[0]; ++i) {
        const auto u = static_cast<std::uint32_t>(od_.GetInt(map, static_cast<std::uint8_t>(i)));
        if (u == 0) return kAbortNotMappable;
        if (const std::uint32_t c = entry_ok(u); c != 0) return c;
      }
      return 0;
    };
    od_.Add(std::move(count));
    od_.SetInt(map, 0, static_cast<std::int64_t>(p.entries.size()));
    for (int i = 1; i <= kMaxPdoEntries; ++i) {
      OdEntry en;
      en.index = map;
      en.sub = static_cast<std::uint8_t>(i);
      en.type = T::kU32;
      en.access = p.fixed ? A::kReadOnly : A::kReadWritePreOp;
      en.check = [entry_ok](std::span<const std::uint8_t> v) { return entry_ok(U32Of(v)); };
      od_.Add(std::move(en));
      const std::size_t k = static_cast<std::size_t>(i - 1);
      od_.SetInt(map, static_cast<std::uint8_t>(i), k < p.entries.size() ? p.entries[k] : 0);
    }
    OdEntry acount;
    acount.index = p.assign;
    acount.sub = 0;
    acount.type = T::kU8;
    acount.access = pdo_access;
    acount.check = [](std::span<const std::uint8_t> v) -> std::uint32_t {
      return v[0] <= 1 ? 0 : e::sdo::kAbortValueRange;
    };
    od_.Add(std::move(acount));
    od_.SetInt(p.assign, 0, 1);
    OdEntry a1;
    a1.index = p.assign;
    a1.sub = 1;
    a1.type = T::kU16;
    a1.access = pdo_access;
    a1.check = [map](std::span<const std::uint8_t> v) -> std::uint32_t {
      return e::GetU16(v.data()) == map ? 0 : e::sdo::kAbortValueRange;
    };
    od_.Add(std::move(a1));
    od_.SetInt(p.assign, 1, map);
  }
  od_.AddInt(obj::kSyncOutput, 0, T::kU8, A::kReadOnly, 4);
  OdEntry sync_mode;
  sync_mode.index = obj::kSyncOutput;
  sync_mode.sub = 1;
  sync_mode.type = T::kU16;
  sync_mode.access = A::kReadWrite;
  sync_mode.check = [](std::span<const std::uint8_t> v) -> std::uint32_t {
    return e::GetU16(v.data()) <= 3 ? 0 : e::sdo::kAbortValueRange;
  };
  od_.Add(std::move(sync_mode));
  od_.SetInt(obj::kSyncOutput, 1, kSyncDc0);
  od_.AddInt(obj::kSyncOutput, 2, T::kU32, A::kReadWrite, o.default_cycle_ns);
  od_.AddInt(obj::kSyncOutput, 3, T::kU32, A::kReadOnly, 0);
  od_.AddInt(obj::kSyncOutput, 4, T::kU16, A::kReadOnly, kSyncTypesSupported);

  // CiA 402.
  od_.AddInt(obj::kErrorCode, 0, T::kU16, A::kReadOnly, 0, OdPdo::kTx);
  od_.AddInt(obj::kControlword, 0, T::kU16, A::kReadWrite, 0, OdPdo::kRx);
  od_.AddInt(obj::kStatusword, 0, T::kU16, A::kReadOnly, 0, OdPdo::kTx);
  OdEntry qs;
  qs.index = obj::kQuickStopOption;
  qs.type = T::kI16;
  qs.access = A::kReadWrite;
  qs.check = [](std::span<const std::uint8_t> v) -> std::uint32_t {
    const auto x = static_cast<std::int16_t>(e::GetU16(v.data()));
    return (x >= 0 && x <= 8) ? 0 : e::sdo::kAbortValueRange;
  };
  od_.Add(std::move(qs));
  od_.SetInt(obj::kQuickStopOption, 0, 2);
  OdEntry mode;
  mode.index = obj::kModesOfOperation;
  mode.type = T::kI8;
  mode.access = A::kReadWrite;
  mode.pdo = OdPdo::kRx;
  mode.check = [](std::span<const std::uint8_t> v) -> std::uint32_t {
    return static_cast<std::int8_t>(v[0]) == obj::kModeCsp ? 0 : e::sdo::kAbortValueRange;
  };
  od_.Add(std::move(mode));  // 0 until the master selects CSP
  od_.AddInt(obj::kModesDisplay, 0, T::kI8, A::kReadOnly, 0, OdPdo::kTx);
  od_.AddInt(obj::kPositionActual, 0, T::kI32, A::kReadOnly, 0, OdPdo::kTx);
  od_.AddInt(obj::kFollowingErrorWindow, 0, T::kU32, A::kReadWrite,
             o.following_error_window_counts);
  od_.AddInt(obj::kFollowingErrorTimeout, 0, T::kU16, A::kReadWrite, o.following_error_timeout_ms);
  od_.AddInt(obj::kTargetPosition, 0, T::kI32, A::kReadWrite, 0, OdPdo::kRx);
  od_.SetInt(obj::kTargetPosition, 0, std::llround(model_.true_position()));
  od_.AddInt(obj::kSoftwareLimits, 0, T::kU8, A::kReadOnly, 2);
  od_.AddInt(obj::kSoftwareLimits, 1, T::kI32, A::kReadWrite, INT32_MIN);
  od_.AddInt(obj::kSoftwareLimits, 2, T::kI32, A::kReadWrite, INT32_MAX);
  od_.AddInt(obj::kMaxProfileVelocity, 0, T::kU32, A::kReadWrite,
             std::llround(o.velocity_limit_rad_s * cpr_rad));
  od_.AddInt(kQuickStopDecel, 0, T::kU32, A::kReadWrite,
             std::llround(o.quick_stop_decel_rad_s2 * cpr_rad));
  od_.AddInt(obj::kInterpolationPeriod, 0, T::kU8, A::kReadOnly, 2);
  od_.AddInt(obj::kInterpolationPeriod, 1, T::kU8, A::kReadWrite, 1);
  od_.AddInt(obj::kInterpolationPeriod, 2, T::kI8, A::kReadWrite, -3);
  // Optional: only a drive whose default inputs carry it has 0x60F4.
  const std::vector<std::uint32_t> tx = pdos[1].entries;
  if (std::any_of(tx.begin(), tx.end(),
                  [](std::uint32_t v) { return (v >> 16) == obj::kFollowingErrorActual; })) {
    od_.AddInt(obj::kFollowingErrorActual, 0, T::kI32, A::kReadOnly, 0, OdPdo::kTx);
  }
  od_.AddInt(kSupportedModes, 0, T::kU32, A::kReadOnly, 0x80);  // bit 7: CSP
  if (d.gear_ratio > 0) {  // scaling: position encoder resolution, gear ratio, feed constant
    od_.AddInt(kEncoderResolution, 0, T::kU8, A::kReadOnly, 2);
    od_.AddInt(kEncoderResolution, 1, T::kU32, A::kReadOnly, o.counts_per_rev / d.gear_ratio);
    od_.AddInt(kEncoderResolution, 2, T::kU32, A::kReadOnly, 1);
    od_.AddInt(kGearRatio, 0, T::kU8, A::kReadOnly, 2);
    od_.AddInt(kGearRatio, 1, T::kU32, A::kReadOnly, d.gear_ratio);
    od_.AddInt(kGearRatio, 2, T::kU32, A::kReadOnly, 1);
    if (d.feed_constant) {
      od_.AddInt(kFeedConstant, 0, T::kU8, A::kReadOnly, 2);
      od_.AddInt(kFeedConstant, 1, T::kU32, A::kReadOnly, o.counts_per_rev);
      od_.AddInt(kFeedConstant, 2, T::kU32, A::kReadOnly, 1);
    }
  }
  for (const SiiDcMode& m : d.dc_modes) {
    if (m.assign_activate & 0x0200) {
      sync_activation_ = static_cast<std::uint8_t>((m.assign_activate >> 8) & 0x07);
      break;
    }
  }
  DescribeObjects();
}

void DriveSlave::DescribeObjects() {
  using C = OdObjectCode;
  struct Object {
    std::uint16_t index;
    const char* name;
    C code;
    std::uint16_t data_type;
  };
  static constexpr Object kObjects[] = {
      {obj::kDeviceType, "Device type", C::kVar, 0},
      {kDeviceName, "Device name", C::kVar, 0},
      {kSoftwareVersion, "Software version", C::kVar, 0},
      {kIdentity, "Identity", C::kRecord, 0x0023},
      {obj::kRxPdoMap, "RxPDO 1 mapping", C::kRecord, 0x0021},
      {obj::kTxPdoMap, "TxPDO 1 mapping", C::kRecord, 0x0021},
      {obj::kSmComType, "Sync manager communication type", C::kArray, 0},
      {obj::kRxPdoAssign, "RxPDO assign", C::kArray, 0},
      {obj::kTxPdoAssign, "TxPDO assign", C::kArray, 0},
      {obj::kSyncOutput, "SM output parameter", C::kRecord, 0},
      {kAxisName, "Axis name", C::kVar, 0},
      {obj::kErrorCode, "Error code", C::kVar, 0},
      {obj::kControlword, "Controlword", C::kVar, 0},
      {obj::kStatusword, "Statusword", C::kVar, 0},
      {obj::kQuickStopOption, "Quick stop option code", C::kVar, 0},
      {obj::kModesOfOperation, "Modes of operation", C::kVar, 0},
      {obj::kModesDisplay, "Modes of operation display", C::kVar, 0},
      {obj::kPositionActual, "Position actual value", C::kVar, 0},
      {obj::kFollowingErrorWindow, "Following error window", C::kVar, 0},
      {obj::kFollowingErrorTimeout, "Following error time out", C::kVar, 0},
      {obj::kTargetPosition, "Target position", C::kVar, 0},
      {obj::kSoftwareLimits, "Software position limit", C::kArray, 0},
      {obj::kMaxProfileVelocity, "Max profile velocity", C::kVar, 0},
      {kQuickStopDecel, "Quick stop deceleration", C::kVar, 0},
      {obj::kInterpolationPeriod, "Interpolation time period", C::kRecord, 0},
      {obj::kFollowingErrorActual, "Following error actual value", C::kVar, 0},
      {kSupportedModes, "Supported drive modes", C::kVar, 0},
      {kEncoderResolution, "Position encoder resolution", C::kArray, 0},
      {kGearRatio, "Gear ratio", C::kArray, 0},
      {kFeedConstant, "Feed constant", C::kArray, 0},
  };
  for (const Object& o : kObjects) od_.Describe(o.index, o.name, o.code, o.data_type);
  struct Entry {
    std::uint16_t index;
    std::uint8_t sub;
    const char* name;
  };
  static constexpr Entry kEntries[] = {
      {kIdentity, 1, "Vendor ID"},
      {kIdentity, 2, "Product code"},
      {kIdentity, 3, "Revision number"},
      {kIdentity, 4, "Serial number"},
      {obj::kSyncOutput, 1, "Synchronization type"},
      {obj::kSyncOutput, 2, "Cycle time"},
      {obj::kSyncOutput, 3, "Shift time"},
      {obj::kSyncOutput, 4, "Synchronization types supported"},
      {obj::kSoftwareLimits, 1, "Min position limit"},
      {obj::kSoftwareLimits, 2, "Max position limit"},
      {obj::kInterpolationPeriod, 1, "Interpolation time period value"},
      {obj::kInterpolationPeriod, 2, "Interpolation time index"},
  };
  for (const Entry& en : kEntries) {
    if (OdEntry* p = od_.Find(en.index, en.sub)) p->name = en.name;
  }
}

bool DriveSlave::Mapping(std::uint16_t assign, std::vector<Mapped>* out, std::size_t& bytes) {
  bytes = 0;
  if (out) out->clear();
  const std::int64_t n_pdo = od_.GetInt(assign, 0);
  for (int k = 1; k <= n_pdo; ++k) {
    const auto map = static_cast<std::uint16_t>(od_.GetInt(assign, static_cast<std::uint8_t>(k)));
    if (!od_.Find(map, 0)) return false;
    const std::int64_t n = od_.GetInt(map, 0);
    for (int i = 1; i <= n; ++i) {
      const auto v = static_cast<std::uint32_t>(od_.GetInt(map, static_cast<std::uint8_t>(i)));
      OdEntry* en =
          od_.Find(static_cast<std::uint16_t>(v >> 16), static_cast<std::uint8_t>((v >> 8) & 0xff));
      if (en == nullptr) return false;
      const std::size_t b = (v & 0xff) / 8;
      if (out) out->push_back({en, bytes, b});
      bytes += b;
    }
  }
  return true;
}

std::size_t DriveSlave::RxBytes() const {
  std::size_t b = 0;
  const_cast<DriveSlave*>(this)->Mapping(obj::kRxPdoAssign, nullptr, b);
  return b;
}
std::size_t DriveSlave::TxBytes() const {
  std::size_t b = 0;
  const_cast<DriveSlave*>(this)->Mapping(obj::kTxPdoAssign, nullptr, b);
  return b;
}

std::int64_t DriveSlave::CycleNs() const {
  std::uint8_t b[4];
  std::copy_n(Memory(e::reg::kDcSync0Cycle), 4, b);
  const std::uint32_t c = e::GetU32(b);
  if (c != 0 && od_.GetInt(obj::kSyncOutput, 1) >= kSyncDc0) return c;
  const std::int64_t local = od_.GetInt(obj::kSyncOutput, 2);  // free run: the local cycle
  return local > 0 ? local : default_cycle_ns_;
}

std::uint16_t DriveSlave::CheckTransition(e::AlState from, e::AlState to) {
  if (from == e::AlState::kPreOp && to == e::AlState::kSafeOp) {
    const auto check = [&](std::uint16_t assign, int sm_index, bool out_dir,
                           std::vector<Mapped>& map) -> bool {
      std::size_t bytes = 0;
      if (!Mapping(assign, &map, bytes)) return false;
      const SmConfig sm = Sm(sm_index);
      const SmConfig m0 = Sm(0);
      const SmConfig m1 = Sm(1);
      if (bytes == 0) return !sm.enabled || sm.length == 0;
      if (!sm.enabled || sm.length != bytes || sm.written_by_master() != out_dir || sm.mailbox() ||
          sm.start < 0x1000) {
        return false;
      }
      const auto overlaps = [](const SmConfig& a, const SmConfig& b) {
        return a.start < b.start + b.length && b.start < a.start + a.length;
      };
      return !overlaps(sm, m0) && !overlaps(sm, m1);
    };
    if (!check(obj::kRxPdoAssign, 2, true, rx_map_)) return e::al_code::kInvalidOutputConfig;
    if (!check(obj::kTxPdoAssign, 3, false, tx_map_)) return e::al_code::kInvalidInputConfig;
  }
  if (from == e::AlState::kSafeOp && to == e::AlState::kOp) {
    // Free run and SM-synchronous need no DC; DC SYNC0 (and SYNC1) need the sync unit on.
    const std::int64_t mode = od_.GetInt(obj::kSyncOutput, 1);
    std::uint8_t cyc[4];
    std::copy_n(Memory(e::reg::kDcSync0Cycle), 4, cyc);
    // Cyclic + SYNC0 (+ SYNC1): what the device's SYNC0 operation mode assigns.
    const std::uint8_t need =
        static_cast<std::uint8_t>(mode == kSyncDc0 ? sync_activation_ : sync_activation_ | 0x07);
    if (mode != kSyncFreeRun && mode != kSyncSm &&
        ((*Memory(e::reg::kDcActivation) & need) != need || e::GetU32(cyc) == 0)) {
      return e::al_code::kInvalidDcSync;
    }
  }
  return 0;
}

void DriveSlave::OnStateChanged(e::AlState from, e::AlState to) {
  if (from == e::AlState::kOp) model_.CommunicationLost();
  if (to == e::AlState::kInit || to == e::AlState::kPreOp) {
    // No more process data cycles: the drive finishes its fault reaction on its own clock
    // (decelerates to standstill) and reports Fault, as a real one does after its reaction time.
    const double dt_s = static_cast<double>(CycleNs()) * 1e-9;
    for (int i = 0; i < 1000000 && model_.state() == Cia402State::kFaultReactionActive; ++i) {
      model_.Step(0, static_cast<std::int32_t>(od_.GetInt(obj::kTargetPosition, 0)), dt_s);
    }
    SyncObjects();
  }
  if (to == e::AlState::kSafeOp && from == e::AlState::kPreOp) PackInputs();
  if (to == e::AlState::kInit) {
    sdo_.Reset();
    last_counter_ = 0;
    last_request_.clear();
    last_reply_.clear();
  }
}

void DriveSlave::SyncObjects() {
  od_.SetInt(obj::kStatusword, 0, model_.statusword());
  od_.SetInt(obj::kPositionActual, 0, model_.position_actual());
  od_.SetInt(obj::kFollowingErrorActual, 0, model_.following_error());
  od_.SetInt(obj::kErrorCode, 0, model_.error_code());
  od_.SetInt(obj::kModesDisplay, 0, model_.mode_display());
}

void DriveSlave::PackInputs() {
  const SmConfig sm3 = Sm(3);
  if (!sm3.enabled) return;
  std::uint8_t* p = Memory(sm3.start);
  for (const Mapped& m : tx_map_) {
    if (m.offset + m.bytes > sm3.length) break;
    std::copy_n(m.entry->value.data(), std::min(m.bytes, m.entry->value.size()), p + m.offset);
  }
}

void DriveSlave::Cycle() {
  const e::AlState st = al_state();
  if (st != e::AlState::kSafeOp && st != e::AlState::kOp) return;
  if (st == e::AlState::kOp && outputs_valid()) {
    const SmConfig sm2 = Sm(2);
    const std::uint8_t* p = Memory(sm2.start);
    for (const Mapped& m : rx_map_) {
      if (m.offset + m.bytes > sm2.length) break;
      std::copy_n(p + m.offset, std::min(m.bytes, m.entry->value.size()), m.entry->value.data());
    }
  }
  const std::uint16_t cw = st == e::AlState::kOp && outputs_valid()
                               ? static_cast<std::uint16_t>(od_.GetInt(obj::kControlword, 0))
                               : 0;  // no valid outputs: as "disable voltage"
  Cia402Settings& s = model_.settings();
  s.mode = static_cast<std::int8_t>(od_.GetInt(obj::kModesOfOperation, 0));
  s.following_error_window = static_cast<std::uint32_t>(od_.GetInt(obj::kFollowingErrorWindow, 0));
  s.following_error_timeout_ms =
      static_cast<std::uint16_t>(od_.GetInt(obj::kFollowingErrorTimeout, 0));
  s.quick_stop_option = static_cast<std::int16_t>(od_.GetInt(obj::kQuickStopOption, 0));
  s.limit_min = static_cast<std::int32_t>(od_.GetInt(obj::kSoftwareLimits, 1));
  s.limit_max = static_cast<std::int32_t>(od_.GetInt(obj::kSoftwareLimits, 2));
  s.velocity_limit = static_cast<double>(od_.GetInt(obj::kMaxProfileVelocity, 0));
  s.quick_stop_decel = static_cast<double>(od_.GetInt(kQuickStopDecel, 0));
  model_.Step(cw, static_cast<std::int32_t>(od_.GetInt(obj::kTargetPosition, 0)),
              static_cast<double>(CycleNs()) * 1e-9);
  SyncObjects();
  if (model_.state() == Cia402State::kOperationEnabled) {
    max_fe_ = std::max(max_fe_, std::abs(model_.following_error()));
  }
  PackInputs();
}

void DriveSlave::AnswerSdoInfo(std::span<const std::uint8_t> request) {
  const std::size_t room = identity().mbx_in_size - e::mbx::kHeaderBytes - e::coe::kHeaderBytes;
  for (std::vector<std::uint8_t>& fragment : SdoInfoReply(od_, request, room)) {
    e::CoeMailbox resp;
    resp.address = station_address();
    reply_counter_ = static_cast<std::uint8_t>(reply_counter_ % 7 + 1);
    resp.counter = reply_counter_;
    resp.service = sdo_info::kCoeService;
    resp.sdo = std::move(fragment);
    if (!e::EncodeCoeMailbox(resp, identity().mbx_in_size, scratch_).ok()) return;
    PostMailbox(scratch_);
  }
}

void DriveSlave::PostMailboxError(std::uint16_t detail) {
  std::vector<std::uint8_t> m(identity().mbx_in_size, 0);
  e::PutU16(m.data(), 4);
  e::PutU16(m.data() + 2, station_address());
  m[5] = e::mbx::kTypeError;
  e::PutU16(m.data() + 6, 0x0001);
  e::PutU16(m.data() + 8, detail);
  PostMailbox(m);
}

void DriveSlave::OnMailbox(std::span<const std::uint8_t> message) {
  absl::StatusOr<e::CoeMailbox> req = e::DecodeCoeMailbox(message);
  if (req.ok() && req->service == sdo_info::kCoeService) {
    AnswerSdoInfo(req->sdo);
    return;
  }
  if (!req.ok() || req->service != e::coe::kSdoRequest) {
    PostMailboxError(kMailboxErrorUnsupportedProtocol);
    return;
  }
  // A retry repeats the counter and the message: answer again, do not execute twice. A master
  // that reuses a counter for a different request is served normally.
  const std::size_t len =
      std::min<std::size_t>(message.size(), e::mbx::kHeaderBytes + e::GetU16(message.data()));
  const std::span<const std::uint8_t> request = message.first(len);
  if (req->counter != 0 && req->counter == last_counter_ && !last_reply_.empty() &&
      std::equal(request.begin(), request.end(), last_request_.begin(), last_request_.end())) {
    PostMailbox(last_reply_);
    return;
  }
  last_counter_ = req->counter;
  last_request_.assign(request.begin(), request.end());
  std::vector<std::uint8_t> sdo = sdo_.Handle(req->sdo, al_state());
  if (sdo.empty()) return;  // client abort
  if (identity().sdo_reply_echoes_reserved_bits && !req->sdo.empty() &&
      e::sdo::Ccs(req->sdo[0]) == e::sdo::kCcsDownloadInit && sdo[0] == e::sdo::kDownloadResponse) {
    sdo[0] = static_cast<std::uint8_t>(sdo[0] | (req->sdo[0] & 0x1F));
  }
  e::CoeMailbox resp;
  resp.address = station_address();
  reply_counter_ = static_cast<std::uint8_t>(reply_counter_ % 7 + 1);
  resp.counter = reply_counter_;
  resp.service = e::coe::kSdoResponse;
  resp.sdo = std::move(sdo);
  if (!e::EncodeCoeMailbox(resp, identity().mbx_in_size, scratch_).ok()) {
    PostMailboxError(kMailboxErrorUnsupportedProtocol);
    return;
  }
  last_reply_ = scratch_;
  PostMailbox(scratch_);
}

}  // namespace inkcell::ecat_sim
