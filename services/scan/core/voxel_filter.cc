#include "services/scan/core/voxel_filter.h"

#include <cmath>
#include <cstdint>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"

namespace inkcell::scan {

absl::Status VoxelOptions::Validate() const {
  if (!std::isfinite(leaf_mm) || leaf_mm <= 0.0 || leaf_mm > 100.0) {
    return absl::InvalidArgumentError(
        absl::StrCat("voxel leaf_mm must be in (0, 100] mm, got ", leaf_mm));
  }
  return absl::OkStatus();
}

std::vector<Eigen::Vector3f> VoxelDownsample(const std::vector<Eigen::Vector3f>& points,
                                             const VoxelOptions& options) {
  struct Acc {
    double x = 0, y = 0, z = 0;
    std::uint32_t n = 0;
  };
  const double inv = 1.0 / options.leaf_mm;
  absl::flat_hash_map<std::uint64_t, std::uint32_t> slot;
  slot.reserve(points.size() / 4 + 16);
  std::vector<Acc> acc;
  acc.reserve(points.size() / 4 + 16);
  constexpr std::int64_t kOff = 1 << 20;
  constexpr std::uint64_t kMask = (1u << 21) - 1;
  for (const Eigen::Vector3f& p : points) {
    const std::int64_t ix = static_cast<std::int64_t>(std::floor(p.x() * inv)) + kOff;
    const std::int64_t iy = static_cast<std::int64_t>(std::floor(p.y() * inv)) + kOff;
    const std::int64_t iz = static_cast<std::int64_t>(std::floor(p.z() * inv)) + kOff;
    const std::uint64_t key = ((static_cast<std::uint64_t>(ix) & kMask) << 42) |
                              ((static_cast<std::uint64_t>(iy) & kMask) << 21) |
                              (static_cast<std::uint64_t>(iz) & kMask);
    auto [it, inserted] = slot.try_emplace(key, static_cast<std::uint32_t>(acc.size()));
    if (inserted) acc.emplace_back();
    Acc& a = acc[it->second];
    a.x += p.x();
    a.y += p.y();
    a.z += p.z();
    ++a.n;
  }
  std::vector<Eigen::Vector3f> out;
  out.reserve(acc.size());
  for (const Acc& a : acc) {
    out.emplace_back(static_cast<float>(a.x / a.n), static_cast<float>(a.y / a.n),
                     static_cast<float>(a.z / a.n));
  }
  return out;
}

}  // namespace inkcell::scan
