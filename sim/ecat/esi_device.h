// A simulated slave described by an ESI file (ETG.2000 XML, read by ethercat/esi.h) instead of
// a built-in profile: identity, name, ports, FMMU use, sync managers, PDOs (the ones the file
// assigns to a sync manager first: a drive's default mapping is its first RxPDO/TxPDO), CoE
// details, mailbox flags and DC operation modes become the DeviceDescription the ESC emulation,
// its SII image and the drive or I/O model are built from. What the file cannot say comes from
// the built-in devices: a drive's clock offset (150 ns × position) and serial (position + 1).
//
//   INKCELL_ASSIGN_OR_RETURN(DeviceDescription d,
//                            LoadEsiDescription({2, "drives.xml", 0x200, 0x10003}, true));
#pragma once

#include "absl/status/statusor.h"
#include "services/motion/ethercat/esi.h"
#include "sim/ecat/device_description.h"
#include "sim/ecat/sim_options.h"

namespace inkcell::ecat_sim {

/// The description of ESI device `d` at 0-based chain `position`. INVALID_ARGUMENT when the
/// simulator cannot be that device: a drive (`drive`) without CoE mailbox or whose outputs /
/// inputs are not on SM2/SM3, an I/O device with a mailbox or more than 8 bits each way.
absl::StatusOr<DeviceDescription> EsiDescription(const ethercat::EsiDevice& d, int position,
                                                 bool drive);

/// Reads `slave.path` and picks its only device (product and revision 0) or the one with that
/// product and revision. Errors name the position and the file.
absl::StatusOr<DeviceDescription> LoadEsiDescription(const SimOptions::EsiSlave& slave, bool drive);

}  // namespace inkcell::ecat_sim
