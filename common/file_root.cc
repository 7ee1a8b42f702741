#include "common/file_root.h"

#include <fcntl.h>
#include <linux/openat2.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <climits>
#include <cstdlib>
#include <optional>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/client_text.h"
#include "common/file_util.h"

namespace inkcell {

namespace {

int OpenAt2(int dirfd, const char* path, int flags, unsigned long long resolve) {
  struct open_how how {};
  how.flags = static_cast<unsigned long long>(flags);
  how.resolve = resolve;
  return static_cast<int>(::syscall(SYS_openat2, dirfd, path, &how, sizeof(how)));
}

constexpr unsigned long long kBeneath = RESOLVE_BENEATH | RESOLVE_NO_MAGICLINKS;

std::string StripTrailingSlashes(std::string s) {
  while (s.size() > 1 && s.back() == '/') s.pop_back();
  return s;
}

// The rest of absolute `path` after the root `root` (ComponentsBeneath), joined with '/'; false
// when it is not beneath it.
bool StripRoot(absl::string_view path, const std::string& root, std::string* rest) {
  const std::optional<std::vector<std::string>> parts = ComponentsBeneath(path, root);
  if (!parts) return false;
  *rest = absl::StrJoin(*parts, "/");
  return true;
}

}  // namespace

std::vector<std::string> LexicalComponents(absl::string_view path) {
  std::vector<std::string> out;
  for (absl::string_view c : absl::StrSplit(path, '/')) {
    if (c.empty() || c == ".") continue;
    if (c == "..") {
      if (!out.empty()) out.pop_back();
      continue;
    }
    out.emplace_back(c);
  }
  return out;
}

std::optional<std::vector<std::string>> ComponentsBeneath(absl::string_view path,
                                                          absl::string_view root) {
  if (root.empty()) return std::nullopt;
  std::vector<std::string> p = LexicalComponents(path);
  const std::vector<std::string> r = LexicalComponents(root);
  if (p.size() < r.size() || !std::equal(r.begin(), r.end(), p.begin())) return std::nullopt;
  p.erase(p.begin(), p.begin() + static_cast<std::ptrdiff_t>(r.size()));
  return p;
}

absl::StatusOr<FileRoot> FileRoot::Open(const std::string& dir, FileRootOptions options) {
  if (dir.empty()) return absl::InvalidArgumentError("file root: empty path");
  char resolved[PATH_MAX];
  if (::realpath(dir.c_str(), resolved) == nullptr) {
    return ErrnoToStatus(errno, absl::StrCat("file root '", ClientText(dir), "'"));
  }
  UniqueFd fd(::open(resolved, O_PATH | O_DIRECTORY | O_CLOEXEC));
  if (!fd.valid()) {
    if (errno == ENOTDIR) {
      return absl::InvalidArgumentError(
          absl::StrCat("file root '", ClientText(dir), "' is not a directory"));
    }
    return ErrnoToStatus(errno, absl::StrCat("file root '", ClientText(dir), "'"));
  }
  FileRoot root;
  root.given_ = StripTrailingSlashes(dir);
  root.canonical_ = resolved;
  root.use_openat2_ = !options.force_component_walk;
  if (root.use_openat2_) {
    // Kernels before 5.6 lack openat2 (ENOSYS); some container sandboxes refuse it (EPERM).
    UniqueFd probe(OpenAt2(fd.get(), ".", O_PATH | O_CLOEXEC, kBeneath));
    if (!probe.valid()) root.use_openat2_ = false;
  }
  root.dir_ = std::make_shared<const UniqueFd>(std::move(fd));
  return root;
}

absl::StatusOr<std::string> FileRoot::Relative(absl::string_view field,
                                               absl::string_view path) const {
  if (path.empty()) return absl::InvalidArgumentError(absl::StrCat(field, ": empty path"));
  if (path.find('\0') != absl::string_view::npos) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": path contains a NUL byte"));
  }
  std::string stripped;
  absl::string_view rest = path;
  if (path.front() == '/') {
    if (StripRoot(path, canonical_, &stripped) || StripRoot(path, given_, &stripped)) {
      rest = stripped;
    } else {
      return absl::InvalidArgumentError(
          absl::StrCat(field, ": '", ClientText(path), "' is outside the file root ", canonical_));
    }
  }
  // Lexical: "a/../b" is "b" whatever "a" is, and nothing may climb above the root.
  std::vector<absl::string_view> parts;
  for (absl::string_view c : absl::StrSplit(rest, '/')) {
    if (c.empty() || c == ".") continue;
    if (c == "..") {
      if (parts.empty()) {
        return absl::InvalidArgumentError(absl::StrCat(
            field, ": '", ClientText(path), "' climbs above the file root ", canonical_));
      }
      parts.pop_back();
      continue;
    }
    if (c.size() > NAME_MAX) {
      return absl::InvalidArgumentError(absl::StrCat(
          field, ": '", ClientText(path), "' has a component longer than ", NAME_MAX, " bytes"));
    }
    parts.push_back(c);
  }
  if (parts.empty()) return std::string(".");
  std::string rel = absl::StrJoin(parts, "/");
  if (rel.size() >= PATH_MAX) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ": path longer than ", PATH_MAX - 1, " bytes"));
  }
  return rel;
}

absl::StatusOr<UniqueFd> FileRoot::Resolve(const std::string& rel, int flags,
                                           const std::string& what) const {
  const int dir = dir_->get();
  if (use_openat2_) {
    for (int attempt = 0;; ++attempt) {
      UniqueFd fd(OpenAt2(dir, rel.c_str(), flags | O_CLOEXEC, kBeneath));
      if (fd.valid()) return fd;
      const int err = errno;
      // EAGAIN: a rename or mount raced the lookup; the kernel asks for a retry.
      if (err == EAGAIN && attempt < 8) continue;
      if (err == EXDEV) {
        return absl::InvalidArgumentError(
            absl::StrCat(what, " resolves outside the file root ", canonical_));
      }
      if (err == ELOOP) {
        return absl::InvalidArgumentError(
            absl::StrCat(what, ": too many symlinks (a loop) or a /proc magic link"));
      }
      return ErrnoToStatus(err, what);
    }
  }
  // Component walk: every component opened with O_NOFOLLOW from the one before, so no symlink
  // is followed at all (stricter than openat2, which follows symlinks that stay beneath).
  if (rel == ".") {
    UniqueFd fd(::openat(dir, ".", flags | O_CLOEXEC));
    if (!fd.valid()) return ErrnoToStatus(errno, what);
    return fd;
  }
  const std::vector<std::string> parts = absl::StrSplit(rel, '/');
  UniqueFd cur;
  for (std::size_t i = 0; i < parts.size(); ++i) {
    const bool last = i + 1 == parts.size();
    const int from = cur.valid() ? cur.get() : dir;
    const int f =
        last ? (flags | O_NOFOLLOW | O_CLOEXEC) : (O_PATH | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
    UniqueFd next(::openat(from, parts[i].c_str(), f));
    if (!next.valid()) {
      const int err = errno;
      struct stat st {};
      if ((err == ELOOP || err == ENOTDIR) &&
          ::fstatat(from, parts[i].c_str(), &st, AT_SYMLINK_NOFOLLOW) == 0 && S_ISLNK(st.st_mode)) {
        return absl::InvalidArgumentError(
            absl::StrCat(what, ": '", ClientText(parts[i]),
                         "' is a symlink, which this file root does not follow"));
      }
      return ErrnoToStatus(err, what);
    }
    cur = std::move(next);
  }
  return cur;
}

absl::StatusOr<UniqueFd> FileRoot::OpenRegularFile(absl::string_view field,
                                                   absl::string_view path) const {
  absl::StatusOr<std::string> rel = Relative(field, path);
  if (!rel.ok()) return rel.status();
  const std::string what = absl::StrCat(field, ": '", ClientText(path), "'");
  absl::StatusOr<UniqueFd> fd = Resolve(*rel, O_RDONLY | O_NONBLOCK | O_NOCTTY, what);
  if (!fd.ok()) return fd.status();
  if (absl::Status s = RequireRegularFile(fd->get(), what); !s.ok()) return s;
  // Regular files never block; clear the flag so callers see an ordinary descriptor.
  const int fl = ::fcntl(fd->get(), F_GETFL);
  if (fl >= 0) ::fcntl(fd->get(), F_SETFL, fl & ~O_NONBLOCK);
  return fd;
}

absl::StatusOr<std::string> FileRoot::ReadFile(absl::string_view field, absl::string_view path,
                                               std::size_t max_bytes) const {
  absl::StatusOr<UniqueFd> fd = OpenRegularFile(field, path);
  if (!fd.ok()) return fd.status();
  return ReadRegularFile(fd->get(), absl::StrCat(field, ": '", ClientText(path), "'"), max_bytes);
}

absl::Status FileRoot::WriteFileAtomic(absl::string_view field, absl::string_view path,
                                       absl::string_view content) const {
  absl::StatusOr<std::string> rel = Relative(field, path);
  if (!rel.ok()) return rel.status();
  const std::string what = absl::StrCat(field, ": '", ClientText(path), "'");
  if (*rel == ".") return absl::InvalidArgumentError(absl::StrCat(what, " names the file root"));
  const std::size_t slash = rel->rfind('/');
  const std::string parent = slash == std::string::npos ? "." : rel->substr(0, slash);
  const std::string base = slash == std::string::npos ? *rel : rel->substr(slash + 1);
  absl::StatusOr<UniqueFd> dir = Resolve(parent, O_PATH | O_DIRECTORY, what);
  if (!dir.ok()) return dir.status();
  return WriteFileAtomicAt(dir->get(), base, content, what);
}

}  // namespace inkcell
