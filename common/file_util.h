// Small file helpers: whole-file reads with a size limit and atomic writes.
#pragma once

#include <cstddef>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace inkcell {

/// Reads a whole file. NOT_FOUND if it cannot be opened; INVALID_ARGUMENT if it is a directory
/// or larger than `max_bytes`.
absl::StatusOr<std::string> ReadFileToString(const std::string& path,
                                             std::size_t max_bytes = std::size_t{4} << 30);

/// Writes `content` to `path` through a temporary file in the same directory and a rename, so
/// readers see either the old file or the whole new one, never a partial write. NOT_FOUND when
/// the directory does not exist, PERMISSION_DENIED when it is not writable, RESOURCE_EXHAUSTED
/// when the disk is full.
absl::Status WriteFileAtomic(const std::string& path, absl::string_view content);

}  // namespace inkcell
