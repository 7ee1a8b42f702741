#include "sim/ecat/sdo_info.h"

#include <algorithm>
#include <string>

#include "services/motion/ethercat/frame.h"
#include "services/motion/ethercat/mailbox.h"
#include "sim/ecat/le_bytes.h"

namespace inkcell::ecat_sim {

namespace e = ::inkcell::ethercat;

namespace {

std::vector<std::vector<std::uint8_t>> Error(std::uint32_t code) {
  std::vector<std::uint8_t> m = {sdo_info::kErrorRequest, 0, 0, 0, 0, 0, 0, 0};
  e::PutU32(m.data() + 4, code);
  return {m};
}

// Splits `data` into fragments with the header of `opcode`.
std::vector<std::vector<std::uint8_t>> Fragments(std::uint8_t opcode,
                                                 const std::vector<std::uint8_t>& data,
                                                 std::size_t max_fragment_bytes) {
  const std::size_t per = max_fragment_bytes - sdo_info::kHeaderBytes;
  const std::size_t n = std::max<std::size_t>(1, (data.size() + per - 1) / per);
  std::vector<std::vector<std::uint8_t>> out;
  for (std::size_t k = 0; k < n; ++k) {
    std::vector<std::uint8_t> f = {
        static_cast<std::uint8_t>(opcode | (k + 1 < n ? sdo_info::kIncomplete : 0)), 0};
    AppendLe16(f, static_cast<std::uint16_t>(n - 1 - k));
    const std::size_t from = k * per;
    const std::size_t to = std::min(data.size(), from + per);
    f.insert(f.end(), data.begin() + static_cast<long>(from), data.begin() + static_cast<long>(to));
    out.push_back(std::move(f));
  }
  return out;
}

std::uint16_t Access(const OdEntry& en) {
  std::uint16_t a = sdo_info::kReadAll;
  if (en.access == OdAccess::kReadWrite) a |= sdo_info::kWriteAll;
  if (en.access == OdAccess::kReadWritePreOp) a |= sdo_info::kWritePreOp;
  if (en.pdo == OdPdo::kRx) a |= sdo_info::kRxPdoMappable;
  if (en.pdo == OdPdo::kTx) a |= sdo_info::kTxPdoMappable;
  return a;
}

bool InList(const ObjectDictionary& od, std::uint16_t index, std::uint16_t list) {
  if (list == 1) return true;
  if (list != 2 && list != 3) return false;  // no backup (4) or startup (5) objects
  const OdPdo want = list == 2 ? OdPdo::kRx : OdPdo::kTx;
  for (int sub = 0; sub <= od.MaxSub(index); ++sub) {
    const OdEntry* en = od.Find(index, static_cast<std::uint8_t>(sub));
    if (en != nullptr && en->pdo == want) return true;
  }
  return false;
}

std::string EntryName(const ObjectDictionary& od, const OdEntry& en) {
  if (!en.name.empty()) return en.name;
  const OdObjectInfo info = od.Info(en.index);
  if (info.code == OdObjectCode::kVar) return info.name;
  if (en.sub == 0) return "Number of entries";
  std::string s = "SubIndex 000";
  s[9] = static_cast<char>('0' + en.sub / 100);
  s[10] = static_cast<char>('0' + en.sub / 10 % 10);
  s[11] = static_cast<char>('0' + en.sub % 10);
  return s;
}

}  // namespace

std::vector<std::vector<std::uint8_t>> SdoInfoReply(const ObjectDictionary& od,
                                                    std::span<const std::uint8_t> req,
                                                    std::size_t max_fragment_bytes) {
  max_fragment_bytes = std::max<std::size_t>(max_fragment_bytes, 8);
  if (req.size() < sdo_info::kHeaderBytes + 2) return Error(e::sdo::kAbortUnknownCommand);
  const std::uint8_t opcode = req[0] & 0x7f;
  const std::uint16_t index = e::GetU16(req.data() + 4);
  std::vector<std::uint8_t> data;
  switch (opcode) {
    case sdo_info::kGetOdListRequest: {
      const std::uint16_t list = index;  // the request's word is the list type
      if (list > 5) return Error(e::sdo::kAbortValueRange);
      AppendLe16(data, list);
      const std::vector<std::uint16_t> all = od.Indexes();
      if (list == 0) {
        for (std::uint16_t l = 1; l <= 5; ++l) {
          AppendLe16(data, static_cast<std::uint16_t>(
                               std::count_if(all.begin(), all.end(),
                                             [&](std::uint16_t i) { return InList(od, i, l); })));
        }
      } else {
        for (std::uint16_t i : all) {
          if (InList(od, i, list)) AppendLe16(data, i);
        }
      }
      return Fragments(sdo_info::kGetOdListResponse, data, max_fragment_bytes);
    }
    case sdo_info::kGetObjectDescriptionRequest: {
      if (!od.HasIndex(index)) return Error(e::sdo::kAbortNoObject);
      const OdObjectInfo info = od.Info(index);
      AppendLe16(data, index);
      AppendLe16(data, info.data_type);
      data.push_back(od.MaxSub(index));
      data.push_back(static_cast<std::uint8_t>(info.code));
      data.insert(data.end(), info.name.begin(), info.name.end());
      return Fragments(sdo_info::kGetObjectDescriptionResponse, data, max_fragment_bytes);
    }
    case sdo_info::kGetEntryDescriptionRequest: {
      if (req.size() < sdo_info::kHeaderBytes + 4) return Error(e::sdo::kAbortUnknownCommand);
      const std::uint8_t sub = req[6];
      if (!od.HasIndex(index)) return Error(e::sdo::kAbortNoObject);
      const OdEntry* en = od.Find(index, sub);
      if (en == nullptr) return Error(e::sdo::kAbortNoSubindex);
      const std::size_t bytes = en->type == OdType::kString
                                    ? std::max(en->max_size, en->value.size())
                                    : OdTypeSize(en->type);
      AppendLe16(data, index);
      data.push_back(sub);
      data.push_back(0);  // value info: no unit, default, minimum or maximum follow
      AppendLe16(data, OdDataTypeCode(en->type));
      AppendLe16(data, static_cast<std::uint16_t>(bytes * 8));
      AppendLe16(data, Access(*en));
      const std::string name = EntryName(od, *en);
      data.insert(data.end(), name.begin(), name.end());
      return Fragments(sdo_info::kGetEntryDescriptionResponse, data, max_fragment_bytes);
    }
    default:
      return Error(e::sdo::kAbortUnknownCommand);
  }
}

}  // namespace inkcell::ecat_sim
