#include "common/file_util.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <system_error>

#include <unistd.h>

#include "absl/strings/str_cat.h"

namespace inkcell {

absl::StatusOr<std::string> ReadFileToString(const std::string& path, std::size_t max_bytes) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) {
    return absl::NotFoundError(absl::StrCat("cannot open '", path, "': ", std::strerror(errno)));
  }
  const std::streamoff size = in.tellg();
  if (size < 0) return absl::InvalidArgumentError(absl::StrCat("cannot size '", path, "'"));
  if (static_cast<std::size_t>(size) > max_bytes) {
    return absl::InvalidArgumentError(absl::StrCat("'", path, "' is ", size,
                                                   " bytes, above the limit of ", max_bytes));
  }
  std::string data(static_cast<std::size_t>(size), '\0');
  in.seekg(0);
  if (size > 0 && !in.read(data.data(), size)) {
    return absl::DataLossError(absl::StrCat("short read on '", path, "'"));
  }
  return data;
}

absl::Status WriteFileAtomic(const std::string& path, absl::string_view content) {
  const std::string tmp = absl::StrCat(path, ".tmp-", ::getpid());
  {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (f == nullptr) {
      return absl::PermissionDeniedError(
          absl::StrCat("cannot create '", tmp, "': ", std::strerror(errno)));
    }
    const std::size_t written = std::fwrite(content.data(), 1, content.size(), f);
    const bool flushed = std::fflush(f) == 0;
    const bool closed = std::fclose(f) == 0;
    if (written != content.size() || !flushed || !closed) {
      std::remove(tmp.c_str());
      return absl::DataLossError(absl::StrCat("cannot write '", path, "': ", std::strerror(errno)));
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    std::remove(tmp.c_str());
    return absl::PermissionDeniedError(
        absl::StrCat("cannot rename onto '", path, "': ", std::strerror(err)));
  }
  return absl::OkStatus();
}

}  // namespace inkcell
