// WritePly: a binary little-endian PLY of a cloud (colours and labels when it has them),
// published atomically.
#include <bit>
#include <cstdint>
#include <cstring>
#include <string>

#include "absl/strings/str_cat.h"
#include "common/cloud_io.h"
#include "common/cloud_io_internal.h"
#include "common/file_util.h"

namespace inkcell {

absl::Status WritePly(const std::string& path, const PointCloud& cloud,
                      const PlyWriteOptions& options) {
  const std::size_t n = cloud.size();
  if (!cloud.colors.empty() && cloud.colors.size() != n) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": cloud has ", cloud.colors.size(), " colours for ", n, " points"));
  }
  if (!cloud.labels.empty() && cloud.labels.size() != n) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": cloud has ", cloud.labels.size(), " labels for ", n, " points"));
  }
  const bool colors = options.write_colors && cloud.has_colors();
  const bool labels = options.write_labels && cloud.has_labels();
  std::string out =
      absl::StrCat("ply\nformat binary_little_endian 1.0\ncomment inkcell\n", "element vertex ", n,
                   "\nproperty float x\nproperty float y\nproperty float z\n");
  if (colors) out += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (labels) out += "property int label\n";
  out += "end_header\n";
  const std::size_t stride = 12 + (colors ? 3 : 0) + (labels ? 4 : 0);
  const std::size_t header = out.size();
  out.resize(header + n * stride);
  char* p = out.data() + header;
  const bool swap = cloud_io_internal::HostIsBigEndian();
  auto put32 = [&](std::uint32_t u) {
    if (swap) u = __builtin_bswap32(u);
    std::memcpy(p, &u, 4);
    p += 4;
  };
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f& q = cloud.points[i];
    put32(std::bit_cast<std::uint32_t>(q.x()));
    put32(std::bit_cast<std::uint32_t>(q.y()));
    put32(std::bit_cast<std::uint32_t>(q.z()));
    if (colors) {
      p[0] = cloud.colors[i].r;
      p[1] = cloud.colors[i].g;
      p[2] = cloud.colors[i].b;
      p += 3;
    }
    if (labels) put32(std::bit_cast<std::uint32_t>(cloud.labels[i]));
  }
  return WriteFileAtomic(path, out);
}

}  // namespace inkcell
