// A CoE object dictionary: objects addressed by index and subindex, each with a data type, an
// access right, its value as little-endian bytes, and optional write checks. SDO access goes
// through Read()/Write(), which return CiA 301 abort codes; the device reads and updates its
// objects directly (GetInt/SetInt). Used by the simulated drives' SDO server and PDO mapping.
//
//   ObjectDictionary od;
//   od.Add({.index = 0x6060, .sub = 0, .type = OdType::kI8, .access = OdAccess::kReadWrite});
//   std::uint32_t abort = od.Write(0x6060, 0, bytes, ethercat::AlState::kPreOp);  // 0 = done
//   std::int64_t mode = od.GetInt(0x6060, 0);
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <span>
#include <string>
#include <vector>

#include "services/motion/ethercat/registers.h"

namespace inkcell::ecat_sim {

enum class OdType { kU8, kI8, kU16, kI16, kU32, kI32, kString };
/// Size of a fixed-size type in bytes (0 for strings).
std::size_t OdTypeSize(OdType t);

enum class OdAccess {
  kReadOnly,       ///< writes abort 0x06010002
  kReadWrite,      ///< writable in PRE-OP, SAFE-OP and OP
  kReadWritePreOp  ///< writable in PRE-OP only (PDO mapping/assignment), else 0x08000022
};

/// Where an object may be mapped to process data.
enum class OdPdo { kNone, kRx, kTx };

/// CoE object codes (ETG.1000.6, as the SDO Information service reports them).
enum class OdObjectCode : std::uint8_t { kVar = 7, kArray = 8, kRecord = 9 };

/// What the SDO Information service says about an object as a whole.
struct OdObjectInfo {
  std::string name;
  OdObjectCode code = OdObjectCode::kVar;
  std::uint16_t data_type = 0;  ///< 0: the type of subindex 0 (VAR) or 1 (ARRAY/RECORD)
};

/// CoE data type code of an entry type (ETG.1000.6: 2 INT8, 3 INT16, 4 INT32, 5 UINT8,
/// 6 UINT16, 7 UINT32, 9 VISIBLE_STRING).
std::uint16_t OdDataTypeCode(OdType t);

struct OdEntry {
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::string name;  ///< entry description (SDO Information); empty: a generated one
  OdType type = OdType::kU8;
  OdAccess access = OdAccess::kReadOnly;
  OdPdo pdo = OdPdo::kNone;
  std::vector<std::uint8_t> value;  ///< little-endian; strings as their bytes (no NUL)
  std::size_t max_size = 0;         ///< strings: longest accepted write, bytes
  /// Extra check of a write (the new value's bytes, already size-checked); returns 0 to accept
  /// or an abort code. Runs before the value is stored.
  std::function<std::uint32_t(std::span<const std::uint8_t>)> check;
};

class ObjectDictionary {
 public:
  /// Adds (or replaces) an entry; a fixed-size value is zero-filled to its type's size.
  void Add(OdEntry entry);
  /// Convenience: a fixed-size integer object with its value.
  void AddInt(std::uint16_t index, std::uint8_t sub, OdType type, OdAccess access,
              std::int64_t value, OdPdo pdo = OdPdo::kNone);
  void AddString(std::uint16_t index, std::uint8_t sub, OdAccess access, const std::string& s,
                 std::size_t max_size);

  /// nullptr when absent.
  OdEntry* Find(std::uint16_t index, std::uint8_t sub);
  const OdEntry* Find(std::uint16_t index, std::uint8_t sub) const;
  bool HasIndex(std::uint16_t index) const;
  /// Every object index, ascending.
  std::vector<std::uint16_t> Indexes() const;
  /// Highest subindex of `index` (0 when absent).
  std::uint8_t MaxSub(std::uint16_t index) const;

  /// Names an object and gives its object code (SDO Information); entries may be added before
  /// or after.
  void Describe(std::uint16_t index, std::string name, OdObjectCode code = OdObjectCode::kVar,
                std::uint16_t data_type = 0);
  /// The object's description: as given to Describe(), else VAR "Object XXXX" (RECORD when it
  /// has subindexes beyond 0), with the data type filled in.
  OdObjectInfo Info(std::uint16_t index) const;

  /// SDO upload. 0, or 0x06020000 (no object) / 0x06090011 (no subindex).
  std::uint32_t Read(std::uint16_t index, std::uint8_t sub, std::vector<std::uint8_t>& out) const;
  /// SDO download of `data` in AL state `state`. `size_known` is false for an expedited
  /// transfer without size indication (then the object's size is taken from the 4 bytes).
  /// 0, or an abort code: 0x06020000, 0x06090011, 0x06010002 (read-only), 0x08000022 (state),
  /// 0x06070010 (length), 0x06070012 (string too long), or the entry's check's code.
  std::uint32_t Write(std::uint16_t index, std::uint8_t sub, std::span<const std::uint8_t> data,
                      ethercat::AlState state, bool size_known = true);

  /// Integer value (sign-extended per type); 0 when absent.
  std::int64_t GetInt(std::uint16_t index, std::uint8_t sub) const;
  /// Stores an integer (truncated to the type); no access checks. No-op when absent.
  void SetInt(std::uint16_t index, std::uint8_t sub, std::int64_t value);
  /// String value; empty when absent.
  std::string GetString(std::uint16_t index, std::uint8_t sub) const;

 private:
  static std::uint32_t Key(std::uint16_t index, std::uint8_t sub) {
    return (static_cast<std::uint32_t>(index) << 8) | sub;
  }
  std::map<std::uint32_t, OdEntry> entries_;  // node-based: entry pointers stay valid
  std::map<std::uint16_t, OdObjectInfo> objects_;
};

/// Abort code "data cannot be transferred: length too high" (CiA 301).
inline constexpr std::uint32_t kAbortLengthTooHigh = 0x06070012;
/// Abort code "object cannot be mapped to the PDO".
inline constexpr std::uint32_t kAbortNotMappable = 0x06040041;

}  // namespace inkcell::ecat_sim
