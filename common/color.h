// The 8-bit colour type shared by point clouds (per-point colour) and images.
#pragma once

#include <cstdint>

namespace inkcell {

/// An 8-bit sRGB colour.
struct Rgb {
  std::uint8_t r = 0, g = 0, b = 0;
  friend bool operator==(const Rgb& a, const Rgb& b) = default;
};

}  // namespace inkcell
