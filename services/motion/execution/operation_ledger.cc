#include "services/motion/execution/operation_ledger.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "common/client_text.h"
#include "common/file_util.h"
#include "common/sha256.h"
#include "nlohmann/json.hpp"

namespace inkcell::motion_exec {

namespace fs = std::filesystem;

namespace {

std::int64_t NowUnixMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// Writes `content` to a new file `path` that must not exist yet: a synced temporary file, then
// link(2), which fails with EEXIST instead of replacing, then the directory synced.
absl::Status CreateExclusive(const std::string& path, absl::string_view content, bool* existed) {
  *existed = false;
  // Named as WriteFileAtomic's are, so Open sweeps the ones a crash leaves behind.
  const std::string tmp = (fs::path(path).parent_path() / TemporaryFileName()).string();
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) return ErrnoToStatus(errno, tmp);
  std::size_t off = 0;
  while (off < content.size()) {
    const ssize_t n = ::write(fd, content.data() + off, content.size() - off);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int e = errno;
      ::close(fd);
      ::unlink(tmp.c_str());
      return ErrnoToStatus(e, tmp);
    }
    off += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0) {
    const int e = errno;
    ::close(fd);
    ::unlink(tmp.c_str());
    return ErrnoToStatus(e, tmp);
  }
  ::close(fd);
  const int rc = ::link(tmp.c_str(), path.c_str());
  const int e = errno;
  ::unlink(tmp.c_str());
  if (rc != 0) {
    if (e == EEXIST) {
      *existed = true;
      return absl::OkStatus();
    }
    return ErrnoToStatus(e, path);
  }
  const std::string dir = fs::path(path).parent_path().string();
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    (void)::fsync(dfd);
    ::close(dfd);
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status LedgerOptions::Validate() const {
  if (dir.empty()) return absl::InvalidArgumentError("ledger dir: empty");
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<OperationLedger>> OperationLedger::Open(
    const LedgerOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  for (const char* sub : {"ops", "executions"}) {
    std::error_code e;
    const fs::path p = fs::path(options.dir) / sub;
    fs::create_directories(p, e);
    if (e) {
      return absl::PermissionDeniedError(
          absl::StrCat("data_dir: cannot create ", p.string(), ": ", e.message()));
    }
  }
  // A motion service killed while it wrote a record left its temporary file among the records:
  // a whole copy of one, which a reader of ops/ would count as a second operation.
  RemoveStaleTemporaries((fs::path(options.dir) / "ops").string());
  return std::unique_ptr<OperationLedger>(new OperationLedger(options.dir));
}

absl::Status OperationLedger::CheckOperationId(absl::string_view operation_id) {
  if (operation_id.empty() || operation_id.size() > 256) {
    return absl::InvalidArgumentError("operation_id: must be 1–256 characters");
  }
  return absl::OkStatus();
}

absl::StatusOr<OperationLedger::Entry> OperationLedger::Begin(absl::string_view operation_id,
                                                              absl::string_view trajectory_id) {
  if (absl::Status s = CheckOperationId(operation_id); !s.ok()) return s;
  Entry e;
  e.operation_id = std::string(operation_id);
  e.trajectory_id = std::string(trajectory_id);
  e.hash = Sha256Hex(operation_id).substr(0, 32);
  e.record_path = (fs::path(dir_) / "ops" / (e.hash + ".json")).string();
  e.started_unix_ms = NowUnixMs();
  const nlohmann::json record = {{"operation_id", e.operation_id},
                                 {"trajectory_id", e.trajectory_id},
                                 {"state", "started"},
                                 {"started_unix_ms", e.started_unix_ms}};
  bool existed = false;
  // Durable before anything moves: a crash from here on leaves "started" behind.
  if (absl::Status s = CreateExclusive(e.record_path, record.dump() + "\n", &existed); !s.ok()) {
    return s;
  }
  if (existed) {
    absl::StatusOr<std::string> prev = ReadFileToString(e.record_path, 1 << 20);
    const nlohmann::json p =
        prev.ok() ? nlohmann::json::parse(*prev, nullptr, false) : nlohmann::json();
    const std::string state = p.is_object() && p.contains("state") && p["state"].is_string()
                                  ? p["state"].get<std::string>()
                                  : std::string("unknown");
    return absl::AlreadyExistsError(absl::StrCat("operation_id: '", ClientText(operation_id),
                                                 "' already ran (", state,
                                                 "); a new execution needs a new operation id"));
  }
  const fs::path fb_dir = fs::path(dir_) / "executions" / e.hash;
  std::error_code ec;
  fs::create_directories(fb_dir, ec);
  e.feedback_csv_path = (fb_dir / "feedback.csv").string();
  return e;
}

absl::Status OperationLedger::Finish(const Entry& entry, absl::string_view state,
                                     absl::string_view reason,
                                     absl::string_view feedback_csv_path) {
  nlohmann::json record = {{"operation_id", entry.operation_id},
                           {"trajectory_id", entry.trajectory_id},
                           {"state", std::string(state)},
                           {"started_unix_ms", entry.started_unix_ms},
                           {"reason", std::string(reason)}};
  if (state != "refused") {
    record["feedback_csv_path"] = std::string(feedback_csv_path);
    record["finished_unix_ms"] = NowUnixMs();
  }
  return WriteFileAtomic(entry.record_path, record.dump() + "\n");
}

}  // namespace inkcell::motion_exec
