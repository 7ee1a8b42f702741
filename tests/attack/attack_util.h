// Tools of the attack suite that do not talk gRPC: a watch on the directory that lies outside
// every daemon's root (any open, read, write or new entry there is a confinement breach), the
// files planted there, crafted image headers that declare huge sizes, and checks on what the
// daemons answer (no planted content, no long echo of client input).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace inkcell::attack {

/// inotify on a set of directories (not recursive): every open, read, write, attribute change,
/// create, delete or rename of an entry in them, by any process.
class DirWatch {
 public:
  explicit DirWatch(const std::vector<std::string>& dirs);
  ~DirWatch();
  DirWatch(const DirWatch&) = delete;
  DirWatch& operator=(const DirWatch&) = delete;
  bool ok() const { return fd_ >= 0; }
  /// The events queued since the last call, one line each: "OPEN outside/canary.ply".
  std::vector<std::string> Drain();

 private:
  int fd_ = -1;
  std::vector<std::pair<int, std::string>> watches_;  // wd → dir name
};

/// mkfifo; fails the caller's ASSERT with the errno text when it cannot.
absl::Status MakeFifo(const std::string& path);
/// A symlink at `link` to `target` (replacing one that is there), atomically: made beside it
/// under a temporary name and renamed over it.
absl::Status SwapSymlink(const std::string& target, const std::string& link);
absl::Status WriteFile(const std::string& path, absl::string_view content);
absl::Status ReadFile(const std::string& path, std::string* content);
/// Modification time of a file in nanoseconds since the epoch (-1 when it cannot be stat'ed).
std::int64_t MtimeNs(const std::string& path);
/// Sets the access and modification times of a file (nanoseconds since the epoch).
void SetMtimeNs(const std::string& path, std::int64_t ns);

/// A valid small image in `format` ("png", "jpg", "tiff") whose header is then rewritten to
/// declare width × height pixels (the PNG's IHDR CRC is recomputed, so only the size is wrong).
/// A few hundred bytes, whatever the declared size.
std::string ImageDeclaring(const std::string& format, std::uint32_t width, std::uint32_t height);

/// The longest run of `c` in `text`.
std::size_t LongestRun(absl::string_view text, char c);

/// CRC-32 (ISO-HDLC, as PNG uses it).
std::uint32_t Crc32(absl::string_view data);

}  // namespace inkcell::attack
