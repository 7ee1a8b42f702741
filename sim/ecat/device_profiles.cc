#include "sim/ecat/device_profiles.h"

#include "absl/strings/str_cat.h"
#include "services/motion/ethercat/registers.h"
#include "sim/ecat/drive_slave.h"
#include "sim/ecat/io_slave.h"

namespace inkcell::ecat_sim {

namespace e = ::inkcell::ethercat;

namespace {

constexpr DeviceProfile kAll[] = {DeviceProfile::kCspDrive, DeviceProfile::kCompactDrive,
                                  DeviceProfile::kValveIo, DeviceProfile::kTerminalIo};

DeviceDescription CompactDrive(int position) {
  DeviceDescription d = DriveDescription(position);
  d.esc.product = kDriveProductCode + 1;
  d.esc.name = "inkcell compact CSP drive";
  d.esc.mbx_out_start = 0x1800;
  d.esc.mbx_out_size = 64;
  d.esc.mbx_in_start = 0x1840;
  d.esc.mbx_in_size = 64;
  d.esc.outputs_in_safeop = true;
  d.esc.sdo_reply_echoes_reserved_bits = true;
  d.gear_ratio = 8;  // 0x608F = counts/rev ÷ 8 per motor revolution, 0x6091 = 8:1, no 0x6092
  d.feed_constant = false;
  d.order = "IC-CSP-2";
  d.coe_details = coe_details::kSdo | coe_details::kSdoInfo;  // PDOs neither assignable nor
                                                              // configurable
  d.sync_managers = {
      {0x1800, 64, e::sm::kMailboxOut, true, SiiSmType::kMailboxOut},
      {0x1840, 64, e::sm::kMailboxIn, true, SiiSmType::kMailboxIn},
      {0x1000, 6, e::sm::kOutputs, true, SiiSmType::kOutputs},
      {0x1200, 6, e::sm::kInputs, true, SiiSmType::kInputs},
  };
  d.rx_pdos[0].fixed = true;
  d.tx_pdos[0].fixed = true;
  d.tx_pdos[0].entries.pop_back();  // no following error actual value (0x60F4)
  return d;
}

DeviceDescription Terminal(int position) {
  DeviceDescription d = IoDescription(position);
  d.esc.product = kIoProductCode + 1;
  d.esc.name = "inkcell valve terminal";
  d.esc.outputs_in_safeop = true;
  d.order = "IC-VIO-2";
  d.sync_managers = {
      {0x0F00, 1, 0x44, true, SiiSmType::kOutputs},  // buffered, written by the master, watchdog
      {0x1000, 1, 0x00, true, SiiSmType::kInputs},   // buffered, read by the master
  };
  d.rx_pdos[0].sm = 0;
  d.tx_pdos[0].sm = 1;
  return d;
}

}  // namespace

const char* DeviceProfileName(DeviceProfile p) {
  switch (p) {
    case DeviceProfile::kCspDrive:
      return "csp-drive";
    case DeviceProfile::kCompactDrive:
      return "compact-drive";
    case DeviceProfile::kValveIo:
      return "valve-io";
    case DeviceProfile::kTerminalIo:
      return "terminal-io";
  }
  return "unknown";
}

absl::StatusOr<DeviceProfile> ParseDeviceProfile(absl::string_view name) {
  for (DeviceProfile p : kAll) {
    if (name == DeviceProfileName(p)) return p;
  }
  return absl::InvalidArgumentError(
      absl::StrCat("device profile \"", name.substr(0, 64),
                   "\": unknown (csp-drive, compact-drive, valve-io, terminal-io)"));
}

bool IsDriveProfile(DeviceProfile p) {
  return p == DeviceProfile::kCspDrive || p == DeviceProfile::kCompactDrive;
}

DeviceDescription ProfileDescription(DeviceProfile p, int position) {
  switch (p) {
    case DeviceProfile::kCspDrive:
      return DriveDescription(position);
    case DeviceProfile::kCompactDrive:
      return CompactDrive(position);
    case DeviceProfile::kValveIo:
      return IoDescription(position);
    case DeviceProfile::kTerminalIo:
      return Terminal(position);
  }
  return DriveDescription(position);
}

}  // namespace inkcell::ecat_sim
