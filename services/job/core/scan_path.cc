#include "services/job/core/scan_path.h"

#include <optional>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/client_text.h"
#include "common/file_root.h"

namespace inkcell::job {

namespace {

// True when `p` has a ".." component, which a scan path may not have anywhere (FileRoot allows one
// that stays beneath; the job service, which opens nothing, is stricter).
bool HasDotDot(absl::string_view p) {
  for (absl::string_view c : absl::StrSplit(p, '/')) {
    if (c == "..") return true;
  }
  return false;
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
  if (HasDotDot(root)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--scan-root: '", ClientText(root), "' has a '..' component"));
  }
  if (HasDotDot(path)) return Bad(path, "has a '..' component");
  const std::vector<std::string> root_parts = LexicalComponents(root);
  std::vector<std::string> parts;
  if (path[0] == '/') {
    // FileRoot's rule for absolute paths (common/file_root.h); the root itself names no file.
    std::optional<std::vector<std::string>> rest = ComponentsBeneath(path, root);
    if (!rest || rest->empty()) {
      return Bad(path, absl::StrCat("is not beneath the scan root ", ClientText(root),
                                    " (give a path relative to it)"));
    }
    parts = *std::move(rest);
  } else {
    parts = LexicalComponents(path);
  }
  if (parts.empty()) return Bad(path, "names no file beneath the scan root");
  return absl::StrCat("/", absl::StrJoin(root_parts, "/"), root_parts.empty() ? "" : "/",
                      absl::StrJoin(parts, "/"));
}

}  // namespace inkcell::job
