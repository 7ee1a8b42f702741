#include "services/scan/core/voxel_filter.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "common/grid_key.h"

namespace inkcell::scan {
namespace {

struct Acc {
  double x = 0, y = 0, z = 0;
  std::uint32_t n = 0;
};

std::vector<Eigen::Vector3f> Centroids(const std::vector<Acc>& acc) {
  std::vector<Eigen::Vector3f> out;
  out.reserve(acc.size());
  for (const Acc& a : acc) {
    out.emplace_back(static_cast<float>(a.x / a.n), static_cast<float>(a.y / a.n),
                     static_cast<float>(a.z / a.n));
  }
  return out;
}

// Bounding boxes of up to 2^24 cells (a ball's box at 1.5 mm is a few million) take the sorted
// path; larger ones (far-flung outliers) a hash map.
constexpr std::size_t kMaxDenseCells = std::size_t{1} << 24;

}  // namespace

absl::Status VoxelOptions::Validate() const {
  if (!std::isfinite(leaf_mm) || leaf_mm <= 0.0 || leaf_mm > 100.0) {
    return absl::InvalidArgumentError(
        absl::StrCat("voxel leaf_mm must be in (0, 100] mm, got ", leaf_mm));
  }
  return absl::OkStatus();
}

std::vector<Eigen::Vector3f> VoxelDownsample(const std::vector<Eigen::Vector3f>& points,
                                             const VoxelOptions& options) {
  if (points.empty()) return {};
  const double inv = 1.0 / options.leaf_mm;
  Eigen::Vector3f lo = points[0], hi = points[0];
  for (const auto& p : points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const double fx = std::floor(lo.x() * inv), fy = std::floor(lo.y() * inv),
               fz = std::floor(lo.z() * inv);
  const double nx = std::floor(hi.x() * inv) - fx + 1, ny = std::floor(hi.y() * inv) - fy + 1,
               nz = std::floor(hi.z() * inv) - fz + 1;
  std::vector<Acc> acc;
  acc.reserve(points.size() / 4 + 16);
  if (nx * ny * nz <= static_cast<double>(kMaxDenseCells)) {
    // Cell index per point; then one stable counting pass that moves (cell, point) records into
    // buckets of the cell index's high bits, and per bucket an accumulation into a table of its
    // low bits (small enough for the cache), emitted in increasing cell order: the voxels in
    // the order, and each one's sum in the order of its points, of a full sort by cell, without
    // a second pass or a gather through indices (the points of a scan may come in any order).
    const auto sx = static_cast<std::int64_t>(nx), sy = static_cast<std::int64_t>(ny),
               sz = static_cast<std::int64_t>(nz);
    const std::size_t n = points.size();
    int bits = 1;
    while (bits < 24 && (std::uint64_t{1} << bits) < static_cast<std::uint64_t>(sx * sy * sz)) {
      ++bits;
    }
    const int low_bits = std::min(bits, 11), high_bits = bits - low_bits;
    const std::uint32_t low_mask = (std::uint32_t{1} << low_bits) - 1;
    struct Record {
      std::uint32_t key;
      float x, y, z;
    };
    // Not zeroed (every entry is written before it is read): zeroing megabytes of fresh pages
    // cost as much as the pass.
    std::unique_ptr<std::uint32_t[]> key(new std::uint32_t[n]);
    std::unique_ptr<Record[]> sorted(new Record[n]);
    std::vector<std::uint32_t> start((std::size_t{1} << high_bits) + 1, 0);
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector3f& p = points[i];
      // p·inv − f ≥ 0 up to rounding, so truncation is floor (std::floor is a libm call on
      // baseline x86-64); the clamp guards both ends of the box against that rounding.
      const auto ix =
          std::clamp<std::int64_t>(static_cast<std::int64_t>(p.x() * inv - fx), 0, sx - 1);
      const auto iy =
          std::clamp<std::int64_t>(static_cast<std::int64_t>(p.y() * inv - fy), 0, sy - 1);
      const auto iz =
          std::clamp<std::int64_t>(static_cast<std::int64_t>(p.z() * inv - fz), 0, sz - 1);
      key[i] = static_cast<std::uint32_t>((iz * sy + iy) * sx + ix);
      ++start[(key[i] >> low_bits) + 1];
    }
    for (std::size_t b = 0; b + 1 < start.size(); ++b) start[b + 1] += start[b];
    {
      std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
      for (std::size_t i = 0; i < n; ++i) {
        const Eigen::Vector3f& p = points[i];
        sorted[fill[key[i] >> low_bits]++] = {key[i], p.x(), p.y(), p.z()};
      }
    }
    key.reset();
    std::vector<Acc> table(std::size_t{1} << low_bits);
    std::vector<std::uint64_t> used(((std::size_t{1} << low_bits) + 63) / 64, 0);
    for (std::size_t b = 0; b + 1 < start.size(); ++b) {
      if (start[b] == start[b + 1]) continue;
      for (std::uint32_t k = start[b]; k < start[b + 1]; ++k) {
        const Record& r = sorted[k];
        const std::uint32_t low = r.key & low_mask;
        Acc& a = table[low];
        a.x += r.x;
        a.y += r.y;
        a.z += r.z;
        ++a.n;
        used[low >> 6] |= std::uint64_t{1} << (low & 63);
      }
      for (std::size_t w = 0; w < used.size(); ++w) {
        for (std::uint64_t m = used[w]; m != 0; m &= m - 1) {
          Acc& a = table[w * 64 + static_cast<std::size_t>(std::countr_zero(m))];
          acc.push_back(a);
          a = Acc{};
        }
        used[w] = 0;
      }
    }
    return Centroids(acc);
  }
  absl::flat_hash_map<std::uint64_t, std::uint32_t> slot;
  slot.reserve(points.size() / 4 + 16);
  for (const Eigen::Vector3f& p : points) {
    const std::uint64_t key = CellKey(p, inv);
    auto [it, inserted] = slot.try_emplace(key, static_cast<std::uint32_t>(acc.size()));
    if (inserted) acc.emplace_back();
    Acc& a = acc[it->second];
    a.x += p.x();
    a.y += p.y();
    a.z += p.z();
    ++a.n;
  }
  return Centroids(acc);
}

}  // namespace inkcell::scan
