#include "services/motion/ethercat/mailbox.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "services/motion/ethercat/frame.h"

namespace inkcell::ethercat {

namespace {

std::vector<std::uint8_t> InitMessage(std::uint8_t command, std::uint16_t index,
                                      std::uint8_t subindex, std::size_t data_bytes) {
  std::vector<std::uint8_t> m(sdo::kInitHeaderBytes + data_bytes, 0);
  m[0] = command;
  PutU16(m.data() + 1, index);
  m[3] = subindex;
  return m;
}

std::vector<std::uint8_t> Expedited(std::uint8_t base, std::uint16_t index, std::uint8_t subindex,
                                    std::span<const std::uint8_t> data) {
  const std::size_t n = std::min(data.size(), sdo::kExpeditedMax);
  // e = 1, s = 1, n = unused bytes.
  const auto cmd = static_cast<std::uint8_t>(base | 0x03 | ((4 - n) << 2));
  std::vector<std::uint8_t> m = InitMessage(cmd, index, subindex, 4);
  std::copy(data.begin(), data.begin() + static_cast<std::ptrdiff_t>(n), m.begin() + 4);
  return m;
}

std::vector<std::uint8_t> Normal(std::uint8_t cmd, std::uint16_t index, std::uint8_t subindex,
                                 std::uint32_t complete_size, std::span<const std::uint8_t> first) {
  std::vector<std::uint8_t> m = InitMessage(cmd, index, subindex, 4 + first.size());
  PutU32(m.data() + 4, complete_size);
  std::copy(first.begin(), first.end(), m.begin() + 8);
  return m;
}

std::vector<std::uint8_t> Segment(std::uint8_t base, bool toggle, bool last,
                                  std::span<const std::uint8_t> data) {
  const std::size_t body = std::max<std::size_t>(data.size(), 7);
  std::vector<std::uint8_t> m(1 + body, 0);
  std::uint8_t cmd = base;
  if (toggle) cmd |= sdo::kToggle;
  if (last) cmd |= sdo::kLastSegment;
  if (data.size() < 7) cmd |= static_cast<std::uint8_t>((7 - data.size()) << 1);
  m[0] = cmd;
  std::copy(data.begin(), data.end(), m.begin() + 1);
  return m;
}

}  // namespace

absl::Status EncodeCoeMailbox(const CoeMailbox& m, std::size_t mailbox_size,
                              std::vector<std::uint8_t>& out) {
  const std::size_t len = coe::kHeaderBytes + m.sdo.size();
  if (mbx::kHeaderBytes + len > mailbox_size) {
    return absl::InvalidArgumentError(absl::StrCat("mailbox: a ", mbx::kHeaderBytes + len,
                                                   "-byte message does not fit the ", mailbox_size,
                                                   "-byte mailbox"));
  }
  if (m.counter > 7) {
    return absl::InvalidArgumentError(absl::StrCat("mailbox: counter ", m.counter, " > 7"));
  }
  out.assign(mailbox_size, 0);
  std::uint8_t* p = out.data();
  PutU16(p, static_cast<std::uint16_t>(len));
  PutU16(p + 2, m.address);
  p[4] = static_cast<std::uint8_t>((m.priority & 0x03) << 6);
  p[5] = static_cast<std::uint8_t>(mbx::kTypeCoe | (m.counter << 4));
  PutU16(p + 6, static_cast<std::uint16_t>((m.number & 0x01ff) | (m.service << 12)));
  std::copy(m.sdo.begin(), m.sdo.end(), p + 8);
  return absl::OkStatus();
}

absl::StatusOr<CoeMailbox> DecodeCoeMailbox(std::span<const std::uint8_t> bytes) {
  if (bytes.size() < mbx::kHeaderBytes + coe::kHeaderBytes) {
    return absl::InvalidArgumentError(
        absl::StrCat("mailbox: ", bytes.size(), " bytes, shorter than the 8-byte headers"));
  }
  const std::size_t len = GetU16(bytes.data());
  if (mbx::kHeaderBytes + len > bytes.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("mailbox: length ", len, " runs past the ", bytes.size(), "-byte mailbox"));
  }
  const std::uint8_t type = bytes[5] & 0x0f;
  if (type == mbx::kTypeError && len >= 4) {
    return absl::FailedPreconditionError(
        absl::StrCat("mailbox: the slave replied with mailbox error 0x",
                     absl::Hex(GetU16(bytes.data() + 8), absl::kZeroPad4)));
  }
  if (type != mbx::kTypeCoe) {
    return absl::InvalidArgumentError(
        absl::StrCat("mailbox: type ", static_cast<int>(type), " is not CoE (3)"));
  }
  if (len < coe::kHeaderBytes) {
    return absl::InvalidArgumentError(
        absl::StrCat("mailbox: length ", len, " is shorter than the CoE header"));
  }
  CoeMailbox m;
  m.address = GetU16(bytes.data() + 2);
  m.priority = static_cast<std::uint8_t>(bytes[4] >> 6);
  m.counter = static_cast<std::uint8_t>((bytes[5] >> 4) & 0x07);
  const std::uint16_t coe_header = GetU16(bytes.data() + 6);
  m.number = coe_header & 0x01ff;
  m.service = static_cast<std::uint8_t>(coe_header >> 12);
  m.sdo.assign(bytes.begin() + 8, bytes.begin() + static_cast<std::ptrdiff_t>(6 + len));
  return m;
}

const char* SdoAbortText(std::uint32_t code) {
  switch (code) {
    case sdo::kAbortToggle:
      return "toggle bit not changed";
    case sdo::kAbortTimeout:
      return "SDO protocol timeout";
    case sdo::kAbortUnknownCommand:
      return "client/server command specifier not valid or unknown";
    case sdo::kAbortUnsupportedAccess:
      return "unsupported access to an object";
    case sdo::kAbortWriteOnly:
      return "attempt to read a write-only object";
    case sdo::kAbortReadOnly:
      return "attempt to write a read-only object";
    case sdo::kAbortNoObject:
      return "object does not exist in the object dictionary";
    case sdo::kAbortLengthMismatch:
      return "data type does not match, length does not match";
    case sdo::kAbortNoSubindex:
      return "subindex does not exist";
    case sdo::kAbortValueRange:
      return "value range of parameter exceeded";
    case sdo::kAbortGeneral:
      return "general error";
    case sdo::kAbortStateForbids:
      return "data cannot be transferred or stored because of the present device state";
  }
  return "unknown abort code";
}

std::vector<std::uint8_t> SdoDownloadExpedited(std::uint16_t index, std::uint8_t subindex,
                                               std::span<const std::uint8_t> data) {
  return Expedited(0x20, index, subindex, data);
}
std::vector<std::uint8_t> SdoDownloadNormal(std::uint16_t index, std::uint8_t subindex,
                                            std::uint32_t complete_size,
                                            std::span<const std::uint8_t> first) {
  return Normal(sdo::kDownloadInitNormal, index, subindex, complete_size, first);
}
std::vector<std::uint8_t> SdoDownloadSegment(bool toggle, bool last,
                                             std::span<const std::uint8_t> data) {
  return Segment(0x00, toggle, last, data);
}
std::vector<std::uint8_t> SdoDownloadResponse(std::uint16_t index, std::uint8_t subindex) {
  return InitMessage(sdo::kDownloadResponse, index, subindex, 4);
}
std::vector<std::uint8_t> SdoDownloadSegmentResponse(bool toggle) {
  std::vector<std::uint8_t> m(8, 0);
  m[0] = static_cast<std::uint8_t>(sdo::kDownloadSegmentResponse | (toggle ? sdo::kToggle : 0));
  return m;
}
std::vector<std::uint8_t> SdoUploadRequest(std::uint16_t index, std::uint8_t subindex) {
  return InitMessage(sdo::kUploadRequest, index, subindex, 4);
}
std::vector<std::uint8_t> SdoUploadSegmentRequest(bool toggle) {
  std::vector<std::uint8_t> m(8, 0);
  m[0] = static_cast<std::uint8_t>(sdo::kUploadSegmentRequest | (toggle ? sdo::kToggle : 0));
  return m;
}
std::vector<std::uint8_t> SdoUploadExpeditedResponse(std::uint16_t index, std::uint8_t subindex,
                                                     std::span<const std::uint8_t> data) {
  return Expedited(0x40, index, subindex, data);
}
std::vector<std::uint8_t> SdoUploadNormalResponse(std::uint16_t index, std::uint8_t subindex,
                                                  std::uint32_t complete_size,
                                                  std::span<const std::uint8_t> first) {
  return Normal(sdo::kUploadResponseNormal, index, subindex, complete_size, first);
}
std::vector<std::uint8_t> SdoUploadSegmentResponse(bool toggle, bool last,
                                                   std::span<const std::uint8_t> data) {
  return Segment(0x00, toggle, last, data);
}
std::vector<std::uint8_t> SdoAbortMessage(std::uint16_t index, std::uint8_t subindex,
                                          std::uint32_t code) {
  std::vector<std::uint8_t> m = InitMessage(sdo::kAbort, index, subindex, 4);
  PutU32(m.data() + 4, code);
  return m;
}

absl::Status SdoIndex(std::span<const std::uint8_t> sdo, std::uint16_t& index,
                      std::uint8_t& subindex) {
  if (sdo.size() < sdo::kInitHeaderBytes) {
    return absl::InvalidArgumentError(
        absl::StrCat("SDO: ", sdo.size(), " bytes, too short for index and subindex"));
  }
  index = GetU16(sdo.data() + 1);
  subindex = sdo[3];
  return absl::OkStatus();
}

absl::StatusOr<std::vector<std::uint8_t>> SdoExpeditedData(std::span<const std::uint8_t> sdo) {
  if (sdo.size() < sdo::kInitHeaderBytes + 4) {
    return absl::InvalidArgumentError(
        absl::StrCat("SDO: ", sdo.size(), " bytes, too short for an expedited transfer"));
  }
  const std::uint8_t cmd = sdo[0];
  if ((cmd & 0x02) == 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("SDO: command 0x", absl::Hex(cmd, absl::kZeroPad2), " is not expedited"));
  }
  const std::size_t n = (cmd & 0x01) ? 4 - ((cmd >> 2) & 0x03) : 4;
  return std::vector<std::uint8_t>(sdo.begin() + 4, sdo.begin() + 4 + static_cast<long>(n));
}

std::span<const std::uint8_t> SdoSegmentData(std::span<const std::uint8_t> sdo) {
  if (sdo.empty()) return sdo;
  if (sdo.size() == 8) {
    const std::size_t unused = (sdo[0] >> 1) & 0x07;
    return sdo.subspan(1, 7 - unused);
  }
  return sdo.subspan(1);
}

}  // namespace inkcell::ethercat
