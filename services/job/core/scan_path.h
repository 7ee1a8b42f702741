// What a job's scan_path may be: a file beneath the job service's scan root (jobd --scan-root),
// never an arbitrary path of the host. The job service does not open the file (the scan service
// reads it, beneath its own file root); it refuses, before any call, a path that names anything
// outside the root, so a client cannot make the cell read /etc/passwd on its behalf.
//
// Accepted: a relative path ("lot-7/B-0042.ply"), taken beneath the root, or an absolute path
// that starts with the root (compared component by component: ComponentsBeneath in
// common/file_root.h, the rule FileRoot applies). Refused (INVALID_ARGUMENT naming scan_path,
// quoting at most 200 characters): empty, longer than 1024 bytes, a NUL or control character, a
// ".." component anywhere, an absolute path outside the root, a path that is the root itself. The
// result is the absolute, lexically normal path ROOT/REL that is stored and sent.
//
//   absl::StatusOr<std::string> p = ConfineScanPath("/data/scans", "lot-7/B-0042.ply");
//   // "/data/scans/lot-7/B-0042.ply"
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace inkcell::job {

inline constexpr std::size_t kMaxScanPathLength = 1024;

/// `root` must be absolute (jobd checks its flag); see above for `path`.
absl::StatusOr<std::string> ConfineScanPath(absl::string_view root, absl::string_view path);

}  // namespace inkcell::job
