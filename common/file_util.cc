#include "common/file_util.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>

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

absl::StatusOr<std::string> ReadRegularFile(int fd, absl::string_view what, std::size_t max_bytes) {
  if (absl::Status s = RequireRegularFile(fd, what); !s.ok()) return s;
  struct stat st {};
  if (::fstat(fd, &st) != 0) return ErrnoToStatus(errno, absl::StrCat("cannot stat ", what));
  if (static_cast<std::uint64_t>(st.st_size) > max_bytes) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, " is ", st.st_size, " bytes, above the limit of ", max_bytes));
  }
  std::string data(static_cast<std::size_t>(st.st_size), '\0');
  std::size_t got = 0;
  // pread from 0: the descriptor may have been read before. A file that grows while it is read
  // is cut at the size fstat gave; one that shrinks is a short read.
  while (got < data.size()) {
    const ssize_t n = ::pread(fd, data.data() + got, data.size() - got, static_cast<off_t>(got));
    if (n < 0) {
      if (errno == EINTR) continue;
      return ErrnoToStatus(errno, absl::StrCat("cannot read ", what));
    }
    if (n == 0) return absl::DataLossError(absl::StrCat("short read on ", what));
    got += static_cast<std::size_t>(n);
  }
  return data;
}

absl::StatusOr<std::string> ReadFileToString(const std::string& path, std::size_t max_bytes) {
  const std::string what = absl::StrCat("'", ClientText(path), "'");
  UniqueFd fd(::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC));
  if (!fd.valid()) return ErrnoToStatus(errno, absl::StrCat("cannot open ", what));
  return ReadRegularFile(fd.get(), what, max_bytes);
}

absl::Status WriteFileAtomic(const std::string& path, absl::string_view content) {
  // Unique per process and per call, so concurrent writers of one path never share a temp file.
  static std::atomic<unsigned> counter{0};
  const std::string tmp = absl::StrCat(path, ".tmp-", ::getpid(), "-", counter.fetch_add(1));
  {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (f == nullptr) return ErrnoToStatus(errno, absl::StrCat("cannot create '", tmp, "'"));
    const std::size_t written = std::fwrite(content.data(), 1, content.size(), f);
    const bool flushed = std::fflush(f) == 0;
    const bool closed = std::fclose(f) == 0;
    if (written != content.size() || !flushed || !closed) {
      const int err = errno;
      std::remove(tmp.c_str());
      return ErrnoToStatus(err, absl::StrCat("cannot write '", path, "'"));
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    std::remove(tmp.c_str());
    return ErrnoToStatus(err, absl::StrCat("cannot rename onto '", path, "'"));
  }
  return absl::OkStatus();
}

}  // namespace inkcell
