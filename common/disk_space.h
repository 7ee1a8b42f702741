// Free space of the file system a directory lives on, a floor below which a daemon says it is
// not serving, and a file whose space is reserved before the work that fills it begins.
//
// A stage that must not start what it cannot record (the motion stage inks a ball only when its
// feedback can be written) reserves the space first, then writes into the reservation:
//
//   INKCELL_ASSIGN_OR_RETURN(ReservedFile f, ReservedFile::Create(dir, "feedback.csv", 2 << 20));
//   // RESOURCE_EXHAUSTED "DIR: cannot reserve 2097152 bytes: No space left on device": refuse
//   ... run the motion ...
//   for (...) INKCELL_RETURN_IF_ERROR(f.Append(rows_text));  // streamed, a piece at a time
//   INKCELL_RETURN_IF_ERROR(f.Commit());   // DIR/feedback.csv whole, or the old file
//
//   INKCELL_ASSIGN_OR_RETURN(DiskSpace d, QueryDiskSpace("/var/lib/inkcell"));
//   if (d.free_bytes < floor) ...;   // or BelowFreeFloor(dir, floor) for a message
//
// Sizes in bytes. Free space is what an unprivileged writer may still use (statvfs f_bavail).
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/unique_fd.h"

namespace inkcell {

/// The floor daemons use unless configured (--min-free-bytes): about 40 balls' artifacts.
inline constexpr std::uint64_t kDefaultMinFreeBytes = std::uint64_t{1} << 30;

struct DiskSpace {
  std::uint64_t free_bytes = 0;   ///< available to unprivileged writers
  std::uint64_t total_bytes = 0;  ///< size of the file system
};

/// statvfs of `dir`. The errno's code (ErrnoToStatus) naming the directory when it fails.
absl::StatusOr<DiskSpace> QueryDiskSpace(const std::string& dir);

/// A message "DIR: N bytes free, below the floor of M" when `dir`'s file system has less than
/// `min_free_bytes` free (or cannot be queried: then the query's error); nullopt when above.
std::optional<std::string> BelowFreeFloor(const std::string& dir, std::uint64_t min_free_bytes);

/// A file under construction whose blocks are allocated up front (posix_fallocate): writing up
/// to the reserved size cannot fail for want of space. Append writes content over the
/// reservation piece by piece (a large record is streamed, never held whole in memory); Commit
/// cuts the file to what was appended, flushes it and renames it onto the final name; destroying
/// an uncommitted ReservedFile removes it. Move-only.
class ReservedFile {
 public:
  /// Creates DIR/.inkcell-reserve-PID-N and allocates `bytes` for it. RESOURCE_EXHAUSTED naming
  /// DIR when the file system cannot hold them (nothing is left behind); otherwise the errno's
  /// code naming DIR. `name` is the final name in DIR (no '/').
  static absl::StatusOr<ReservedFile> Create(const std::string& dir, const std::string& name,
                                             std::uint64_t bytes);
  ReservedFile(ReservedFile&& other) noexcept;
  ReservedFile& operator=(ReservedFile&& other) noexcept;
  ~ReservedFile();

  /// DIR/NAME, the path Commit writes.
  std::string path() const { return dir_ + "/" + name_; }
  std::uint64_t reserved_bytes() const { return reserved_; }

  /// Writes `chunk` after what was appended before (beyond the reservation is allowed, the
  /// excess may then fail with RESOURCE_EXHAUSTED naming DIR). On failure the reservation is
  /// removed and later calls are FAILED_PRECONDITION.
  absl::Status Append(absl::string_view chunk);

  /// Truncates to what was appended, fdatasync, renames onto DIR/NAME. Once only:
  /// FAILED_PRECONDITION afterwards. On failure the reservation is removed.
  absl::Status Commit();

  /// Append(content), then Commit().
  absl::Status Commit(absl::string_view content);

 private:
  ReservedFile() = default;
  void Discard();
  std::string dir_, name_, tmp_;
  UniqueFd dir_fd_, fd_;
  std::uint64_t reserved_ = 0;
  std::uint64_t written_ = 0;  // bytes appended so far
};

}  // namespace inkcell
