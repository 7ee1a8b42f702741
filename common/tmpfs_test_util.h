// Test-only: a small tmpfs a test mounts for itself, to see what every write path does when the
// disk is full. Needs CAP_SYS_ADMIN (the tests run as root); where mounting is refused the test
// skips with the reason (GTEST_SKIP), it does not pass silently.
//
//   test::SmallTmpfs fs(4 << 20);                       // 4 MiB, mounted at fs.path()
//   if (!fs.mounted()) GTEST_SKIP() << fs.why_not();
//   fs.Fill(64 << 10);                                  // leave 64 KiB free
//   EXPECT_EQ(WriteFileAtomic(fs.path() + "/x", big).code(), absl::StatusCode::kResourceExhausted);
//   fs.Unfill();                                        // space back
#pragma once

#include <fcntl.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <string>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"

namespace inkcell::test {

class SmallTmpfs {
 public:
  explicit SmallTmpfs(std::uint64_t bytes) {
    static int serial = 0;
    path_ = absl::StrCat(::testing::TempDir(), "inkcell_tmpfs_", ::getpid(), "_", serial++);
    std::error_code ec;
    std::filesystem::create_directories(path_, ec);
    const std::string opts = absl::StrCat("size=", bytes, ",mode=0755");
    if (::mount("tmpfs", path_.c_str(), "tmpfs", MS_NOSUID | MS_NODEV, opts.c_str()) != 0) {
      why_not_ = absl::StrCat("cannot mount a tmpfs at ", path_, ": ", std::strerror(errno),
                              " (needs root / CAP_SYS_ADMIN)");
      std::filesystem::remove(path_, ec);
      return;
    }
    mounted_ = true;
  }
  ~SmallTmpfs() {
    if (mounted_) ::umount2(path_.c_str(), MNT_DETACH);
    std::error_code ec;
    std::filesystem::remove(path_, ec);
  }
  SmallTmpfs(const SmallTmpfs&) = delete;
  SmallTmpfs& operator=(const SmallTmpfs&) = delete;

  bool mounted() const { return mounted_; }
  const std::string& why_not() const { return why_not_; }
  const std::string& path() const { return path_; }

  std::uint64_t FreeBytes() const {
    struct statvfs st {};
    if (::statvfs(path_.c_str(), &st) != 0) return 0;
    return static_cast<std::uint64_t>(st.f_bavail) * st.f_frsize;
  }

  /// Writes a filler file (PATH/.filler) until at most `leave_bytes` are free.
  void Fill(std::uint64_t leave_bytes) {
    const std::string filler = path_ + "/.filler";
    const int fd = ::open(filler.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0600);
    ASSERT_GE(fd, 0) << filler << ": " << std::strerror(errno);
    std::string block(4096, 'f');
    while (FreeBytes() > leave_bytes) {
      const std::uint64_t want = FreeBytes() - leave_bytes;
      const std::size_t n = want < block.size() ? static_cast<std::size_t>(want) : block.size();
      if (::write(fd, block.data(), n) <= 0) break;  // ENOSPC: as full as it gets
    }
    ::close(fd);
  }
  /// Removes the filler.
  void Unfill() { ::unlink((path_ + "/.filler").c_str()); }

 private:
  std::string path_, why_not_;
  bool mounted_ = false;
};

}  // namespace inkcell::test
