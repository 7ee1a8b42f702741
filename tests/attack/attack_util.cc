#include "tests/attack/attack_util.h"

#include <fcntl.h>
#include <sys/inotify.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "services/inspection/core/image.h"
#include "services/inspection/core/image_io.h"

namespace inkcell::attack {

DirWatch::DirWatch(const std::vector<std::string>& dirs) {
  fd_ = ::inotify_init1(IN_NONBLOCK | IN_CLOEXEC);
  if (fd_ < 0) return;
  const std::uint32_t mask = IN_OPEN | IN_ACCESS | IN_MODIFY | IN_ATTRIB | IN_CLOSE_WRITE |
                             IN_CREATE | IN_DELETE | IN_MOVED_FROM | IN_MOVED_TO;
  for (const std::string& d : dirs) {
    const int wd = ::inotify_add_watch(fd_, d.c_str(), mask);
    if (wd < 0) {
      ::close(fd_);
      fd_ = -1;
      return;
    }
    watches_.emplace_back(wd, d.substr(d.find_last_of('/') + 1));
  }
}

DirWatch::~DirWatch() {
  if (fd_ >= 0) ::close(fd_);
}

std::vector<std::string> DirWatch::Drain() {
  std::vector<std::string> out;
  if (fd_ < 0) return out;
  alignas(inotify_event) char buf[16384];
  while (true) {
    const ssize_t n = ::read(fd_, buf, sizeof buf);
    if (n <= 0) break;
    for (ssize_t off = 0; off < n;) {
      const auto* e = reinterpret_cast<const inotify_event*>(buf + off);
      std::vector<std::string> kinds;
      const std::pair<std::uint32_t, const char*> names[] = {{IN_OPEN, "OPEN"},
                                                             {IN_ACCESS, "READ"},
                                                             {IN_MODIFY, "WRITE"},
                                                             {IN_ATTRIB, "ATTRIB"},
                                                             {IN_CLOSE_WRITE, "CLOSE_WRITE"},
                                                             {IN_CREATE, "CREATE"},
                                                             {IN_DELETE, "DELETE"},
                                                             {IN_MOVED_FROM, "MOVED_FROM"},
                                                             {IN_MOVED_TO, "MOVED_TO"},
                                                             {IN_Q_OVERFLOW, "OVERFLOW"}};
      for (const auto& [bit, name] : names) {
        if (e->mask & bit) kinds.push_back(name);
      }
      std::string dir = "?";
      for (const auto& [wd, d] : watches_) {
        if (wd == e->wd) dir = d;
      }
      const std::string entry = e->len > 0 ? std::string(e->name) : std::string(".");
      out.push_back(absl::StrCat(absl::StrJoin(kinds, "|"), " ", dir, "/", entry));
      off += static_cast<ssize_t>(sizeof(inotify_event) + e->len);
    }
  }
  return out;
}

absl::Status MakeFifo(const std::string& path) {
  if (::mkfifo(path.c_str(), 0644) != 0) {
    return absl::InternalError(absl::StrCat("mkfifo ", path, ": ", std::strerror(errno)));
  }
  return absl::OkStatus();
}

absl::Status SwapSymlink(const std::string& target, const std::string& link) {
  const std::string tmp = absl::StrCat(link, ".swap-", ::getpid());
  ::unlink(tmp.c_str());
  if (::symlink(target.c_str(), tmp.c_str()) != 0) {
    return absl::InternalError(absl::StrCat("symlink ", tmp, ": ", std::strerror(errno)));
  }
  if (::rename(tmp.c_str(), link.c_str()) != 0) {
    return absl::InternalError(absl::StrCat("rename ", tmp, ": ", std::strerror(errno)));
  }
  return absl::OkStatus();
}

absl::Status WriteFile(const std::string& path, absl::string_view content) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(content.data(), static_cast<std::streamsize>(content.size()));
  out.close();
  if (!out) return absl::InternalError(absl::StrCat("cannot write ", path));
  return absl::OkStatus();
}

absl::Status ReadFile(const std::string& path, std::string* content) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot read ", path));
  std::stringstream ss;
  ss << in.rdbuf();
  *content = ss.str();
  return absl::OkStatus();
}

std::int64_t MtimeNs(const std::string& path) {
  struct stat st;
  if (::lstat(path.c_str(), &st) != 0) return -1;
  return static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1'000'000'000 + st.st_mtim.tv_nsec;
}

void SetMtimeNs(const std::string& path, std::int64_t ns) {
  timespec t[2];
  t[0].tv_sec = t[1].tv_sec = static_cast<time_t>(ns / 1'000'000'000);
  t[0].tv_nsec = t[1].tv_nsec = static_cast<long>(ns % 1'000'000'000);
  ::utimensat(AT_FDCWD, path.c_str(), t, 0);
}

std::uint32_t Crc32(absl::string_view data) {
  std::uint32_t c = 0xFFFFFFFFu;
  for (unsigned char b : data) {
    c ^= b;
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
  }
  return c ^ 0xFFFFFFFFu;
}

namespace {

void PutBe32(std::string* s, std::size_t at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) (*s)[at + i] = static_cast<char>((v >> (24 - 8 * i)) & 0xFF);
}
void PutBe16(std::string* s, std::size_t at, std::uint32_t v) {
  (*s)[at] = static_cast<char>((v >> 8) & 0xFF);
  (*s)[at + 1] = static_cast<char>(v & 0xFF);
}
std::uint32_t Get(const std::string& s, std::size_t at, int bytes, bool little) {
  std::uint32_t v = 0;
  for (int i = 0; i < bytes; ++i) {
    const std::uint32_t b = static_cast<unsigned char>(s[at + i]);
    v |= little ? b << (8 * i) : b << (8 * (bytes - 1 - i));
  }
  return v;
}
void Put(std::string* s, std::size_t at, int bytes, bool little, std::uint32_t v) {
  for (int i = 0; i < bytes; ++i) {
    const int shift = little ? 8 * i : 8 * (bytes - 1 - i);
    (*s)[at + i] = static_cast<char>((v >> shift) & 0xFF);
  }
}

}  // namespace

std::string ImageDeclaring(const std::string& format, std::uint32_t width, std::uint32_t height) {
  inspection::Photo p;
  p.width = 16;
  p.height = 16;
  p.channels = 3;
  p.data.assign(16 * 16 * 3, 0);
  for (std::size_t i = 0; i < p.data.size(); ++i) p.data[i] = static_cast<std::uint8_t>(i * 7);
  absl::StatusOr<std::string> enc = inspection::EncodePhoto(p, format);
  if (!enc.ok()) return "";
  std::string s = *enc;
  if (format == "png") {
    // 8-byte signature, then IHDR: length (4), "IHDR" (4), width (4), height (4), 5 bytes, CRC.
    PutBe32(&s, 16, width);
    PutBe32(&s, 20, height);
    PutBe32(&s, 29, Crc32(absl::string_view(s).substr(12, 17)));
  } else if (format == "jpg") {
    // The frame header: FF C0..C2, length (2), precision (1), height (2), width (2).
    for (std::size_t i = 2; i + 9 < s.size(); ++i) {
      const auto m = static_cast<unsigned char>(s[i + 1]);
      if (static_cast<unsigned char>(s[i]) == 0xFF && m >= 0xC0 && m <= 0xC2) {
        PutBe16(&s, i + 5, height);
        PutBe16(&s, i + 7, width);
        break;
      }
    }
  } else if (format == "tiff") {
    // Header: byte order, 42, offset of the first IFD; entries of 12 bytes: tag, type, count,
    // value. ImageWidth is tag 256, ImageLength 257 (SHORT or LONG).
    const bool little = s[0] == 'I';
    const std::uint32_t ifd = Get(s, 4, 4, little);
    const std::uint32_t n = Get(s, ifd, 2, little);
    for (std::uint32_t k = 0; k < n; ++k) {
      const std::size_t e = ifd + 2 + 12 * k;
      const std::uint32_t tag = Get(s, e, 2, little), type = Get(s, e + 2, 2, little);
      if (tag != 256 && tag != 257) continue;
      const std::uint32_t v = tag == 256 ? width : height;
      if (type == 3) {
        Put(&s, e + 8, 2, little, v);
      } else {
        Put(&s, e + 8, 4, little, v);
      }
    }
  }
  return s;
}

std::size_t LongestRun(absl::string_view text, char c) {
  std::size_t best = 0, run = 0;
  for (char x : text) {
    run = x == c ? run + 1 : 0;
    best = std::max(best, run);
  }
  return best;
}

}  // namespace inkcell::attack
