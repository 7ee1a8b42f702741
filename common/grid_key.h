// Packing of integer grid cells into one 64-bit hash key, shared by every grid in the project
// (spatial index, voxel grid, cell sets): 21 bits per axis, offset so negative cells work, which
// covers ±1 048 576 cells per axis (±1.5 km at 1.5 mm cells).
//
//   std::uint64_t k = inkcell::CellKey(p, 1.0f / cell_mm);        // cell holding point p
//   std::uint64_t n = inkcell::CellKey(p, 1.0f / cell_mm, 1, 0, 0);  // its +x neighbour
#pragma once

#include <cmath>
#include <cstdint>

#include "Eigen/Core"

namespace inkcell {

/// Key of the integer cell (x, y, z).
inline std::uint64_t PackCell(std::int64_t x, std::int64_t y, std::int64_t z) {
  constexpr std::int64_t kOff = std::int64_t{1} << 20;
  constexpr std::uint64_t kMask = (std::uint64_t{1} << 21) - 1;
  return ((static_cast<std::uint64_t>(x + kOff) & kMask) << 42) |
         ((static_cast<std::uint64_t>(y + kOff) & kMask) << 21) |
         (static_cast<std::uint64_t>(z + kOff) & kMask);
}

/// floor(v) as an integer, for |v| < 2^63: equal to static_cast<std::int64_t>(std::floor(v)),
/// without the libm call std::floor is on baseline x86-64 (a hot path of every grid).
inline std::int64_t FloorToInt64(double v) {
  const auto t = static_cast<std::int64_t>(v);  // truncates towards zero
  return t - (static_cast<double>(t) > v ? 1 : 0);
}

/// Key of the cell (edge 1 / inv_cell) holding p, shifted by (dx, dy, dz) cells. The cell index
/// is floor(coordinate · inv_cell), computed in double.
inline std::uint64_t CellKey(const Eigen::Vector3f& p, double inv_cell, int dx = 0, int dy = 0,
                             int dz = 0) {
  return PackCell(FloorToInt64(p.x() * inv_cell) + dx, FloorToInt64(p.y() * inv_cell) + dy,
                  FloorToInt64(p.z() * inv_cell) + dz);
}

}  // namespace inkcell
