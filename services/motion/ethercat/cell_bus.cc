#include "services/motion/ethercat/cell_bus.h"

#include <array>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/status_macros.h"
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
// count, then assign the PDO (ETG.1020 order).
absl::Status MapPdo(EthercatBus& bus, int slave, std::uint16_t assign, std::uint16_t pdo,
                    const std::vector<std::uint32_t>& entries) {
  INKCELL_RETURN_IF_ERROR(Write(bus, slave, assign, 0, Le<std::uint8_t>(0)));
  INKCELL_RETURN_IF_ERROR(Write(bus, slave, pdo, 0, Le<std::uint8_t>(0)));
  for (std::size_t i = 0; i < entries.size(); ++i) {
    INKCELL_RETURN_IF_ERROR(
        Write(bus, slave, pdo, static_cast<std::uint8_t>(i + 1), Le<std::uint32_t>(entries[i])));
  }
  INKCELL_RETURN_IF_ERROR(
      Write(bus, slave, pdo, 0, Le<std::uint8_t>(static_cast<std::uint8_t>(entries.size()))));
  INKCELL_RETURN_IF_ERROR(Write(bus, slave, assign, 1, Le<std::uint16_t>(pdo)));
  return Write(bus, slave, assign, 0, Le<std::uint8_t>(1));
}

std::string StateError(const SlaveInfo& s, AlState want, const SlaveState& st) {
  return absl::StrFormat("%s refused %s: AL status code 0x%04x %s (state %s)",
                         SlaveName(s.position, s.station), AlStateName(want), st.al_code,
                         AlCodeText(st.al_code), AlStateName(st.state));
}

}  // namespace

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

absl::StatusOr<BringUpResult> BringUpToSafeOp(EthercatBus& bus, const BusConfig& config) {
  INKCELL_RETURN_IF_ERROR(config.Validate());
  BringUpResult result;
  INKCELL_ASSIGN_OR_RETURN(result.slaves, bus.Scan());
  const int expected = config.drives + config.io_slaves;
  if (static_cast<int>(result.slaves.size()) != expected) {
    return absl::FailedPreconditionError(absl::StrCat("expected ", expected, " slaves (",
                                                      config.drives, " drives + ", config.io_slaves,
                                                      " I/O), found ", result.slaves.size()));
  }
  for (const SlaveInfo& s : result.slaves) {
    const bool drive = s.position < config.drives;
    const SlaveIdentity& want = drive ? kDriveIdentity : kIoIdentity;
    if (s.identity != want) {
      return absl::FailedPreconditionError(
          absl::StrCat(SlaveName(s.position, s.station), ": vendor ", Hex8(s.identity.vendor),
                       " product ", Hex8(s.identity.product), " revision ", s.identity.revision,
                       ", expected the ", drive ? "drive" : "I/O slave", " ", Hex8(want.vendor),
                       "/", Hex8(want.product), "/", want.revision));
    }
    if (drive && !s.has_coe()) {
      return absl::FailedPreconditionError(
          absl::StrCat(SlaveName(s.position, s.station), ": the drive has no CoE mailbox"));
    }
  }
  INKCELL_RETURN_IF_ERROR(
      WaitForState(bus, kAllSlaves, AlState::kPreOp, config.state_timeout, {}, config.clock));

  // CoE configuration of every drive.
  for (int i = 0; i < config.drives; ++i) {
    const DriveSettings d = config.Drive(i);
    const std::string name = SlaveName(i, result.slaves[i].station);
    INKCELL_ASSIGN_OR_RETURN(std::vector<std::uint8_t> type, bus.SdoUpload(i, obj::kDeviceType, 0));
    if (type.size() != 4 || GetU32(type.data()) != kDriveDeviceType) {
      return absl::FailedPreconditionError(absl::StrCat(
          name, ": device type 0x1000 is ",
          type.size() == 4 ? Hex8(GetU32(type.data())) : absl::StrCat(type.size(), " bytes"),
          ", expected ", Hex8(kDriveDeviceType), " (CiA 402 servo drive)"));
    }
    INKCELL_ASSIGN_OR_RETURN(std::vector<std::uint8_t> dev, bus.SdoUpload(i, 0x1008, 0));
    result.device_names.emplace_back(dev.begin(), dev.end());
    const std::vector<std::uint8_t> axis(d.axis_name.begin(), d.axis_name.end());
    INKCELL_RETURN_IF_ERROR(bus.SdoDownload(i, 0x2000, 0, axis, /*segmented=*/true));
    INKCELL_ASSIGN_OR_RETURN(std::vector<std::uint8_t> back, bus.SdoUpload(i, 0x2000, 0));
    result.axis_names.emplace_back(back.begin(), back.end());
    if (back != axis) {
      return absl::FailedPreconditionError(absl::StrCat(name, ": axis name 0x2000 reads back '",
                                                        result.axis_names.back(), "', wrote '",
                                                        d.axis_name, "'"));
    }
    INKCELL_RETURN_IF_ERROR(
        MapPdo(bus, i, obj::kRxPdoAssign, obj::kRxPdoMap, {0x60400010, 0x607A0020}));
    INKCELL_RETURN_IF_ERROR(
        MapPdo(bus, i, obj::kTxPdoAssign, obj::kTxPdoMap, {0x60410010, 0x60640020, 0x60F40020}));
    INKCELL_RETURN_IF_ERROR(
        Write(bus, i, obj::kModesOfOperation, 0, Le<std::int8_t>(obj::kModeCsp)));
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
    INKCELL_RETURN_IF_ERROR(Write(bus, i, obj::kSyncOutput, 1, Le<std::uint16_t>(2)));
    INKCELL_ASSIGN_OR_RETURN(std::vector<std::uint8_t> window,
                             bus.SdoUpload(i, obj::kFollowingErrorWindow, 0));
    if (window.size() != 4 || GetU32(window.data()) != d.following_error_window_counts) {
      return absl::FailedPreconditionError(
          absl::StrCat(name, ": following error window 0x6065 did not keep the value written"));
    }
  }

  // Process image: drives, then the I/O slaves, in chain order.
  std::vector<SlaveProcessData> pd;
  for (int i = 0; i < expected; ++i) {
    const bool drive = i < config.drives;
    pd.push_back(
        {i, drive ? kDriveSm2Start : kIoSm2Start, drive ? kDriveOutputBytes : std::uint16_t{1},
         drive ? kDriveSm3Start : kIoSm3Start, drive ? kDriveInputBytes : std::uint16_t{1}});
  }
  INKCELL_ASSIGN_OR_RETURN(result.layout, bus.ConfigureProcessImage(pd));
  for (int i = 0; i < config.drives; ++i) {
    if (result.slaves[i].dc_supported) {
      INKCELL_RETURN_IF_ERROR(bus.ConfigureSync0(i, config.cycle_ns, 0));
    }
  }
  INKCELL_RETURN_IF_ERROR(
      WaitForState(bus, kAllSlaves, AlState::kSafeOp, config.state_timeout, {}, config.clock));
  return result;
}

CellImage::CellImage(const BusConfig& config, const ProcessImageLayout& layout)
    : drives_(config.drives), outputs_(layout.output_bytes, 0), inputs_(layout.input_bytes, 0) {
  for (const ProcessImageLayout::Slave& s : layout.slaves) {
    if (s.slave < config.drives) {
      drive_out_.push_back(s.output_offset);
      drive_in_.push_back(s.input_offset);
    } else {
      io_out_.push_back(s.output_offset);
      io_in_.push_back(s.input_offset);
    }
  }
}

void CellImage::SetDrive(int i, std::uint16_t controlword, std::int32_t target_counts) {
  std::uint8_t* p = outputs_.data() + drive_out_[i];
  PutU16(p, controlword);
  PutU32(p + 2, static_cast<std::uint32_t>(target_counts));
}

DriveInputs CellImage::Drive(int i) const {
  const std::uint8_t* p = inputs_.data() + drive_in_[i];
  return {GetU16(p), static_cast<std::int32_t>(GetU32(p + 2)),
          static_cast<std::int32_t>(GetU32(p + 6))};
}

void CellImage::SetValve(bool on) {
  if (io_out_.empty()) return;
  std::uint8_t& b = outputs_[io_out_[0]];
  b = static_cast<std::uint8_t>(on ? (b | 0x01) : (b & ~0x01));
}

bool CellImage::valve() const { return !io_out_.empty() && (outputs_[io_out_[0]] & 0x01); }

bool CellImage::Estop() const {
  for (std::size_t off : io_in_) {
    if (inputs_[off] & 0x01) return true;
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
