// Fuzzes the SII EEPROM decoder (services/motion/ethercat/sii.h) the master runs on what every
// slave's EEPROM says: the input's bytes are the EEPROM words (little-endian pairs). ParseSii
// and SiiChainEnd must never read outside the words, and what ParseSii returns must be
// consistent with them.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "services/motion/ethercat/sii.h"

namespace ec = inkcell::ethercat;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::vector<std::uint16_t> words(size / 2);
  for (std::size_t i = 0; i < words.size(); ++i) {
    words[i] = static_cast<std::uint16_t>(data[2 * i] | (data[2 * i + 1] << 8));
  }
  (void)ec::SiiChainEnd(words, words.size());
  (void)ec::SiiChainEnd(words, 4096);
  absl::StatusOr<ec::SiiInfo> s = ec::ParseSii(words);
  if (!s.ok()) return 0;
  // Nothing decoded can be larger than the words it came from.
  std::size_t bytes = 0;
  for (const std::string& t : s->strings) bytes += 1 + t.size();
  if (bytes > 2 * words.size()) std::abort();
  if (8 * s->sync_managers.size() > 2 * words.size()) std::abort();
  for (std::size_t i = 0; i < s->sync_managers.size(); ++i) {
    if (s->sync_managers[i].index != static_cast<int>(i)) std::abort();
  }
  for (const auto* list : {&s->rx_pdos, &s->tx_pdos}) {
    for (const ec::SiiPdo& p : *list) {
      if (p.entries.size() > 255 || p.bits() > 255u * 255u) std::abort();
      (void)s->PdoBits(true, p.sm);
    }
  }
  (void)s->FindSm(ec::SiiSmType::kOutputs);
  (void)s->FindFmmu(ec::SiiFmmuUse::kInputs);
  return 0;
}
