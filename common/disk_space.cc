#include "common/disk_space.h"

#include <fcntl.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "common/status_macros.h"

namespace inkcell {

absl::StatusOr<DiskSpace> QueryDiskSpace(const std::string& dir) {
  struct statvfs st {};
  if (::statvfs(dir.c_str(), &st) != 0) {
    return ErrnoToStatus(errno, absl::StrCat(dir, ": cannot query free space"));
  }
  return DiskSpace{.free_bytes = static_cast<std::uint64_t>(st.f_bavail) * st.f_frsize,
                   .total_bytes = static_cast<std::uint64_t>(st.f_blocks) * st.f_frsize};
}

std::optional<std::string> BelowFreeFloor(const std::string& dir, std::uint64_t min_free_bytes) {
  absl::StatusOr<DiskSpace> d = QueryDiskSpace(dir);
  if (!d.ok()) return std::string(d.status().message());
  if (d->free_bytes >= min_free_bytes) return std::nullopt;
  return absl::StrCat(dir, ": ", d->free_bytes, " bytes free, below the floor of ", min_free_bytes);
}

absl::StatusOr<ReservedFile> ReservedFile::Create(const std::string& dir, const std::string& name,
                                                  std::uint64_t bytes) {
  if (name.empty() || name == "." || name == ".." || name.find('/') != std::string::npos) {
    return absl::InvalidArgumentError(absl::StrCat(dir, ": '", name, "' is not a file name"));
  }
  ReservedFile f;
  f.dir_ = dir;
  f.name_ = name;
  f.dir_fd_ = UniqueFd(::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (!f.dir_fd_.valid()) return ErrnoToStatus(errno, absl::StrCat(dir, ": cannot open"));
  static std::atomic<unsigned> counter{0};
  f.tmp_ = absl::StrCat(".inkcell-reserve-", ::getpid(), "-", counter.fetch_add(1));
  f.fd_ = UniqueFd(::openat(f.dir_fd_.get(), f.tmp_.c_str(),
                            O_RDWR | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644));
  if (!f.fd_.valid()) {
    f.tmp_.clear();
    return ErrnoToStatus(errno, absl::StrCat(dir, ": cannot create a file"));
  }
  if (bytes > 0) {
    // posix_fallocate returns the error instead of setting errno.
    const int err = ::posix_fallocate(f.fd_.get(), 0, static_cast<off_t>(bytes));
    if (err != 0) {
      f.Discard();
      return ErrnoToStatus(err, absl::StrCat(dir, ": cannot reserve ", bytes, " bytes"));
    }
  }
  f.reserved_ = bytes;
  return f;
}

ReservedFile::ReservedFile(ReservedFile&& o) noexcept
    : dir_(std::move(o.dir_)),
      name_(std::move(o.name_)),
      tmp_(std::exchange(o.tmp_, {})),
      dir_fd_(std::move(o.dir_fd_)),
      fd_(std::move(o.fd_)),
      reserved_(o.reserved_),
      written_(o.written_) {}

ReservedFile& ReservedFile::operator=(ReservedFile&& o) noexcept {
  if (this != &o) {
    Discard();
    dir_ = std::move(o.dir_);
    name_ = std::move(o.name_);
    tmp_ = std::exchange(o.tmp_, {});
    dir_fd_ = std::move(o.dir_fd_);
    fd_ = std::move(o.fd_);
    reserved_ = o.reserved_;
    written_ = o.written_;
  }
  return *this;
}

ReservedFile::~ReservedFile() { Discard(); }

void ReservedFile::Discard() {
  fd_.reset();
  if (!tmp_.empty() && dir_fd_.valid()) ::unlinkat(dir_fd_.get(), tmp_.c_str(), 0);
  tmp_.clear();
}

absl::Status ReservedFile::Append(absl::string_view chunk) {
  if (tmp_.empty() || !fd_.valid()) {
    return absl::FailedPreconditionError(absl::StrCat(path(), ": reservation already used"));
  }
  std::size_t done = 0;
  while (done < chunk.size()) {
    const ssize_t n = ::pwrite(fd_.get(), chunk.data() + done, chunk.size() - done,
                               static_cast<off_t>(written_ + done));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int err = n < 0 ? errno : ENOSPC;
      Discard();
      return ErrnoToStatus(err, absl::StrCat(dir_, ": ", name_, ": cannot write"));
    }
    done += static_cast<std::size_t>(n);
  }
  written_ += done;
  return absl::OkStatus();
}

absl::Status ReservedFile::Commit() {
  if (tmp_.empty() || !fd_.valid()) {
    return absl::FailedPreconditionError(absl::StrCat(path(), ": reservation already used"));
  }
  auto fail = [&](int err, absl::string_view doing) {
    Discard();
    return ErrnoToStatus(err, absl::StrCat(dir_, ": ", name_, ": ", doing));
  };
  if (::ftruncate(fd_.get(), static_cast<off_t>(written_)) != 0) {
    return fail(errno, "cannot truncate");
  }
  if (::fdatasync(fd_.get()) != 0) return fail(errno, "cannot write");
  if (::close(fd_.release()) != 0) return fail(errno, "cannot write");
  if (::renameat(dir_fd_.get(), tmp_.c_str(), dir_fd_.get(), name_.c_str()) != 0) {
    return fail(errno, "cannot rename into place");
  }
  tmp_.clear();
  (void)::fsync(dir_fd_.get());  // the rename is durable once the directory is
  return absl::OkStatus();
}

absl::Status ReservedFile::Commit(absl::string_view content) {
  INKCELL_RETURN_IF_ERROR(Append(content));
  return Commit();
}

}  // namespace inkcell
