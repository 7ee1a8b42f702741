#include "common/file_util.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "common/client_text.h"
#include "common/unique_fd.h"

namespace inkcell {

absl::Status ErrnoToStatus(int err, absl::string_view what) {
  const std::string msg = absl::StrCat(what, ": ", std::strerror(err));
  switch (err) {
    case ENOENT:
    case ENOTDIR:
      return absl::NotFoundError(msg);
    case EACCES:
    case EPERM:
    case EROFS:
      return absl::PermissionDeniedError(msg);
    case ENOSPC:
    case EDQUOT:
      return absl::ResourceExhaustedError(msg);
    case ENAMETOOLONG:
    case ELOOP:
    case EISDIR:
      return absl::InvalidArgumentError(msg);
    default:
      return absl::InternalError(msg);
  }
}

absl::Status RequireRegularFile(int fd, absl::string_view what) {
  struct stat st {};
  if (::fstat(fd, &st) != 0) return ErrnoToStatus(errno, absl::StrCat("cannot stat ", what));
  if (S_ISREG(st.st_mode)) return absl::OkStatus();
  const char* kind = S_ISDIR(st.st_mode)    ? "a directory"
                     : S_ISFIFO(st.st_mode) ? "a FIFO"
                     : S_ISCHR(st.st_mode)  ? "a character device"
                     : S_ISBLK(st.st_mode)  ? "a block device"
                     : S_ISSOCK(st.st_mode) ? "a socket"
                                            : "a special file";
  return absl::InvalidArgumentError(absl::StrCat(what, " is ", kind, ", not a regular file"));
}

namespace {

// The whole of an open regular file into `data` (a buffer of the size fstat gives, allocated by
// `allocate`), from its start.
template <typename Allocate>
absl::Status ReadWhole(int fd, absl::string_view what, std::size_t max_bytes, Allocate allocate) {
  if (absl::Status s = RequireRegularFile(fd, what); !s.ok()) return s;
  struct stat st {};
  if (::fstat(fd, &st) != 0) return ErrnoToStatus(errno, absl::StrCat("cannot stat ", what));
  if (static_cast<std::uint64_t>(st.st_size) > max_bytes) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, " is ", st.st_size, " bytes, above the limit of ", max_bytes));
  }
  const std::size_t size = static_cast<std::size_t>(st.st_size);
  char* data = allocate(size);
  std::size_t got = 0;
  // pread from 0: the descriptor may have been read before. A file that grows while it is read
  // is cut at the size fstat gave; one that shrinks is a short read.
  while (got < size) {
    const ssize_t n = ::pread(fd, data + got, size - got, static_cast<off_t>(got));
    if (n < 0) {
      if (errno == EINTR) continue;
      return ErrnoToStatus(errno, absl::StrCat("cannot read ", what));
    }
    if (n == 0) return absl::DataLossError(absl::StrCat("short read on ", what));
    got += static_cast<std::size_t>(n);
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::string> ReadRegularFile(int fd, absl::string_view what, std::size_t max_bytes) {
  std::string data;
  absl::Status s = ReadWhole(fd, what, max_bytes, [&](std::size_t n) {
    data.resize(n);
    return data.data();
  });
  if (!s.ok()) return s;
  return data;
}

absl::StatusOr<FileBytes> ReadFileBytes(const std::string& path, std::size_t max_bytes) {
  const std::string what = absl::StrCat("'", ClientText(path), "'");
  UniqueFd fd(::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC));
  if (!fd.valid()) return ErrnoToStatus(errno, absl::StrCat("cannot open ", what));
  FileBytes bytes;
  absl::Status s = ReadWhole(fd.get(), what, max_bytes, [&](std::size_t n) {
    bytes.data.reset(new char[n]);  // default-initialised: not zeroed
    bytes.size = n;
    return bytes.data.get();
  });
  if (!s.ok()) return s;
  return bytes;
}

absl::StatusOr<std::string> ReadFileToString(const std::string& path, std::size_t max_bytes) {
  const std::string what = absl::StrCat("'", ClientText(path), "'");
  UniqueFd fd(::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC));
  if (!fd.valid()) return ErrnoToStatus(errno, absl::StrCat("cannot open ", what));
  return ReadRegularFile(fd.get(), what, max_bytes);
}

absl::Status WriteFileAtomicAt(int dir_fd, const std::string& base, absl::string_view content,
                               absl::string_view what) {
  // Short, so it fits NAME_MAX whatever the final name's length.
  const std::string tmp = TemporaryFileName();
  UniqueFd out(
      ::openat(dir_fd, tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644));
  if (!out.valid()) return ErrnoToStatus(errno, absl::StrCat(what, ": cannot create"));
  auto fail = [&](int err, absl::string_view doing) {
    ::unlinkat(dir_fd, tmp.c_str(), 0);
    return ErrnoToStatus(err, absl::StrCat(what, ": ", doing));
  };
  std::size_t done = 0;
  while (done < content.size()) {
    const ssize_t n = ::write(out.get(), content.data() + done, content.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return fail(n < 0 ? errno : ENOSPC, "cannot write");
    done += static_cast<std::size_t>(n);
  }
  // On disk before the rename: after a power cut the name holds the old file or the whole new
  // one, never an empty one.
  if (::fdatasync(out.get()) != 0) return fail(errno, "cannot write");
  if (::close(out.release()) != 0) return fail(errno, "cannot write");
  if (::renameat(dir_fd, tmp.c_str(), dir_fd, base.c_str()) != 0) {
    return fail(errno, "cannot rename into place");
  }
  return absl::OkStatus();
}

absl::Status WriteFileAtomic(const std::string& path, absl::string_view content) {
  const std::string what = absl::StrCat("'", ClientText(path), "'");
  const std::size_t slash = path.rfind('/');
  const std::string parent =
      slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
  const std::string base = slash == std::string::npos ? path : path.substr(slash + 1);
  if (base.empty() || base == "." || base == "..") {
    return absl::InvalidArgumentError(absl::StrCat(what, " names no file"));
  }
  UniqueFd dir(::open(parent.c_str(), O_PATH | O_DIRECTORY | O_CLOEXEC));
  if (!dir.valid()) return ErrnoToStatus(errno, absl::StrCat(what, ": cannot open its directory"));
  return WriteFileAtomicAt(dir.get(), base, content, what);
}

namespace {
constexpr char kTemporaryPrefix[] = ".inkcell-tmp-";
}  // namespace

std::string TemporaryFileName() {
  // Unique per process and call, so concurrent writers never share a temporary file.
  static std::atomic<unsigned> counter{0};
  return absl::StrCat(kTemporaryPrefix, ::getpid(), "-", counter.fetch_add(1));
}

int RemoveStaleTemporaries(const std::string& dir) {
  int removed = 0;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (!absl::StartsWith(name, kTemporaryPrefix)) continue;
    const std::string rest = name.substr(sizeof(kTemporaryPrefix) - 1);
    int pid = 0;
    if (!absl::SimpleAtoi(rest.substr(0, rest.find('-')), &pid) || pid <= 0) continue;
    // ESRCH: no such process. EPERM means it lives (another user's); keep it.
    if (::kill(pid, 0) == 0 || errno != ESRCH) continue;
    std::error_code rm;
    if (std::filesystem::remove(e.path(), rm)) ++removed;
  }
  return removed;
}

}  // namespace inkcell
