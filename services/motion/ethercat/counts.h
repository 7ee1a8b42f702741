// Joint angles as drive position counts: round to the nearest count and clamp to the drives'
// signed 32-bit position range (0x607A / 0x6064 are I32). rad × counts/rad → counts.
//
//   std::int32_t c = ToCounts(0.5, kDefaultCountsPerRad);   // 83443 (2^20 counts per turn)
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace inkcell::ethercat {

/// The largest position count a drive takes, as a double (2^31 − 1).
inline constexpr double kI32Max = 2147483647.0;

/// round(rad × counts_per_rad), clamped to ±kI32Max.
inline std::int32_t ToCounts(double rad, double counts_per_rad) {
  const double c = std::round(rad * counts_per_rad);
  return static_cast<std::int32_t>(std::clamp(c, -kI32Max, kI32Max));
}

}  // namespace inkcell::ethercat
