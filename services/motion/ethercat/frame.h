// The EtherCAT frame codec: Ethernet header (EtherType 0x88A4), EtherCAT header and a chain of
// datagrams, each with its command, index, address, data and working counter. Encoding pads to
// the Ethernet minimum; decoding checks every length and refuses malformed frames with
// INVALID_ARGUMENT naming what is wrong. Used by the master and by the slave simulator.
//
//   Frame f;
//   Datagram& d = f.datagrams.emplace_back();
//   d.command = Command::kBrd;  d.SetPhysical(0, reg::kType);  d.data.resize(2);
//   absl::StatusOr<std::vector<std::uint8_t>> bytes = EncodeFrame(f);
//   absl::StatusOr<Frame> back = DecodeFrame(*bytes);
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "services/motion/ethercat/registers.h"

namespace inkcell::ethercat {

using MacAddress = std::array<std::uint8_t, 6>;
/// Broadcast destination used by the master (slaves forward every frame regardless).
inline constexpr MacAddress kBroadcastMac = {0xff, 0xff, 0xff, 0xff, 0xff, 0xff};
/// Source address the master puts in its frames (a locally administered address).
inline constexpr MacAddress kMasterMac = {0x02, 0x00, 0x00, 0x00, 0x00, 0x01};

/// One datagram. `address` is the 32-bit address field: for auto-increment, configured and
/// broadcast commands the low 16 bits are ADP (position / station address) and the high 16 bits
/// ADO (register offset); for logical commands it is the 32-bit logical address.
struct Datagram {
  Command command = Command::kNop;
  std::uint8_t index = 0;  ///< echoed by the slaves; the master matches replies by it
  std::uint32_t address = 0;
  bool circulating = false;  ///< len bit 14
  std::uint16_t irq = 0;
  std::vector<std::uint8_t> data;
  std::uint16_t wkc = 0;  ///< working counter

  std::uint16_t adp() const { return static_cast<std::uint16_t>(address & 0xffff); }
  std::uint16_t ado() const { return static_cast<std::uint16_t>(address >> 16); }
  void SetPhysical(std::uint16_t adp, std::uint16_t ado) {
    address = static_cast<std::uint32_t>(adp) | (static_cast<std::uint32_t>(ado) << 16);
  }
};

struct Frame {
  MacAddress destination = kBroadcastMac;
  MacAddress source = kMasterMac;
  std::vector<Datagram> datagrams;
};

/// Bytes of the frame on the wire before padding: Ethernet + EtherCAT headers and all datagrams.
std::size_t EncodedSize(const Frame& frame);

/// Encodes the frame, padded with zeros to 60 bytes. The "more follows" bit is set on every
/// datagram but the last. INVALID_ARGUMENT for no datagrams, a datagram longer than 2047 bytes
/// or a frame over 1514 bytes.
absl::StatusOr<std::vector<std::uint8_t>> EncodeFrame(const Frame& frame);
/// As EncodeFrame, into `out` (resized; its capacity is reused, so a cyclic caller does not
/// allocate once warmed up).
absl::Status EncodeFrameInto(const Frame& frame, std::vector<std::uint8_t>& out);

/// Decodes a frame. INVALID_ARGUMENT for: fewer than 16 bytes, another EtherType, an EtherCAT
/// type other than 1 (commands), a header length beyond the frame or too short for one datagram,
/// a datagram that overruns the header length, a "more follows" bit that disagrees with the
/// remaining length, or an unknown command code. Padding after the datagrams is ignored.
absl::StatusOr<Frame> DecodeFrame(std::span<const std::uint8_t> bytes);
/// As DecodeFrame, into `out` (its vectors' capacity is reused).
absl::Status DecodeFrameInto(std::span<const std::uint8_t> bytes, Frame& out);

/// Little-endian helpers for register and process-data payloads.
inline void PutU16(std::uint8_t* p, std::uint16_t v) {
  p[0] = static_cast<std::uint8_t>(v);
  p[1] = static_cast<std::uint8_t>(v >> 8);
}
inline void PutU32(std::uint8_t* p, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}
inline void PutU64(std::uint8_t* p, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}
inline std::uint16_t GetU16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
inline std::uint32_t GetU32(const std::uint8_t* p) {
  std::uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}
inline std::uint64_t GetU64(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

}  // namespace inkcell::ethercat
