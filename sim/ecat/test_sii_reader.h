// Test-only: reading a simulated slave's whole EEPROM over the bus the way a master does
// (0x0502/0x0504/0x0508, 2 words per read) and the SII configuration CRC of ETG.2010, computed
// bit by bit independently of sii_image.cc. Decoding the words is the master's parser's job
// (services/motion/ethercat/sii.h).
//
//   std::vector<std::uint16_t> w = ReadOverBus(bus, 0x1001, 256);
//   EXPECT_EQ(w[7] & 0xFF, Crc(w));
#pragma once

#include <cstdint>
#include <vector>

#include "sim/ecat/test_bus.h"

namespace inkcell::ecat_sim::testing {

// CRC-8 per ETG.2010 (x^8 + x^2 + x + 1, preset 0xFF) over bytes 0..13, bit by bit.
inline std::uint8_t Crc(const std::vector<std::uint16_t>& w) {
  unsigned crc = 0xFF;
  for (int i = 0; i < 14; ++i) {
    const unsigned byte = (w[i / 2] >> (8 * (i % 2))) & 0xFF;
    for (int bit = 7; bit >= 0; --bit) {
      const unsigned in = (byte >> bit) & 1u;
      const unsigned top = (crc >> 7) & 1u;
      crc = (crc << 1) & 0xFF;
      if (in ^ top) crc ^= 0x07;
    }
  }
  return static_cast<std::uint8_t>(crc);
}

// Reads the whole EEPROM of the slave at `station` over the bus, 2 words per read.
inline std::vector<std::uint16_t> ReadOverBus(TestBus& bus, std::uint16_t station,
                                              std::size_t words) {
  std::vector<std::uint16_t> w;
  for (std::size_t a = 0; a < words; a += 2) {
    const std::uint32_t v = bus.SiiRead32(station, static_cast<std::uint16_t>(a));
    w.push_back(static_cast<std::uint16_t>(v));
    w.push_back(static_cast<std::uint16_t>(v >> 16));
  }
  return w;
}

}  // namespace inkcell::ecat_sim::testing
