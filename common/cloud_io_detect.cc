// Format detection for CloudFormat::kAuto: content first (PLY magic, PCD header lines), then
// the extension of the name, then XYZ text unless the content is binary.
#include <algorithm>
#include <string>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "common/cloud_io_internal.h"

namespace inkcell::cloud_io_internal {
namespace {

bool LooksLikePcd(absl::string_view bytes) {
  LineCursor cur(bytes, 0, 0);
  absl::string_view line;
  for (int i = 0; i < 64 && cur.Next(&line); ++i) {
    const absl::string_view s = absl::StripLeadingAsciiWhitespace(line);
    if (s.empty()) continue;
    if (absl::StartsWith(s, "# .PCD")) return true;
    if (s[0] == '#') continue;
    return absl::StartsWith(s, "VERSION") || absl::StartsWith(s, "FIELDS");
  }
  return false;
}

// Text files have no NUL and few control bytes; a scan of the first 4 KiB is enough to tell.
bool LooksBinary(absl::string_view bytes) {
  const absl::string_view head = bytes.substr(0, 4096);
  return std::any_of(head.begin(), head.end(), [](char c) {
    const auto u = static_cast<unsigned char>(c);
    return u < 0x20 && c != '\n' && c != '\r' && c != '\t' && c != '\f' && c != '\v';
  });
}

}  // namespace

absl::StatusOr<CloudFormat> DetectFormat(absl::string_view bytes, absl::string_view name_hint,
                                         absl::string_view name) {
  if (absl::StartsWith(bytes, "ply") &&
      (bytes.size() == 3 || bytes[3] == '\n' || bytes[3] == '\r' || bytes[3] == ' ')) {
    return CloudFormat::kPly;
  }
  if (LooksLikePcd(bytes)) return CloudFormat::kPcd;
  // Extension of the last path component only ("/data/v1.2/scan" has none).
  const std::size_t slash = name_hint.find_last_of('/');
  const absl::string_view base =
      slash == absl::string_view::npos ? name_hint : name_hint.substr(slash + 1);
  const std::size_t dot = base.find_last_of('.');
  const std::string ext =
      dot == absl::string_view::npos ? std::string() : absl::AsciiStrToLower(base.substr(dot));
  if (ext == ".ply") return CloudFormat::kPly;
  if (ext == ".pcd") return CloudFormat::kPcd;
  if (ext == ".xyz" || ext == ".txt" || ext == ".csv" || ext == ".asc") return CloudFormat::kXyz;
  if (!ext.empty()) {
    return Bad(name, "unknown point cloud format: content is neither PLY nor PCD and extension '",
               ext, "' is not one of .ply .pcd .xyz .txt .csv .asc");
  }
  if (LooksBinary(bytes)) {
    return Bad(name,
               "unknown point cloud format: binary content that is neither PLY nor PCD "
               "(and not XYZ text)");
  }
  return CloudFormat::kXyz;
}

}  // namespace inkcell::cloud_io_internal
