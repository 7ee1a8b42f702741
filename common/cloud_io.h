// Point cloud file readers (PLY, PCD, XYZ text) and a binary PLY writer.
//
// Every reader validates before it allocates: the declared count is checked against the limit and
// against the payload size, so a hostile header cannot make us allocate gigabytes. Errors are
// INVALID_ARGUMENT (malformed content) or NOT_FOUND (missing file) and name what is wrong.
// Units are not interpreted here: values are returned as stored (the scan stage decides units).
//
//   inkcell::CloudReadOptions options;            // auto format, 20 M points, reject NaN
//   inkcell::CloudReadReport report;
//   absl::StatusOr<inkcell::PointCloud> cloud = inkcell::ReadPointCloud("ball.ply", options,
//   &report); if (!cloud.ok()) { std::cerr << cloud.status() << "\n"; return 1; }
//   INKCELL_RETURN_IF_ERROR(inkcell::WritePly("out.ply", *cloud, {}));
#pragma once

#include <cstddef>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/point_cloud.h"

namespace inkcell {

/// File formats. kAuto decides from the content (magic "ply", "# .PCD"/"VERSION"/"FIELDS"
/// header lines) and falls back to the file extension, then to XYZ text.
enum class CloudFormat { kAuto, kPly, kPcd, kXyz };

/// What to do with a point that has a NaN or infinite coordinate.
enum class NonFinitePolicy {
  kReject,  ///< the whole file is refused (INVALID_ARGUMENT naming the first bad point)
  kDrop,    ///< the point is dropped and counted in CloudReadReport::dropped_non_finite
};

/// Options for ReadPointCloud / ParsePointCloud.
struct CloudReadOptions {
  CloudFormat format = CloudFormat::kAuto;
  /// Largest accepted point count (declared or actual). Above it: INVALID_ARGUMENT.
  std::size_t max_points = 20'000'000;
  NonFinitePolicy non_finite = NonFinitePolicy::kReject;
  /// Whether error messages may quote the file's lines and tokens ("got 'plx'"). Off by default:
  /// a daemon must not echo a file's first line to whoever named the file (element and property
  /// names of a recognised PLY/PCD header are still named). Command-line tools reading the
  /// user's own files turn it on.
  bool quote_content = false;
};

/// What a read found, for diagnostics and reports.
struct CloudReadReport {
  CloudFormat format = CloudFormat::kAuto;  ///< the format actually parsed
  std::string encoding;             ///< e.g. "ascii", "binary_little_endian", "binary_compressed"
  std::size_t declared_points = 0;  ///< count announced by the header (XYZ: lines read)
  std::size_t points = 0;           ///< points returned
  std::size_t dropped_non_finite = 0;  ///< points dropped under NonFinitePolicy::kDrop
};

/// Returns the lower-case name of a format ("auto", "ply", "pcd", "xyz").
absl::string_view CloudFormatName(CloudFormat format);

/// Reads a cloud from a file. NOT_FOUND when the file cannot be opened, INVALID_ARGUMENT for any
/// malformed or refused content (unknown format, truncated, count mismatch, too many points,
/// zero points, non-finite values under kReject).
absl::StatusOr<PointCloud> ReadPointCloud(const std::string& path, const CloudReadOptions& options,
                                          CloudReadReport* report = nullptr);

/// Parses a cloud held in memory (e.g. an upload). `name_hint` is used for kAuto's extension
/// fallback and in error messages.
absl::StatusOr<PointCloud> ParsePointCloud(absl::string_view bytes, const CloudReadOptions& options,
                                           absl::string_view name_hint = "",
                                           CloudReadReport* report = nullptr);

/// Options for WritePly.
struct PlyWriteOptions {
  bool write_colors = true;  ///< write red/green/blue uchar properties when the cloud has colours
  bool write_labels = true;  ///< write an int "label" property when the cloud has labels
};

/// Writes a binary little-endian PLY (float x, y, z [+ uchar rgb] [+ int label]). The file is
/// written to a temporary name and renamed, so a failure never leaves a half-written file.
absl::Status WritePly(const std::string& path, const PointCloud& cloud,
                      const PlyWriteOptions& options);

}  // namespace inkcell
