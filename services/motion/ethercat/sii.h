// The slave information interface (SII EEPROM) as ETG.2010 lays it out, decoded for the master:
// the header words (identity, standard mailbox, mailbox protocols, EEPROM size) and the category
// area from word 0x40 — strings (10), General (30), FMMU (40), SyncM (41), TxPDO (50),
// RxPDO (51), DC (60); other categories are skipped by their size, and of a repeated category
// only the first counts (PDO categories add up). Every length is checked
// against the words given: a category that runs past the end, a string index past the table or
// a PDO whose entries do not fit is INVALID_ARGUMENT naming the category and its word address,
// never a read outside the buffer.
//
//   std::vector<std::uint16_t> words = ...;            // header + categories (+ end marker)
//   INKCELL_ASSIGN_OR_RETURN(SiiInfo sii, ParseSii(words));
//   const SiiSyncManager* out = sii.FindSm(SiiSmType::kOutputs);   // SM2 of most drives
//   std::size_t bits = sii.PdoBits(/*rx=*/true, /*sm=*/2);
//
// Sizes: SM lengths in bytes, PDO entry sizes in bits, DC times in ns, word addresses in words.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace inkcell::ethercat {

/// SII category types (ETG.2010 table "category types").
namespace sii_cat {
inline constexpr std::uint16_t kStrings = 10;
inline constexpr std::uint16_t kDataTypes = 20;  ///< not decoded
inline constexpr std::uint16_t kGeneral = 30;
inline constexpr std::uint16_t kFmmu = 40;
inline constexpr std::uint16_t kSyncM = 41;
inline constexpr std::uint16_t kTxPdo = 50;
inline constexpr std::uint16_t kRxPdo = 51;
inline constexpr std::uint16_t kDc = 60;
inline constexpr std::uint16_t kEnd = 0xFFFF;
}  // namespace sii_cat

/// Words of the SII header (0x00..0x3F) the master uses beyond sii:: in registers.h.
inline constexpr std::uint16_t kSiiSizeWord = 0x003E;  ///< EEPROM size in Kbit − 1
inline constexpr std::size_t kSiiHeaderWords = 0x40;

/// What a sync manager is for (SyncM category, byte 7).
enum class SiiSmType : std::uint8_t {
  kUnused = 0,
  kMailboxOut = 1,  ///< master → slave
  kMailboxIn = 2,   ///< slave → master
  kOutputs = 3,
  kInputs = 4,
};

/// What an FMMU is for (FMMU category, one byte each).
enum class SiiFmmuUse : std::uint8_t {
  kUnused = 0,
  kOutputs = 1,
  kInputs = 2,
  kSmStatus = 3,  ///< the mailbox status (SM1 status byte 0x080D)
};

struct SiiSyncManager {
  int index = 0;             ///< SM number (position in the category)
  std::uint16_t start = 0;   ///< physical start address
  std::uint16_t length = 0;  ///< bytes; 0 for a process data SM sized by its PDOs
  std::uint8_t control = 0;  ///< value for register 0x0804 + 8n
  std::uint8_t enable = 0;   ///< bit 0 enable, bit 1 fixed content, bit 2 virtual, bit 3 OP only
  SiiSmType type = SiiSmType::kUnused;
};

struct SiiPdoEntry {
  std::uint16_t index = 0;  ///< 0: a gap of `bits`
  std::uint8_t subindex = 0;
  std::uint8_t data_type = 0;
  std::uint8_t bits = 0;
  std::string name;
};

struct SiiPdo {
  std::uint16_t index = 0;  ///< 0x16xx (RxPDO) / 0x1Axx (TxPDO)
  std::uint8_t sm = 0;      ///< sync manager it is assigned to (0xFF: none)
  std::uint8_t dc_sync = 0;
  std::uint16_t flags = 0;  ///< bit 0 mandatory, bit 1 default, bit 4 fixed content
  std::string name;
  std::vector<SiiPdoEntry> entries;
  bool fixed() const { return (flags & 0x0010) != 0; }
  std::size_t bits() const;
};

struct SiiDcMode {
  std::uint32_t cycle_time0_ns = 0;
  std::int32_t shift_time0_ns = 0;
  std::int32_t shift_time1_ns = 0;
  std::int16_t sync1_cycle_factor = 0;
  std::uint16_t assign_activate = 0;  ///< value for 0x0980 (low byte) / 0x0981 (high byte)
  std::int16_t sync0_cycle_factor = 0;
  std::string name;
};

/// CoE details byte of the General category.
namespace coe_details {
inline constexpr std::uint8_t kSdo = 0x01;
inline constexpr std::uint8_t kSdoInfo = 0x02;
inline constexpr std::uint8_t kPdoAssign = 0x04;
inline constexpr std::uint8_t kPdoConfig = 0x08;
inline constexpr std::uint8_t kUploadAtStartup = 0x10;
inline constexpr std::uint8_t kSdoCompleteAccess = 0x20;
}  // namespace coe_details

/// Flags byte of the General category.
namespace general_flags {
inline constexpr std::uint8_t kEnableSafeOp = 0x01;
inline constexpr std::uint8_t kEnableNotLrw = 0x02;
inline constexpr std::uint8_t kMailboxDataLinkLayer = 0x04;  ///< mailbox repeat supported
inline constexpr std::uint8_t kIdentAlStatus = 0x08;
inline constexpr std::uint8_t kIdentPhysicalMemory = 0x10;
}  // namespace general_flags

/// General category (32 bytes).
struct SiiGeneral {
  std::string group, order, name;  ///< from the strings table ("" for index 0)
  std::uint8_t coe_details = 0;    ///< coe_details:: bits
  std::uint8_t foe_details = 0, eoe_details = 0;
  std::uint8_t flags = 0;  ///< general_flags:: bits
  std::int16_t ebus_current_ma = 0;
  std::uint16_t physical_ports = 0;
  bool pdo_assign() const { return (coe_details & coe_details::kPdoAssign) != 0; }
  bool pdo_config() const { return (coe_details & coe_details::kPdoConfig) != 0; }
};

struct SiiInfo {
  std::uint32_t vendor = 0, product = 0, revision = 0, serial = 0;
  std::uint16_t rx_mailbox_start = 0, rx_mailbox_bytes = 0;  ///< standard mailbox, master → slave
  std::uint16_t tx_mailbox_start = 0, tx_mailbox_bytes = 0;
  std::uint16_t mailbox_protocols = 0;
  std::uint32_t eeprom_kbit = 0;
  std::vector<std::string> strings;  ///< index 1.. in the SII = [0]..
  bool has_general = false;
  SiiGeneral general;
  std::vector<SiiFmmuUse> fmmus;  ///< without the 0xFF padding
  std::vector<SiiSyncManager> sync_managers;
  std::vector<SiiPdo> rx_pdos;  ///< outputs (category 51)
  std::vector<SiiPdo> tx_pdos;  ///< inputs (category 50)
  std::vector<SiiDcMode> dc_modes;
  std::vector<std::uint16_t> categories;  ///< types in EEPROM order (unknown ones too)

  /// The first SM of `type`, or nullptr.
  const SiiSyncManager* FindSm(SiiSmType type) const;
  /// The first FMMU with `use`, or -1.
  int FindFmmu(SiiFmmuUse use) const;
  /// Bits of the RxPDOs (`rx`) or TxPDOs assigned to SM `sm`.
  std::size_t PdoBits(bool rx, int sm) const;
  /// The PDO `index` of either direction, or nullptr.
  const SiiPdo* FindPdo(std::uint16_t index) const;
};

/// Decodes `words` (word 0 = SII word 0; at least the 64 header words). The category chain may
/// end with 0xFFFF or at the end of `words`. INVALID_ARGUMENT as in the file comment.
absl::StatusOr<SiiInfo> ParseSii(std::span<const std::uint16_t> words);

/// Where the category chain of `words` ends: the word address of the end marker, or, when more
/// words are needed to know, the count of words needed (> words.size()). For a master that reads
/// the EEPROM only as far as the categories go. `limit` caps the chain (INVALID_ARGUMENT beyond).
absl::StatusOr<std::size_t> SiiChainEnd(std::span<const std::uint16_t> words, std::size_t limit);

}  // namespace inkcell::ethercat
