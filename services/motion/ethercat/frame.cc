#include "services/motion/ethercat/frame.h"

#include <string>

#include "absl/strings/str_cat.h"

namespace inkcell::ethercat {

const char* CommandName(Command c) {
  static constexpr const char* kNames[] = {"NOP",  "APRD", "APWR", "APRW", "FPRD",
                                           "FPWR", "FPRW", "BRD",  "BWR",  "BRW",
                                           "LRD",  "LWR",  "LRW",  "ARMW", "FRMW"};
  const auto i = static_cast<std::size_t>(c);
  return i < std::size(kNames) ? kNames[i] : "UNKNOWN";
}

const char* AlStateName(AlState s) {
  switch (s) {
    case AlState::kNone:
      return "NONE";
    case AlState::kInit:
      return "INIT";
    case AlState::kPreOp:
      return "PRE-OP";
    case AlState::kBoot:
      return "BOOT";
    case AlState::kSafeOp:
      return "SAFE-OP";
    case AlState::kOp:
      return "OP";
  }
  return "UNKNOWN";
}

const char* AlCodeText(std::uint16_t code) {
  switch (code) {
    case al_code::kNoError:
      return "no error";
    case al_code::kInvalidStateChange:
      return "invalid requested state change";
    case al_code::kUnknownState:
      return "unknown requested state";
    case al_code::kInvalidMailboxConfig:
      return "invalid mailbox configuration";
    case al_code::kSmWatchdog:
      return "sync manager watchdog";
    case al_code::kInvalidOutputConfig:
      return "invalid output configuration";
    case al_code::kInvalidInputConfig:
      return "invalid input configuration";
    case al_code::kInvalidDcSync:
      return "invalid DC SYNC configuration";
  }
  return "unknown AL status code";
}

namespace {

constexpr std::size_t kLenMask = 0x07ff;
constexpr std::uint16_t kCirculatingBit = 0x4000;
constexpr std::uint16_t kMoreBit = 0x8000;
constexpr std::uint16_t kTypeCommands = 1;

}  // namespace

std::size_t EncodedSize(const Frame& frame) {
  std::size_t n = kEthernetHeaderBytes + kEcatHeaderBytes;
  for (const Datagram& d : frame.datagrams) n += kDatagramHeaderBytes + d.data.size() + kWkcBytes;
  return n;
}

absl::Status EncodeFrameInto(const Frame& frame, std::vector<std::uint8_t>& out) {
  if (frame.datagrams.empty()) return absl::InvalidArgumentError("frame: no datagrams");
  const std::size_t size = EncodedSize(frame);
  if (size > kMaxFrameBytes) {
    return absl::InvalidArgumentError(
        absl::StrCat("frame: ", size, " bytes exceed the Ethernet maximum of ", kMaxFrameBytes));
  }
  for (std::size_t i = 0; i < frame.datagrams.size(); ++i) {
    if (frame.datagrams[i].data.size() > kLenMask) {
      return absl::InvalidArgumentError(absl::StrCat("frame: datagram ", i, " has ",
                                                     frame.datagrams[i].data.size(),
                                                     " data bytes, more than 2047"));
    }
  }
  out.assign(std::max(size, kMinFrameBytes), 0);
  std::uint8_t* p = out.data();
  std::copy(frame.destination.begin(), frame.destination.end(), p);
  std::copy(frame.source.begin(), frame.source.end(), p + 6);
  p[12] = static_cast<std::uint8_t>(kEtherType >> 8);  // network byte order
  p[13] = static_cast<std::uint8_t>(kEtherType & 0xff);
  const std::size_t ecat_len = size - kEthernetHeaderBytes - kEcatHeaderBytes;
  PutU16(p + 14, static_cast<std::uint16_t>(ecat_len | (kTypeCommands << 12)));
  std::size_t off = kEthernetHeaderBytes + kEcatHeaderBytes;
  for (std::size_t i = 0; i < frame.datagrams.size(); ++i) {
    const Datagram& d = frame.datagrams[i];
    std::uint8_t* q = p + off;
    q[0] = static_cast<std::uint8_t>(d.command);
    q[1] = d.index;
    PutU32(q + 2, d.address);
    std::uint16_t len = static_cast<std::uint16_t>(d.data.size());
    if (d.circulating) len |= kCirculatingBit;
    if (i + 1 < frame.datagrams.size()) len |= kMoreBit;
    PutU16(q + 6, len);
    PutU16(q + 8, d.irq);
    std::copy(d.data.begin(), d.data.end(), q + kDatagramHeaderBytes);
    PutU16(q + kDatagramHeaderBytes + d.data.size(), d.wkc);
    off += kDatagramHeaderBytes + d.data.size() + kWkcBytes;
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<std::uint8_t>> EncodeFrame(const Frame& frame) {
  std::vector<std::uint8_t> out;
  absl::Status s = EncodeFrameInto(frame, out);
  if (!s.ok()) return s;
  return out;
}

absl::Status DecodeFrameInto(std::span<const std::uint8_t> bytes, Frame& out) {
  const std::size_t first = kEthernetHeaderBytes + kEcatHeaderBytes;
  if (bytes.size() < first) {
    return absl::InvalidArgumentError(
        absl::StrCat("frame: ", bytes.size(), " bytes, shorter than the 16-byte headers"));
  }
  const std::uint16_t ether_type = static_cast<std::uint16_t>((bytes[12] << 8) | bytes[13]);
  if (ether_type != kEtherType) {
    return absl::InvalidArgumentError(absl::StrCat("frame: EtherType 0x",
                                                   absl::Hex(ether_type, absl::kZeroPad4),
                                                   " is not EtherCAT (0x88a4)"));
  }
  const std::uint16_t header = GetU16(bytes.data() + 14);
  const std::size_t ecat_len = header & kLenMask;
  const unsigned type = header >> 12;
  if (type != kTypeCommands) {
    return absl::InvalidArgumentError(
        absl::StrCat("frame: EtherCAT type ", type, " is not 1 (commands)"));
  }
  if (first + ecat_len > bytes.size()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "frame: EtherCAT length ", ecat_len, " runs past the frame's ", bytes.size(), " bytes"));
  }
  if (ecat_len < kDatagramHeaderBytes + kWkcBytes) {
    return absl::InvalidArgumentError(
        absl::StrCat("frame: EtherCAT length ", ecat_len, " is too short for one datagram"));
  }
  std::copy(bytes.begin(), bytes.begin() + 6, out.destination.begin());
  std::copy(bytes.begin() + 6, bytes.begin() + 12, out.source.begin());
  std::size_t n = 0;
  std::size_t off = first;
  const std::size_t end = first + ecat_len;
  while (true) {
    if (off + kDatagramHeaderBytes + kWkcBytes > end) {
      return absl::InvalidArgumentError(
          absl::StrCat("frame: datagram ", n, " header runs past the EtherCAT length"));
    }
    const std::uint8_t* q = bytes.data() + off;
    if (q[0] > static_cast<std::uint8_t>(Command::kFrmw)) {
      return absl::InvalidArgumentError(
          absl::StrCat("frame: datagram ", n, " has unknown command code ", q[0]));
    }
    const std::uint16_t len_field = GetU16(q + 6);
    const std::size_t len = len_field & kLenMask;
    if (off + kDatagramHeaderBytes + len + kWkcBytes > end) {
      return absl::InvalidArgumentError(absl::StrCat("frame: datagram ", n, " declares ", len,
                                                     " data bytes, past the EtherCAT length"));
    }
    if (n >= out.datagrams.size()) out.datagrams.emplace_back();
    Datagram& d = out.datagrams[n];
    d.command = static_cast<Command>(q[0]);
    d.index = q[1];
    d.address = GetU32(q + 2);
    d.circulating = (len_field & kCirculatingBit) != 0;
    d.irq = GetU16(q + 8);
    d.data.assign(q + kDatagramHeaderBytes, q + kDatagramHeaderBytes + len);
    d.wkc = GetU16(q + kDatagramHeaderBytes + len);
    off += kDatagramHeaderBytes + len + kWkcBytes;
    ++n;
    const bool more = (len_field & kMoreBit) != 0;
    if (!more) {
      if (off != end) {
        return absl::InvalidArgumentError(absl::StrCat("frame: last datagram ends at byte ",
                                                       off - first, " but the EtherCAT length is ",
                                                       ecat_len));
      }
      break;
    }
    if (off >= end) {
      return absl::InvalidArgumentError(
          absl::StrCat("frame: datagram ", n - 1, " says more follow, but the frame ends"));
    }
  }
  out.datagrams.resize(n);
  return absl::OkStatus();
}

absl::StatusOr<Frame> DecodeFrame(std::span<const std::uint8_t> bytes) {
  Frame f;
  absl::Status s = DecodeFrameInto(bytes, f);
  if (!s.ok()) return s;
  return f;
}

}  // namespace inkcell::ethercat
