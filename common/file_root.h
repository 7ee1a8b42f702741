// FileRoot: files named by clients, opened beneath one directory and nowhere else.
//
// A daemon that reads or writes paths it is sent (scan files, camera images, overlays, recipes)
// opens them through a FileRoot. Each path is resolved once, by the kernel, relative to a
// descriptor of the root (openat2 with RESOLVE_BENEATH | RESOLVE_NO_MAGICLINKS; where the kernel
// lacks openat2, component by component with O_NOFOLLOW, which refuses every symlink). The
// descriptor that resolution returns is the one that is read or written: there is no check by
// name followed by a second open, so swapping a symlink in between cannot redirect the access.
// Files are opened non-blocking and their type is checked on the descriptor before any read, so
// FIFOs, devices and directories are refused rather than waited on.
//
//   INKCELL_ASSIGN_OR_RETURN(FileRoot root, FileRoot::Open("/var/lib/inkcell/files"));
//   INKCELL_ASSIGN_OR_RETURN(std::string bytes, root.ReadFile("file_path", path, 1 << 30));
//   INKCELL_RETURN_IF_ERROR(root.WriteFileAtomic("overlay_path", out_path, png_bytes));
//
// Paths: relative ones are taken beneath the root; absolute ones must start with the root (as
// given or as canonicalised) and are then taken beneath it. ".." may appear only where it stays
// beneath the root. Errors name the field and quote at most 200 characters of the path
// (client_text.h), never file content:
//   INVALID_ARGUMENT   empty path, NUL byte, outside the root, symlink loop, name too long,
//                      not a regular file (FIFO, device, directory, socket), above max_bytes
//   NOT_FOUND          no such file (or directory on the way)
//   PERMISSION_DENIED  not readable / writable by the daemon
#pragma once

#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/unique_fd.h"

namespace inkcell {

/// The components of `path`, lexically: no empty ones, no ".", and ".." taking one back (never
/// above the first). "//a/./b/../c" gives {a, c}. Nothing is opened.
std::vector<std::string> LexicalComponents(absl::string_view path);

/// The components of absolute `path` after `root`, both taken through LexicalComponents and
/// compared component by component ("/srv//files/./a" is beneath "/srv/files" and gives {a}; the
/// root itself gives {}); std::nullopt when `path` is not beneath `root` or `root` is empty.
/// This is FileRoot's rule for absolute paths, for a service that passes a path on instead of
/// opening it (the job service's scan root, services/job/core/scan_path.h).
std::optional<std::vector<std::string>> ComponentsBeneath(absl::string_view path,
                                                          absl::string_view root);

struct FileRootOptions {
  /// Resolve component by component with O_NOFOLLOW even when openat2 is available (tests;
  /// kernels or sandboxes that refuse openat2 get this automatically).
  bool force_component_walk = false;
};

class FileRoot {
 public:
  /// Opens `dir` (which must exist and be a directory) as the root. INVALID_ARGUMENT for an empty
  /// path or a non-directory, NOT_FOUND if missing.
  static absl::StatusOr<FileRoot> Open(const std::string& dir, FileRootOptions options = {});

  /// The root as canonicalised at Open (absolute, no symlinks).
  const std::string& path() const { return canonical_; }
  /// True when resolution uses openat2 (false: the O_NOFOLLOW component walk).
  bool uses_openat2() const { return use_openat2_; }

  /// The path of `path` relative to the root, lexically ("a/b.ply"); INVALID_ARGUMENT if an
  /// absolute path does not start with the root or ".." climbs above it.
  absl::StatusOr<std::string> Relative(absl::string_view field, absl::string_view path) const;

  /// Opens a regular file beneath the root for reading (O_NONBLOCK cleared after the type check).
  absl::StatusOr<UniqueFd> OpenRegularFile(absl::string_view field, absl::string_view path) const;

  /// Reads a whole regular file beneath the root, at most `max_bytes`.
  absl::StatusOr<std::string> ReadFile(absl::string_view field, absl::string_view path,
                                       std::size_t max_bytes) const;

  /// Writes `content` to `path` beneath the root: a new temporary file in the same (existing)
  /// directory, then renameat onto the name, so readers see the old file or the whole new one
  /// and a symlink or FIFO at the name is replaced, never followed. RESOURCE_EXHAUSTED when the
  /// disk is full.
  absl::Status WriteFileAtomic(absl::string_view field, absl::string_view path,
                               absl::string_view content) const;

 private:
  // Resolves `rel` (already relative) beneath the root with `flags`; `what` names it in errors.
  absl::StatusOr<UniqueFd> Resolve(const std::string& rel, int flags,
                                   const std::string& what) const;

  std::shared_ptr<const UniqueFd> dir_;  // shared so a FileRoot is cheap to copy
  std::string given_, canonical_;
  bool use_openat2_ = true;
};

}  // namespace inkcell
