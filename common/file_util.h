// Small file helpers: whole-file reads with a size limit and atomic writes.
#pragma once

#include <cstddef>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace inkcell {

/// Reads a whole regular file. The file is opened once, without blocking, and its type checked
/// on the open descriptor before any read, so a FIFO, a device (/dev/zero) or a directory is
/// refused (INVALID_ARGUMENT) instead of stalling or filling memory. NOT_FOUND if it does not
/// exist, PERMISSION_DENIED if it is not readable, INVALID_ARGUMENT if larger than `max_bytes`.
/// Messages quote the path (capped, see client_text.h), never the file's content.
absl::StatusOr<std::string> ReadFileToString(const std::string& path,
                                             std::size_t max_bytes = std::size_t{4} << 30);

/// A whole file's bytes in a buffer that was never zeroed (a 6 MB scan's zeroing cost as much
/// as its read).
struct FileBytes {
  std::unique_ptr<char[]> data;
  std::size_t size = 0;
  absl::string_view view() const { return absl::string_view(data.get(), size); }
};

/// ReadFileToString into FileBytes: the same checks and errors.
absl::StatusOr<FileBytes> ReadFileBytes(const std::string& path,
                                        std::size_t max_bytes = std::size_t{4} << 30);

/// Reads the whole of an open regular file from its start (`what` names it in errors). For
/// descriptors opened with O_NONBLOCK: refuses anything but a regular file before reading.
absl::StatusOr<std::string> ReadRegularFile(int fd, absl::string_view what, std::size_t max_bytes);

/// OK if `fd` is a regular file; otherwise INVALID_ARGUMENT naming what it is ("a FIFO", ...).
absl::Status RequireRegularFile(int fd, absl::string_view what);

/// The absl::Status for an errno value: NOT_FOUND (ENOENT, ENOTDIR), PERMISSION_DENIED (EACCES,
/// EPERM, EROFS), RESOURCE_EXHAUSTED (ENOSPC, EDQUOT), INVALID_ARGUMENT (ENAMETOOLONG, ELOOP,
/// EISDIR), INTERNAL otherwise; the message is "`what`: strerror".
absl::Status ErrnoToStatus(int err, absl::string_view what);

/// Writes `content` to `path` through a temporary file in the same directory and a rename, so
/// readers see either the old file or the whole new one, never a partial write (the data is on
/// disk before the rename). NOT_FOUND when the directory does not exist, PERMISSION_DENIED when
/// it is not writable, RESOURCE_EXHAUSTED when the disk is full.
absl::Status WriteFileAtomic(const std::string& path, absl::string_view content);

/// WriteFileAtomic for the name `base` (no '/') in the open directory `dir_fd`: the temporary
/// file is created beside it (O_EXCL, O_NOFOLLOW, a short name that fits NAME_MAX), written,
/// flushed to disk and renamed onto `base`, so a symlink or FIFO at the name is replaced, never
/// followed; on failure it is removed. `what` names the file in errors ("<what>: cannot write").
/// FileRoot::WriteFileAtomic uses it with the directory it resolved beneath its root.
absl::Status WriteFileAtomicAt(int dir_fd, const std::string& base, absl::string_view content,
                               absl::string_view what);

/// A new name for a temporary file beside the one being written: ".inkcell-tmp-PID-N", unique
/// per process and call. WriteFileAtomic uses it; so does a writer that finishes its file another
/// way (link(2), to refuse replacing one), so that RemoveStaleTemporaries knows every kind.
std::string TemporaryFileName();

/// Removes from `dir` (not below it) the temporary files of TemporaryFileName whose writing
/// process is gone: a crash between creating one and renaming it leaves it behind, and a reader
/// of the directory must not take it for a file of its own. A live process's are kept. Returns
/// how many it removed (0 when `dir` cannot be read).
int RemoveStaleTemporaries(const std::string& dir);

}  // namespace inkcell
