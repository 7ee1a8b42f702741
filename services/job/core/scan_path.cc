#include "services/job/core/scan_path.h"

#include <algorithm>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/client_text.h"
#include "common/ids.h"

namespace inkcell::job {

namespace {

// The non-empty, non-"." components of `p`; false when one is "..".
bool Components(absl::string_view p, std::vector<std::string>* out) {
  for (absl::string_view c : absl::StrSplit(p, '/', absl::SkipEmpty())) {
    if (c == ".") continue;
    if (c == "..") return false;
    out->emplace_back(c);
  }
  return true;
}

absl::Status Bad(absl::string_view path, absl::string_view why) {
  return absl::InvalidArgumentError(absl::StrCat("scan_path: '", ClientText(path), "' ", why));
}

}  // namespace

absl::StatusOr<std::string> ConfineScanPath(absl::string_view root, absl::string_view path) {
  if (root.empty() || root[0] != '/') {
    return absl::InvalidArgumentError(
        absl::StrCat("--scan-root: '", ClientText(root), "' is not an absolute directory"));
  }
  if (path.empty()) return absl::InvalidArgumentError("scan_path: empty");
  if (path.size() > kMaxScanPathLength) {
    return Bad(path.substr(0, 64),
               absl::StrCat("is longer than ", kMaxScanPathLength, " bytes (", path.size(), ")"));
  }
  for (char c : path) {
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7F) {
      return Bad(path, "has a control character");
    }
  }
  std::vector<std::string> root_parts, parts;
  if (!Components(root, &root_parts)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--scan-root: '", ClientText(root), "' has a '..' component"));
  }
  if (!Components(path, &parts)) return Bad(path, "has a '..' component");
  if (path[0] == '/') {
    const bool beneath = parts.size() > root_parts.size() &&
                         std::equal(root_parts.begin(), root_parts.end(), parts.begin());
    if (!beneath) {
      return Bad(path, absl::StrCat("is not beneath the scan root ", ClientText(root),
                                    " (give a path relative to it)"));
    }
    parts.erase(parts.begin(), parts.begin() + static_cast<std::ptrdiff_t>(root_parts.size()));
  }
  if (parts.empty()) return Bad(path, "names no file beneath the scan root");
  return absl::StrCat("/", absl::StrJoin(root_parts, "/"), root_parts.empty() ? "" : "/",
                      absl::StrJoin(parts, "/"));
}

}  // namespace inkcell::job
