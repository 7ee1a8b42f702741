// ESI (EtherCAT Slave Information, ETG.2000 XML) files read for what the master and the
// simulator need of a device: its identity (Vendor/Id, Device/Type ProductCode and RevisionNo),
// names, the physical ports, the FMMU usage, the sync managers (StartAddress, DefaultSize,
// ControlByte, Enable and their use), the RxPDOs/TxPDOs with their entries (Index, SubIndex,
// BitLen, DataType; the PDO's Fixed, Mandatory and Sm attributes), the mailbox protocols and CoE
// details, and the DC operation modes (Dc/OpMode: AssignActivate, CycleTimeSync0 and its Factor,
// ShiftTimeSync0, CycleTimeSync1, ShiftTimeSync1). Everything else a vendor puts in (Profile,
// ChannelInfo, Dictionary, Eeprom, Image16x14, Info, ...) is skipped. Elements match by local
// name (a namespace prefix is ignored); numbers are decimal or ETG hex "#x1A00"; one file may
// describe several devices (ETG.2000 Descriptions/Devices/Device).
//
// Strict: a missing required element or attribute, a number that does not parse or does not fit
// its field, an unknown sync manager use or a PDO whose Sm names no sync manager is
// INVALID_ARGUMENT naming the path of the field ("Device[2] (IC-CSP-1) RxPdo[0] Entry[1]
// BitLen: 'x' is not a number"); malformed XML names the XML error and its line.
//
//   INKCELL_ASSIGN_OR_RETURN(EsiFile esi, LoadEsiFile("drives.xml"));
//   INKCELL_ASSIGN_OR_RETURN(const EsiDevice* d, esi.Find(0x00402001, 3));
//   d->sync_managers[2].start;                 // 0x1100
//   d->EntriesOf(/*rx=*/true);                 // default-assigned RxPDO entries
//
// Units as in sii.h: SM lengths bytes, PDO entry sizes bits, DC times ns.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "services/motion/ethercat/sii.h"

namespace inkcell::ethercat {

/// One Device element.
struct EsiDevice {
  std::uint32_t vendor = 0;  ///< the file's Vendor/Id
  std::uint32_t product = 0;
  std::uint32_t revision = 0;
  std::string type;   ///< the Type element's text (order number)
  std::string name;   ///< the first Name
  std::string group;  ///< GroupType
  /// Physical ports, 4 bits each from port 0, from the Physics attribute ("YY": MII, MII → 0x11;
  /// K = EBUS 3, Y = MII 1, H = MII fast hot connect 2; ' ' or absent: unused 0).
  std::uint16_t physical_ports = 0;
  std::vector<SiiFmmuUse> fmmus;
  std::vector<SiiSyncManager> sync_managers;  ///< index = position in the file
  std::vector<SiiPdo> rx_pdos, tx_pdos;       ///< SiiPdo::sm = 0xFF when not assigned
  std::vector<SiiDcMode> dc_modes;
  std::uint16_t mailbox_protocols = 0;  ///< as SII word 0x1C (AoE 1, EoE 2, CoE 4, FoE 8, ...)
  std::uint8_t coe_details = 0;         ///< coe_details:: bits from the CoE element
  std::uint8_t flags = 0;               ///< general_flags::kMailboxDataLinkLayer from Mailbox

  /// Entries (index << 16 | subindex << 8 | bits) of the PDOs of one direction the file assigns
  /// to a sync manager (its Sm attribute), in file order.
  std::vector<std::uint32_t> EntriesOf(bool rx) const;
  /// The operation mode that activates SYNC0 (AssignActivate bit 9 of 0x0981 << 8), or nullptr.
  const SiiDcMode* Sync0Mode() const;
};

struct EsiFile {
  std::uint32_t vendor = 0;
  std::string vendor_name;
  std::vector<EsiDevice> devices;
  /// The device with `product` whose revision equals `revision` (any revision when
  /// `revision_mask` is 0). NOT_FOUND listing the products and revisions the file has.
  absl::StatusOr<const EsiDevice*> Find(std::uint32_t product, std::uint32_t revision,
                                        std::uint32_t revision_mask = 0xFFFFFFFF) const;
};

/// The largest ESI file read (vendors' files with dictionaries and images reach a few MiB).
inline constexpr std::size_t kMaxEsiBytes = std::size_t{32} << 20;

/// Parses ESI XML text. INVALID_ARGUMENT as in the file comment; a file without a Device is one.
absl::StatusOr<EsiFile> ParseEsi(absl::string_view xml);
/// Reads and parses an ESI file (a regular file of at most kMaxEsiBytes). NOT_FOUND /
/// PERMISSION_DENIED / INVALID_ARGUMENT prefixed with the path.
absl::StatusOr<EsiFile> LoadEsiFile(const std::string& path);

}  // namespace inkcell::ethercat
