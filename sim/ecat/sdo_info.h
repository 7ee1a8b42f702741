// The CoE SDO Information service (ETG.1000.6 §5.6.3) of a simulated slave, on top of its
// ObjectDictionary: Get OD List (list types 0 = counts, 1 all objects, 2 RxPDO-mappable,
// 3 TxPDO-mappable, 4 backup, 5 startup), Get Object Description (index, data type, max
// subindex, object code, name) and Get Entry Description (index, subindex, value info, data
// type, bit length, object access, name); errors as an SDO Info Error Request with the abort
// code. A reply longer than one mailbox message is split into fragments: each but the last has
// the "incomplete" bit, and every fragment counts down "fragments left"; the slave sends them
// one after another without further requests. Works on the bytes after the CoE header (the
// mailbox and CoE framing are the caller's, CoE service 8).
//
//   std::vector<std::vector<std::uint8_t>> reply =
//       SdoInfoReply(od, request_after_coe_header, /*max_fragment_bytes=*/116);
//   // reply[0][0] == 0x82 (Get OD List response, incomplete) when more follow
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "sim/ecat/object_dictionary.h"

namespace inkcell::ecat_sim {

/// SDO Information opcodes (bits 0–6 of the first byte) and the header.
namespace sdo_info {
inline constexpr std::uint8_t kCoeService = 8;  ///< CoE service "SDO Information"
inline constexpr std::uint8_t kGetOdListRequest = 0x01;
inline constexpr std::uint8_t kGetOdListResponse = 0x02;
inline constexpr std::uint8_t kGetObjectDescriptionRequest = 0x03;
inline constexpr std::uint8_t kGetObjectDescriptionResponse = 0x04;
inline constexpr std::uint8_t kGetEntryDescriptionRequest = 0x05;
inline constexpr std::uint8_t kGetEntryDescriptionResponse = 0x06;
inline constexpr std::uint8_t kErrorRequest = 0x07;
inline constexpr std::uint8_t kIncomplete = 0x80;
inline constexpr std::size_t kHeaderBytes = 4;  ///< opcode/incomplete, reserved, u16 fragments left
/// Object access bits of an entry description.
inline constexpr std::uint16_t kReadAll = 0x0007;     ///< read in PRE-OP, SAFE-OP, OP
inline constexpr std::uint16_t kWritePreOp = 0x0008;  ///< write in PRE-OP
inline constexpr std::uint16_t kWriteAll = 0x0038;    ///< write in PRE-OP, SAFE-OP, OP
inline constexpr std::uint16_t kRxPdoMappable = 0x0040;
inline constexpr std::uint16_t kTxPdoMappable = 0x0080;
}  // namespace sdo_info

/// The reply to one SDO Information request (bytes after the CoE header) as fragments of at
/// most `max_fragment_bytes` (≥ 8: header + data) each; an Error Request fragment for a bad
/// request (0x05040001 unknown opcode or short request, 0x06020000 no object, 0x06090011 no
/// subindex, 0x06090030 unknown list type).
std::vector<std::vector<std::uint8_t>> SdoInfoReply(const ObjectDictionary& od,
                                                    std::span<const std::uint8_t> request,
                                                    std::size_t max_fragment_bytes);

}  // namespace inkcell::ecat_sim
