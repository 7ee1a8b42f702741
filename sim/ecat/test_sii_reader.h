// Test-only: a small SII reader written from ETG.2010 independently of sii_image.cc, for tests
// that check the simulated EEPROM the way a master reads it: the 64-word header, the category
// chain (type, size in words, data) up to the end marker 0xFFFF, the strings table, PDO entries
// and the configuration CRC. Word addresses, sizes in bytes/bits as the spec has them.
//
//   ParsedSii p = Parse(ReadOverBus(bus, 0x1001, 256));
//   const Category* sm = p.Find(41);   // SyncM: 8 bytes per sync manager
#pragma once

#include <cstdint>
#include <string>
#include <tuple>
#include <vector>

#include "sim/ecat/test_bus.h"

namespace inkcell::ecat_sim::testing {

struct Category {
  std::uint16_t type = 0;
  std::vector<std::uint8_t> data;  // word size × 2 bytes
};
struct ParsedSii {
  std::vector<std::uint16_t> header;  // words 0x00..0x3F
  std::vector<Category> categories;   // in EEPROM order, without the end marker
  bool ended = false;                 // 0xFFFF found
  const Category* Find(std::uint16_t type) const {
    for (const Category& c : categories) {
      if (c.type == type) return &c;
    }
    return nullptr;
  }
};

inline ParsedSii Parse(const std::vector<std::uint16_t>& w) {
  ParsedSii p;
  p.header.assign(w.begin(), w.begin() + 0x40);
  std::size_t at = 0x40;
  while (at < w.size()) {
    const std::uint16_t type = w[at];
    if (type == 0xFFFF) {
      p.ended = true;
      break;
    }
    const std::size_t words = w.at(at + 1);
    Category c;
    c.type = type;
    for (std::size_t i = 0; i < words; ++i) {
      c.data.push_back(static_cast<std::uint8_t>(w.at(at + 2 + i)));
      c.data.push_back(static_cast<std::uint8_t>(w.at(at + 2 + i) >> 8));
    }
    p.categories.push_back(std::move(c));
    at += 2 + words;
  }
  return p;
}

inline std::uint16_t Le16(const std::vector<std::uint8_t>& b, std::size_t at) {
  return static_cast<std::uint16_t>(b.at(at) | (b.at(at + 1) << 8));
}
inline std::uint32_t Le32(const std::vector<std::uint8_t>& b, std::size_t at) {
  return Le16(b, at) | (static_cast<std::uint32_t>(Le16(b, at + 2)) << 16);
}

inline std::vector<std::string> Strings(const Category& c) {
  std::vector<std::string> s;
  std::size_t at = 1;
  for (int i = 0; i < c.data.at(0); ++i) {
    const std::size_t n = c.data.at(at);
    s.emplace_back(c.data.begin() + static_cast<long>(at) + 1,
                   c.data.begin() + static_cast<long>(at + 1 + n));
    at += 1 + n;
  }
  return s;
}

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

struct Pdo {
  std::uint16_t index;
  int entries;
  int sm;
  std::string name;
  std::uint16_t flags;
  std::vector<std::tuple<std::uint16_t, int, std::string, int, int>>
      e;  // idx, sub, name, type, bits
};
inline std::vector<Pdo> Pdos(const Category& c, const std::vector<std::string>& str) {
  auto name = [&](int i) {
    return i == 0 ? std::string() : str.at(static_cast<std::size_t>(i - 1));
  };
  std::vector<Pdo> out;
  std::size_t at = 0;
  while (at + 8 <= c.data.size()) {
    Pdo p{Le16(c.data, at),     c.data[at + 2],       c.data[at + 3],
          name(c.data[at + 5]), Le16(c.data, at + 6), {}};
    at += 8;
    for (int i = 0; i < p.entries; ++i, at += 8) {
      p.e.emplace_back(Le16(c.data, at), c.data[at + 2], name(c.data[at + 3]), c.data[at + 4],
                       c.data[at + 5]);
    }
    out.push_back(std::move(p));
  }
  return out;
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
