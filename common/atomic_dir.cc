#include "common/atomic_dir.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <filesystem>
#include <system_error>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "common/unique_fd.h"

namespace inkcell {
namespace {

namespace fs = std::filesystem;

// fsync of one file or directory by path; `what` names it in errors.
absl::Status SyncPath(const std::string& path, int flags) {
  UniqueFd fd(::open(path.c_str(), flags | O_RDONLY | O_CLOEXEC | O_NOFOLLOW));
  if (!fd.valid()) return ErrnoToStatus(errno, absl::StrCat("cannot open ", path, " to flush it"));
  if (::fsync(fd.get()) != 0) return ErrnoToStatus(errno, absl::StrCat("cannot flush ", path));
  return absl::OkStatus();
}

// Every regular file and directory beneath `dir`, then `dir` itself.
absl::Status SyncTree(const std::string& dir) {
  std::error_code ec;
  for (fs::recursive_directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const fs::file_status st = it->symlink_status(ec);
    if (ec) break;
    if (fs::is_regular_file(st)) {
      if (absl::Status s = SyncPath(it->path().string(), 0); !s.ok()) return s;
    } else if (fs::is_directory(st)) {
      if (absl::Status s = SyncPath(it->path().string(), O_DIRECTORY); !s.ok()) return s;
    }
  }
  if (ec) return ErrnoToStatus(ec.value(), absl::StrCat("cannot list ", dir));
  return SyncPath(dir, O_DIRECTORY);
}

// rename(2) that fails with EEXIST instead of replacing an (empty) existing directory. Where the
// filesystem lacks RENAME_NOREPLACE, a plain rename, which still refuses a non-empty target.
int RenameNoReplace(const std::string& from, const std::string& to) {
  if (::renameat2(AT_FDCWD, from.c_str(), AT_FDCWD, to.c_str(), RENAME_NOREPLACE) == 0) return 0;
  if (errno != EINVAL && errno != ENOSYS) return -1;
  std::error_code ec;
  if (fs::exists(fs::symlink_status(to, ec))) {
    errno = EEXIST;
    return -1;
  }
  return std::rename(from.c_str(), to.c_str());
}

}  // namespace

bool IsPublishTempName(absl::string_view name) {
  return absl::StartsWith(name, kPublishTempPrefix);
}

absl::StatusOr<Published> PublishDirectory(
    const std::string& parent, const std::string& name,
    const std::function<absl::Status(const std::string& tmp_dir)>& fill, PublishOptions options) {
  if (name.empty() || name == "." || name == ".." || name.find('/') != std::string::npos ||
      IsPublishTempName(name)) {
    return absl::InvalidArgumentError(
        absl::StrCat("cannot publish '", name, "' in ", parent, ": not a plain directory name"));
  }
  const std::string target = absl::StrCat(parent, "/", name);
  // Unique per process and call, so concurrent writers of the same name never share one.
  static std::atomic<unsigned> counter{0};
  const std::string tmp = absl::StrCat(parent, "/", kPublishTempPrefix, name, "-", ::getpid(), "-",
                                       counter.fetch_add(1));
  if (::mkdir(tmp.c_str(), 0755) != 0) {
    return ErrnoToStatus(errno, absl::StrCat("cannot create ", tmp));
  }
  auto discard = [&](absl::Status s) -> absl::Status {
    std::error_code ec;
    fs::remove_all(tmp, ec);
    return s;
  };
  if (absl::Status s = fill(tmp); !s.ok()) return discard(std::move(s));
  if (absl::Status s = SyncTree(tmp); !s.ok()) return discard(std::move(s));

  Published result = Published::kCreated;
  if (RenameNoReplace(tmp, target) != 0) {
    const int err = errno;
    if (err != EEXIST && err != ENOTEMPTY) {
      return discard(ErrnoToStatus(err, absl::StrCat("cannot rename into ", target)));
    }
    if (!options.replace) {
      (void)discard(absl::OkStatus());
      return Published::kExisting;
    }
    // The old directory moves to the temporary name and is removed from there.
    if (::renameat2(AT_FDCWD, tmp.c_str(), AT_FDCWD, target.c_str(), RENAME_EXCHANGE) != 0) {
      return discard(ErrnoToStatus(errno, absl::StrCat("cannot replace ", target)));
    }
    (void)discard(absl::OkStatus());
    result = Published::kReplaced;
  }
  // The rename itself is durable once the parent directory is.
  if (absl::Status s = SyncPath(parent, O_DIRECTORY); !s.ok()) return s;
  return result;
}

}  // namespace inkcell
