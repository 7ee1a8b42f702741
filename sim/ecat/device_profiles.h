// The device profiles a simulated slave can have, differing as real devices do: where the sync
// managers sit and how big the mailboxes are, fixed or configurable PDOs, whether LRW writes to
// the outputs count in SAFE-OP, optional CiA 402 objects, a mailbox or none. The default
// profiles (csp-drive, valve-io) are the contract our master is built for; the others exist to
// test a master that reads the SII instead of assuming addresses.
//
//   csp-drive      inkcell CSP drive: mailbox 0x1000/0x1080 × 128, SM2 0x1100 (6 bytes),
//                  SM3 0x1180 (10 bytes), configurable PDOs, 0x60F4 mapped, DC (the default)
//   compact-drive  inkcell compact CSP drive (product 0x00402002): mailbox 0x1800/0x1840 × 64,
//                  SM2 0x1000 (6 bytes), SM3 0x1200 (6 bytes), fixed PDOs without 0x60F4,
//                  outputs counted in SAFE-OP, SDO download responses with the request's
//                  reserved bits echoed (0x63 for 0x23), a gear of 8:1 in 0x6091 and no
//                  feed constant 0x6092, DC
//   valve-io       inkcell valve I/O: no mailbox, no DC, SM2 0x1000 / SM3 0x1080 of 1 byte
//                  (the default I/O slave)
//   terminal-io    inkcell valve terminal (product 0x00001002): no mailbox, no DC, process data
//                  on SM0 0x0F00 (outputs) and SM1 0x1000 (inputs) as simple terminals have it,
//                  outputs counted in SAFE-OP
//
//   INKCELL_ASSIGN_OR_RETURN(DeviceProfile p, ParseDeviceProfile("compact-drive"));
//   DeviceDescription d = ProfileDescription(p, /*position=*/3);
#pragma once

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "sim/ecat/device_description.h"

namespace inkcell::ecat_sim {

enum class DeviceProfile { kCspDrive, kCompactDrive, kValveIo, kTerminalIo };

/// "csp-drive", "compact-drive", "valve-io", "terminal-io".
const char* DeviceProfileName(DeviceProfile p);
/// The profile named `name`; INVALID_ARGUMENT naming it and the known names otherwise.
absl::StatusOr<DeviceProfile> ParseDeviceProfile(absl::string_view name);
/// True for the CiA 402 drive profiles.
bool IsDriveProfile(DeviceProfile p);
/// The ESI content of a slave of profile `p` at 0-based chain `position` (serial = position+1).
DeviceDescription ProfileDescription(DeviceProfile p, int position);

}  // namespace inkcell::ecat_sim
