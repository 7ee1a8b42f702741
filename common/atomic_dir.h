// PublishDirectory: a result directory that appears whole or not at all.
//
// A stage that stores a result as several files (scan.json + two PLY files, plan.json + a
// preview) builds them in a temporary directory beside the target, has them flushed to disk, and
// renames the directory into place in one step. A reader that finds PARENT/NAME finds every file;
// a crash or a failure while filling leaves at most a temporary directory, never a partial
// result. Temporary directories are named ".tmp-NAME-PID-N" (IsPublishTempName), so a reader that
// looks a result up by its id never takes one for a result, and a listing can skip them.
//
//   INKCELL_ASSIGN_OR_RETURN(
//       Published p, PublishDirectory(data_dir + "/plans", plan_id, [&](const std::string& tmp) {
//         INKCELL_RETURN_IF_ERROR(WriteFileAtomic(tmp + "/plan.json", text));
//         return WritePng(tmp + "/preview.png", image);
//       }));
//   // p == Published::kExisting: another writer published PLANS/plan_id first; its copy stays.
//
// An existing target is not overwritten (kExisting, the temporary directory removed) unless
// PublishOptions::replace is set; then the two are exchanged in one step and the old one removed.
// Errors: the fill's own status when it fails (nothing is left at the target or beside it);
// INVALID_ARGUMENT for a name that is empty, ".", "..", contains '/' or starts with ".tmp-";
// otherwise the errno's code (ErrnoToStatus) with a message naming the directory.
#pragma once

#include <functional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace inkcell {

struct PublishOptions {
  /// Replace an existing PARENT/NAME (atomically exchanged, then the old one removed) instead of
  /// keeping it.
  bool replace = false;
};

enum class Published {
  kCreated,   // PARENT/NAME did not exist; it is the caller's directory now
  kExisting,  // PARENT/NAME existed and was kept; the caller's directory was removed
  kReplaced,  // PARENT/NAME existed and was replaced (PublishOptions::replace)
};

/// The prefix of every temporary directory PublishDirectory makes.
inline constexpr absl::string_view kPublishTempPrefix = ".tmp-";

/// True for a directory entry name that is a temporary (unpublished) directory.
bool IsPublishTempName(absl::string_view name);

/// Creates PARENT/.tmp-NAME-PID-N (PARENT must exist), calls `fill` with its path, flushes the
/// files in it and the directory itself, and renames it to PARENT/NAME; see above.
absl::StatusOr<Published> PublishDirectory(
    const std::string& parent, const std::string& name,
    const std::function<absl::Status(const std::string& tmp_dir)>& fill,
    PublishOptions options = {});

}  // namespace inkcell
