#include "sim/ecat/object_dictionary.h"

#include <algorithm>

#include "services/motion/ethercat/mailbox.h"

namespace inkcell::ecat_sim {

namespace e = ::inkcell::ethercat;

std::size_t OdTypeSize(OdType t) {
  switch (t) {
    case OdType::kU8:
    case OdType::kI8:
      return 1;
    case OdType::kU16:
    case OdType::kI16:
      return 2;
    case OdType::kU32:
    case OdType::kI32:
      return 4;
    case OdType::kString:
      return 0;
  }
  return 0;
}

std::uint16_t OdDataTypeCode(OdType t) {
  switch (t) {
    case OdType::kI8:
      return 0x0002;
    case OdType::kI16:
      return 0x0003;
    case OdType::kI32:
      return 0x0004;
    case OdType::kU8:
      return 0x0005;
    case OdType::kU16:
      return 0x0006;
    case OdType::kU32:
      return 0x0007;
    case OdType::kString:
      return 0x0009;
  }
  return 0;
}

void ObjectDictionary::Add(OdEntry entry) {
  if (entry.type != OdType::kString) entry.value.resize(OdTypeSize(entry.type), 0);
  const std::uint32_t k = Key(entry.index, entry.sub);
  entries_.insert_or_assign(k, std::move(entry));
}

void ObjectDictionary::AddInt(std::uint16_t index, std::uint8_t sub, OdType type, OdAccess access,
                              std::int64_t value, OdPdo pdo) {
  OdEntry en;
  en.index = index;
  en.sub = sub;
  en.type = type;
  en.access = access;
  en.pdo = pdo;
  Add(std::move(en));
  SetInt(index, sub, value);
}

void ObjectDictionary::AddString(std::uint16_t index, std::uint8_t sub, OdAccess access,
                                 const std::string& s, std::size_t max_size) {
  OdEntry en;
  en.index = index;
  en.sub = sub;
  en.type = OdType::kString;
  en.access = access;
  en.value.assign(s.begin(), s.end());
  en.max_size = max_size;
  Add(std::move(en));
}

OdEntry* ObjectDictionary::Find(std::uint16_t index, std::uint8_t sub) {
  auto it = entries_.find(Key(index, sub));
  return it == entries_.end() ? nullptr : &it->second;
}
const OdEntry* ObjectDictionary::Find(std::uint16_t index, std::uint8_t sub) const {
  auto it = entries_.find(Key(index, sub));
  return it == entries_.end() ? nullptr : &it->second;
}

bool ObjectDictionary::HasIndex(std::uint16_t index) const {
  auto it = entries_.lower_bound(Key(index, 0));
  return it != entries_.end() && (it->first >> 8) == index;
}

std::vector<std::uint16_t> ObjectDictionary::Indexes() const {
  std::vector<std::uint16_t> out;
  for (const auto& [key, en] : entries_) {
    if (out.empty() || out.back() != en.index) out.push_back(en.index);
  }
  return out;
}

std::uint8_t ObjectDictionary::MaxSub(std::uint16_t index) const {
  auto it = entries_.upper_bound(Key(index, 0xff));
  if (it == entries_.begin()) return 0;
  --it;
  return it->second.index == index ? it->second.sub : 0;
}

void ObjectDictionary::Describe(std::uint16_t index, std::string name, OdObjectCode code,
                                std::uint16_t data_type) {
  objects_[index] = {std::move(name), code, data_type};
}

OdObjectInfo ObjectDictionary::Info(std::uint16_t index) const {
  OdObjectInfo info;
  if (auto it = objects_.find(index); it != objects_.end()) {
    info = it->second;
  } else {
    static constexpr char kHex[] = "0123456789ABCDEF";
    info.name = "Object ";
    for (int shift = 12; shift >= 0; shift -= 4) info.name += kHex[(index >> shift) & 0xf];
    info.code = MaxSub(index) > 0 ? OdObjectCode::kRecord : OdObjectCode::kVar;
  }
  if (info.data_type == 0) {
    const OdEntry* en = Find(index, info.code == OdObjectCode::kVar ? 0 : 1);
    if (en != nullptr) info.data_type = OdDataTypeCode(en->type);
  }
  return info;
}

std::uint32_t ObjectDictionary::Read(std::uint16_t index, std::uint8_t sub,
                                     std::vector<std::uint8_t>& out) const {
  const OdEntry* en = Find(index, sub);
  if (en == nullptr) return HasIndex(index) ? e::sdo::kAbortNoSubindex : e::sdo::kAbortNoObject;
  out = en->value;
  return 0;
}

std::uint32_t ObjectDictionary::Write(std::uint16_t index, std::uint8_t sub,
                                      std::span<const std::uint8_t> data, e::AlState state,
                                      bool size_known) {
  OdEntry* en = Find(index, sub);
  if (en == nullptr) return HasIndex(index) ? e::sdo::kAbortNoSubindex : e::sdo::kAbortNoObject;
  if (en->access == OdAccess::kReadOnly) return e::sdo::kAbortReadOnly;
  if (en->access == OdAccess::kReadWritePreOp && state != e::AlState::kPreOp) {
    return e::sdo::kAbortStateForbids;
  }
  std::span<const std::uint8_t> v = data;
  if (en->type == OdType::kString) {
    if (v.size() > en->max_size) return kAbortLengthTooHigh;
  } else {
    const std::size_t n = OdTypeSize(en->type);
    if (!size_known && v.size() >= n) v = v.first(n);
    if (v.size() != n) return e::sdo::kAbortLengthMismatch;
  }
  if (en->check) {
    if (const std::uint32_t code = en->check(v); code != 0) return code;
  }
  en->value.assign(v.begin(), v.end());
  return 0;
}

std::int64_t ObjectDictionary::GetInt(std::uint16_t index, std::uint8_t sub) const {
  const OdEntry* en = Find(index, sub);
  if (en == nullptr || en->type == OdType::kString) return 0;
  std::uint64_t u = 0;
  for (std::size_t i = en->value.size(); i-- > 0;) u = (u << 8) | en->value[i];
  switch (en->type) {
    case OdType::kI8:
      return static_cast<std::int8_t>(u);
    case OdType::kI16:
      return static_cast<std::int16_t>(u);
    case OdType::kI32:
      return static_cast<std::int32_t>(u);
    default:
      return static_cast<std::int64_t>(u);
  }
}

void ObjectDictionary::SetInt(std::uint16_t index, std::uint8_t sub, std::int64_t value) {
  OdEntry* en = Find(index, sub);
  if (en == nullptr || en->type == OdType::kString) return;
  const auto u = static_cast<std::uint64_t>(value);
  for (std::size_t i = 0; i < en->value.size(); ++i) {
    en->value[i] = static_cast<std::uint8_t>(u >> (8 * i));
  }
}

std::string ObjectDictionary::GetString(std::uint16_t index, std::uint8_t sub) const {
  const OdEntry* en = Find(index, sub);
  if (en == nullptr) return {};
  return std::string(en->value.begin(), en->value.end());
}

}  // namespace inkcell::ecat_sim
