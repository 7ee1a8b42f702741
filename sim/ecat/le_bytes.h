// Little-endian appends for the simulator's byte images (SII categories, CoE replies): EtherCAT
// puts every multi-byte field least significant byte first.
//
//   std::vector<std::uint8_t> b;
//   AppendLe16(b, 0x1C12);  // b = {0x12, 0x1C}
#pragma once

#include <cstdint>
#include <vector>

namespace inkcell::ecat_sim {

inline void AppendLe16(std::vector<std::uint8_t>& b, std::uint16_t v) {
  b.push_back(static_cast<std::uint8_t>(v));
  b.push_back(static_cast<std::uint8_t>(v >> 8));
}
inline void AppendLe32(std::vector<std::uint8_t>& b, std::uint32_t v) {
  AppendLe16(b, static_cast<std::uint16_t>(v));
  AppendLe16(b, static_cast<std::uint16_t>(v >> 16));
}

}  // namespace inkcell::ecat_sim
