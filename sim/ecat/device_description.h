// What a simulated slave says about itself in its SII EEPROM, as an ESI file would describe it
// (ETG.2000 elements, ETG.2010 encoding): identity, names, the ESC features the emulation needs
// (mailbox sync managers, DC), the CoE details and general flags, the FMMU usage, every sync
// manager with start address, length, control byte and enable, the RxPDOs/TxPDOs with their
// entries, and the DC operation modes. sii_image.h turns it into the EEPROM words; the drive and
// I/O slaves build theirs (DriveDescription(), IoDescription()). Addresses are ESC physical
// addresses, lengths bytes, PDO entry sizes bits, times ns.
//
//   DeviceDescription d;
//   d.esc.product = 0x00402001;  d.esc.name = "my drive";  d.esc.mailbox = true;
//   d.sync_managers = {{0x1000, 128, 0x26, true, SiiSmType::kMailboxOut}, ...};
//   std::vector<std::uint16_t> words = BuildSiiImage(d);
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "services/motion/ethercat/sii.h"

namespace inkcell::ecat_sim {

/// What a slave says about itself that the ESC emulation needs (and the SII header carries).
struct EscIdentity {
  std::uint32_t vendor = 0x00000ACE;
  std::uint32_t product = 0;
  std::uint32_t revision = 1;
  std::uint32_t serial = 0;
  std::string name;                      ///< SII strings category, device name
  bool mailbox = false;                  ///< CoE mailbox on SM0/SM1
  std::uint16_t mbx_out_start = 0x1000;  ///< SM0 (master → slave)
  std::uint16_t mbx_out_size = 128;
  std::uint16_t mbx_in_start = 0x1080;  ///< SM1 (slave → master)
  std::uint16_t mbx_in_size = 128;
  bool dc = false;                    ///< 0x0008 bit 2 (and bit 3, 64-bit); false: 0x0900.. read 0
  std::int64_t dc_port_delay_ns = 0;  ///< local clock offset against the chain's time
  bool outputs_in_safeop = false;     ///< LRW writes to SM2 counted (and taken) in SAFE-OP too
  /// SDO download responses echo the request's bits 0–4 (reserved in a response) instead of
  /// 0x60, as some slave stacks answer; a master checks the command specifier bits only.
  bool sdo_reply_echoes_reserved_bits = false;
};

/// SII SyncM category: the use of a sync manager (ETG.2010 "SM type"), as the master decodes it.
using SiiSmType = ::inkcell::ethercat::SiiSmType;

/// One sync manager as the SII describes it (the master writes these into 0x0800 + 8n).
struct SiiSyncManager {
  std::uint16_t start = 0;   ///< physical start address
  std::uint16_t length = 0;  ///< bytes (0 for a PDO SM whose size follows the mapping)
  std::uint8_t control = 0;  ///< register 0x0804 value
  bool enable = false;       ///< activate bit 0
  SiiSmType type = SiiSmType::kUnused;
};

/// SII FMMU category: what the master should use FMMU n for (the master's enum).
using SiiFmmuUse = ::inkcell::ethercat::SiiFmmuUse;

/// A PDO entry: the mapped object and its size (index 0 = a gap of `bits`).
struct SiiPdoEntry {
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::string name;
  std::uint8_t data_type = 0;  ///< CoE data type code: 1 BOOL, 3 INT16, 4 INT32, 6 UINT16, 7 UINT32
  std::uint8_t bits = 0;
};

/// One PDO: its mapping object index, the sync manager it belongs to, and its entries.
struct SiiPdo {
  std::uint16_t index = 0;  ///< 0x1600.. (RxPDO) / 0x1A00.. (TxPDO)
  std::string name;
  std::uint8_t sm = 0;  ///< sync manager number
  bool fixed = false;   ///< content fixed (flag PdoFixedContent) vs configurable over CoE
  bool mandatory = true;
  std::vector<SiiPdoEntry> entries;
};

/// A DC operation mode (ESI Dc/OpMode): AssignActivate is the value for 0x0980/0x0981.
struct SiiDcMode {
  std::string name;
  std::uint32_t cycle_time0_ns = 0;  ///< 0: the master's cycle
  std::int32_t shift_time0_ns = 0;
  std::int32_t shift_time1_ns = 0;
  std::int16_t sync0_cycle_factor = 1;
  std::int16_t sync1_cycle_factor = 0;
  std::uint16_t assign_activate = 0;  ///< 0x0300: cyclic unit + SYNC0
};

// The General category's CoE details and flags bits are the master's (sii.h).
namespace coe_details = ::inkcell::ethercat::coe_details;
namespace general_flags = ::inkcell::ethercat::general_flags;

struct DeviceDescription {
  EscIdentity esc;
  std::string group;  ///< ESI GroupType
  std::string order;  ///< ESI Type (order number)
  std::uint8_t coe_details = 0;
  std::uint8_t flags = 0;
  std::int16_t ebus_current_ma = 0;
  /// Physical ports, 4 bits each from port 0 (0 unused, 1 MII, 3 EBUS); ESC register 0x0007
  /// follows it (MII → 0b11).
  std::uint16_t physical_ports = 0x0011;
  std::vector<SiiFmmuUse> fmmus;
  std::vector<SiiSyncManager> sync_managers;
  std::vector<SiiPdo> rx_pdos;
  std::vector<SiiPdo> tx_pdos;
  std::vector<SiiDcMode> dc_modes;  ///< empty: no DC category (a slave without DC)
  /// CiA 402 drives: the gear ratio 0x6091 (motor : shaft revolutions) that goes with the
  /// encoder resolution 0x608F (counts per axis revolution / gear increments per motor
  /// revolution); 0: the drive has neither object. With `feed_constant` also 0x6092 (counts per
  /// axis revolution of user units per shaft revolution).
  std::uint32_t gear_ratio = 1;
  bool feed_constant = true;
};

}  // namespace inkcell::ecat_sim
