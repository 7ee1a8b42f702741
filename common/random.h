// A small, fast, seeded random generator with platform-independent output (std:: distributions
// differ between standard libraries; these draws do not). Same seed (and stream) ⇒ same sequence
// everywhere.
//
//   inkcell::Rng rng(42);
//   double u = rng.Uniform();            // [0, 1)
//   std::size_t i = rng.Index(n);        // [0, n), unbiased
//   double g = rng.Gaussian();           // N(0, 1)
//   inkcell::Rng noise(42, /*stream=*/3);  // an independent sequence from the same seed
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <numbers>

#include "Eigen/Core"

namespace inkcell {

/// xoshiro256** seeded through splitmix64.
class Rng {
 public:
  /// `stream` selects one of many independent sequences for the same seed (stream 0 is the
  /// default), so one part of a computation can change its draws without moving the others.
  explicit Rng(std::uint64_t seed, std::uint64_t stream = 0) {
    std::uint64_t s = seed ^ (stream * 0xD1B54A32D192ED03ULL);
    for (std::uint64_t& w : s_) w = SplitMix64(s);
  }

  std::uint64_t Next() {
    const std::uint64_t result = Rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = Rotl(s_[3], 45);
    return result;
  }

  /// Uniform in [0, 1) with 53 random bits.
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  /// Uniform in [lo, hi).
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }

  /// Unbiased integer in [0, n); n must be > 0.
  std::uint64_t Index(std::uint64_t n) {
    const std::uint64_t limit = -n % n;  // 2^64 mod n: values below it would bias the modulo
    std::uint64_t x = Next();
    while (x < limit) x = Next();
    return x % n;
  }

  /// Standard normal (Box–Muller, pairs cached).
  double Gaussian() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double u1 = 1.0 - Uniform();  // (0, 1]: log stays finite
    const double a = 2.0 * std::numbers::pi * Uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(a);
    has_spare_ = true;
    return r * std::cos(a);
  }

  /// Uniform on the unit sphere (Archimedes: z uniform, azimuth uniform).
  Eigen::Vector3d UnitVector() {
    const double z = 2.0 * Uniform() - 1.0;
    const double phi = 2.0 * std::numbers::pi * Uniform();
    const double s = std::sqrt(std::max(0.0, 1.0 - z * z));
    return {s * std::cos(phi), s * std::sin(phi), z};
  }

 private:
  static std::uint64_t Rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  static std::uint64_t SplitMix64(std::uint64_t& state) {
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }

  std::array<std::uint64_t, 4> s_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace inkcell
