// The SII EEPROM image of a simulated slave per ETG.2010, from its DeviceDescription: the
// 64-word header (ESC configuration words 0–7 with the CRC-8 of words 0–6 in word 7, vendor
// id, product code, revision, serial, the bootstrap and standard mailbox offsets/sizes, the
// mailbox protocols, the EEPROM size and version), then the categories, each one word type,
// one word size in words, then the data: Strings (10), General (30), FMMU (40), SyncM (41),
// RxPDO (51), TxPDO (50), DC (60, only with DC operation modes), End (0xFFFF). The image is
// padded with 0xFFFF to the EEPROM size it declares (word 0x3E = Kbit − 1).
//
//   std::vector<std::uint16_t> w = BuildSiiImage(description);
//   w[0x08] | w[0x09] << 16     // vendor id
//   w[0x40]                     // 10: the strings category comes first
#pragma once

#include <cstdint>
#include <vector>

#include "services/motion/ethercat/sii.h"
#include "sim/ecat/device_description.h"

namespace inkcell::ecat_sim {

/// SII category types (ETG.2010): the master's (services/motion/ethercat/sii.h).
namespace sii_category = ::inkcell::ethercat::sii_cat;

/// The EEPROM words of `description` (see the file comment).
std::vector<std::uint16_t> BuildSiiImage(const DeviceDescription& description);

/// CRC-8 of the SII configuration words 0–6 (polynomial x^8 + x^2 + x + 1, initial 0xFF), the
/// low byte of word 7.
std::uint8_t SiiConfigCrc(const std::vector<std::uint16_t>& words);

}  // namespace inkcell::ecat_sim
