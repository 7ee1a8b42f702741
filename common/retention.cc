#include "common/retention.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <system_error>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/atomic_dir.h"
#include "common/client_text.h"
#include "common/file_util.h"

namespace inkcell {
namespace {

namespace fs = std::filesystem;

constexpr char kHoldsDir[] = ".holds";

absl::Status RetentionError(absl::string_view part, absl::string_view why) {
  return absl::InvalidArgumentError(
      absl::StrCat("--retention: '", ClientText(part, 200), "': ", why));
}

// "20G" → 20·2^30. Plain digits are bytes.
bool ParseBytes(absl::string_view v, std::uint64_t* out) {
  std::uint64_t mult = 1;
  if (!v.empty()) {
    switch (absl::ascii_toupper(v.back())) {
      case 'K':
        mult = std::uint64_t{1} << 10;
        break;
      case 'M':
        mult = std::uint64_t{1} << 20;
        break;
      case 'G':
        mult = std::uint64_t{1} << 30;
        break;
      case 'T':
        mult = std::uint64_t{1} << 40;
        break;
      default:
        break;
    }
    if (mult != 1) v.remove_suffix(1);
  }
  std::uint64_t n = 0;
  if (!absl::SimpleAtoi(v, &n) || n > UINT64_MAX / mult) return false;
  *out = n * mult;
  return true;
}

// One artifact as found on disk.
struct OnDiskArtifact {
  std::string name;                // the directory name or the files' stem
  std::vector<std::string> files;  // for a file group: its files' names
  bool is_dir = false;
  std::uint64_t bytes = 0;
  absl::Time mtime;  // the newest modification time of the entry (or its group)
};

absl::Time MtimeOf(const struct stat& st) {
  return absl::FromUnixSeconds(st.st_mtim.tv_sec) + absl::Nanoseconds(st.st_mtim.tv_nsec);
}

std::uint64_t TreeBytes(const fs::path& dir) {
  std::uint64_t total = 0;
  std::error_code ec;
  for (fs::recursive_directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    struct stat st {};
    if (::lstat(it->path().c_str(), &st) == 0 && S_ISREG(st.st_mode)) {
      total += static_cast<std::uint64_t>(st.st_blocks) * 512;
    }
  }
  return total;
}

std::string StemOf(const std::string& file) {
  const std::size_t dot = file.find('.');
  return dot == std::string::npos ? file : file.substr(0, dot);
}

// The artifacts of one directory, newest first.
absl::StatusOr<std::vector<OnDiskArtifact>> ListArtifacts(const std::string& dir) {
  std::map<std::string, OnDiskArtifact> by_name;
  std::error_code ec;
  fs::directory_iterator it(dir, ec);
  if (ec) return ErrnoToStatus(ec.value(), absl::StrCat("cannot list ", dir));
  for (fs::directory_iterator end; it != end; it.increment(ec)) {
    if (ec) return ErrnoToStatus(ec.value(), absl::StrCat("cannot list ", dir));
    const std::string file = it->path().filename().string();
    if (file.empty() || file[0] == '.') continue;  // temporary files, holds
    struct stat st {};
    if (::lstat(it->path().c_str(), &st) != 0) continue;  // removed meanwhile
    const bool is_dir = S_ISDIR(st.st_mode);
    if (!is_dir && !S_ISREG(st.st_mode)) continue;  // not ours to judge
    OnDiskArtifact& f = by_name[is_dir ? file : StemOf(file)];
    f.name = is_dir ? file : StemOf(file);
    f.is_dir = f.is_dir || is_dir;
    f.mtime = std::max(f.mtime, MtimeOf(st));
    if (is_dir) {
      f.bytes += TreeBytes(it->path());
    } else {
      f.files.push_back(file);
      f.bytes += static_cast<std::uint64_t>(st.st_blocks) * 512;
    }
  }
  std::vector<OnDiskArtifact> out;
  for (auto& [name, f] : by_name) out.push_back(std::move(f));
  std::sort(out.begin(), out.end(), [](const OnDiskArtifact& a, const OnDiskArtifact& b) {
    return a.mtime != b.mtime ? a.mtime > b.mtime : a.name > b.name;
  });
  return out;
}

// Removes one artifact so that no reader ever sees part of it; see retention.h.
absl::Status RemoveArtifact(const ArtifactKind& kind, const OnDiskArtifact& f) {
  std::error_code ec;
  if (f.is_dir) {
    static std::atomic<unsigned> counter{0};
    const std::string from = absl::StrCat(kind.dir, "/", f.name);
    const std::string to = absl::StrCat(kind.dir, "/", kPublishTempPrefix, "del-", f.name, "-",
                                        ::getpid(), "-", counter.fetch_add(1));
    if (std::rename(from.c_str(), to.c_str()) != 0) {
      return ErrnoToStatus(errno, absl::StrCat("cannot remove ", from));
    }
    fs::remove_all(to, ec);
    if (ec) return ErrnoToStatus(ec.value(), absl::StrCat("cannot remove ", to));
    return absl::OkStatus();
  }
  std::vector<std::string> files = f.files;
  // The record first: without it the rest is no artifact to a reader.
  std::stable_partition(files.begin(), files.end(), [&](const std::string& n) {
    return !kind.record_suffix.empty() && absl::EndsWith(n, kind.record_suffix);
  });
  for (const std::string& n : files) {
    const std::string path = absl::StrCat(kind.dir, "/", n);
    if (::unlink(path.c_str()) != 0 && errno != ENOENT) {
      return ErrnoToStatus(errno, absl::StrCat("cannot remove ", path));
    }
  }
  return absl::OkStatus();
}

// Held by a renewal (TouchArtifact) and by a janitor from its re-check of an artifact through
// its removal. Without it a janitor could check an artifact, a store renew it and hand it on,
// and the janitor remove it: a soak saw a scan removed 12 ms after it was handed to a ball. One
// lock for every directory: a janitor removes for milliseconds every few seconds.
std::mutex& RenewOrRemoveMutex() {
  static std::mutex mu;
  return mu;
}

// Whether the artifact was modified (or its lease renewed, TouchArtifact) after it was listed:
// a reader that reused it between the listing and now must not lose it.
bool RenewedSinceListed(const ArtifactKind& kind, const OnDiskArtifact& f) {
  const std::vector<std::string> names = f.is_dir ? std::vector<std::string>{f.name} : f.files;
  for (const std::string& n : names) {
    struct stat st {};
    if (::lstat(absl::StrCat(kind.dir, "/", n).c_str(), &st) == 0 && MtimeOf(st) > f.mtime) {
      return true;
    }
  }
  return false;
}

bool IsHeld(const ArtifactKind& kind, const std::string& name) {
  struct stat st {};
  return ::lstat(absl::StrCat(kind.dir, "/", kHoldsDir, "/", name).c_str(), &st) == 0;
}

absl::Status CheckArtifactName(const std::string& name) {
  if (name.empty() || name[0] == '.' || name.find('/') != std::string::npos) {
    return absl::InvalidArgumentError(
        absl::StrCat("artifact name '", ClientText(name), "' is not a plain name"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status RetentionPolicy::Validate() const {
  if (keep_last < 0) return absl::InvalidArgumentError("retention last: negative");
  if (!std::isfinite(max_age_s) || max_age_s < 0) {
    return absl::InvalidArgumentError("retention days/hours: negative or not finite");
  }
  if (!std::isfinite(lease_s) || lease_s < 0) {
    return absl::InvalidArgumentError("retention lease_hours: negative or not finite");
  }
  return absl::OkStatus();
}

absl::StatusOr<RetentionPolicies> ParseRetention(absl::string_view spec) {
  RetentionPolicies out;
  for (absl::string_view part : absl::StrSplit(spec, ';', absl::SkipWhitespace())) {
    part = absl::StripAsciiWhitespace(part);
    const std::size_t colon = part.find(':');
    if (colon == absl::string_view::npos || colon == 0) {
      return RetentionError(part, "expected KIND:KEY=VALUE,...");
    }
    const std::string kind(absl::StripAsciiWhitespace(part.substr(0, colon)));
    if (out.count(kind) != 0) return RetentionError(part, "kind given twice");
    RetentionPolicy p;
    for (absl::string_view kv : absl::StrSplit(part.substr(colon + 1), ',', absl::SkipEmpty())) {
      std::pair<absl::string_view, absl::string_view> e = absl::StrSplit(kv, '=');
      const absl::string_view key = absl::StripAsciiWhitespace(e.first);
      const absl::string_view value = absl::StripAsciiWhitespace(e.second);
      double d = 0;
      if (key == "last") {
        if (!absl::SimpleAtoi(value, &p.keep_last) || p.keep_last < 0) {
          return RetentionError(part, "last must be a count ≥ 0");
        }
      } else if (key == "days" || key == "hours" || key == "lease_hours") {
        if (!absl::SimpleAtod(value, &d) || !std::isfinite(d) || d < 0) {
          return RetentionError(part, absl::StrCat(key, " must be a number ≥ 0"));
        }
        if (key == "lease_hours") {
          p.lease_s = d * 3600;
        } else {
          p.max_age_s = d * (key == "days" ? 86400 : 3600);
        }
      } else if (key == "bytes") {
        if (!ParseBytes(value, &p.max_bytes)) {
          return RetentionError(part, "bytes must be a size (digits, optional K/M/G/T)");
        }
      } else {
        return RetentionError(
            part, absl::StrCat("unknown key '", key, "' (last, days, hours, bytes, lease_hours)"));
      }
    }
    out[kind] = p;
  }
  return out;
}

namespace {

constexpr std::size_t kMaxHoldBytes = 1 << 20;  // thousands of reasons

std::string HoldPath(const std::string& dir, const std::string& name) {
  return absl::StrCat(dir, "/", kHoldsDir, "/", name);
}

// The hold's reasons rewritten: those starting with `drop` (when not empty) removed, `add` (when
// not empty and not there) appended; the file is removed when none is left.
absl::Status RewriteHold(const std::string& dir, const std::string& name, absl::string_view drop,
                         absl::string_view add) {
  if (absl::Status s = CheckArtifactName(name); !s.ok()) return s;
  const std::string path = HoldPath(dir, name);
  std::vector<std::string> reasons;
  bool existed = false, changed = false;
  if (absl::StatusOr<std::string> text = ReadFileToString(path, kMaxHoldBytes); text.ok()) {
    existed = true;
    for (absl::string_view line : absl::StrSplit(*text, '\n', absl::SkipEmpty())) {
      if (!drop.empty() && absl::StartsWith(line, drop)) {
        changed = true;
        continue;
      }
      reasons.emplace_back(line);
    }
  } else if (text.status().code() != absl::StatusCode::kNotFound) {
    return text.status();
  }
  std::string add_line(add);
  std::replace(add_line.begin(), add_line.end(), '\n', ' ');  // one reason, one line
  if (!add_line.empty() && std::find(reasons.begin(), reasons.end(), add_line) == reasons.end()) {
    reasons.push_back(std::move(add_line));
    changed = true;
  }
  if (!changed && (existed || reasons.empty())) return absl::OkStatus();  // as it was: no write
  if (reasons.empty()) {
    if (::unlink(path.c_str()) != 0 && errno != ENOENT) {
      return ErrnoToStatus(errno, absl::StrCat("cannot release ", path));
    }
    return absl::OkStatus();
  }
  const std::string holds = absl::StrCat(dir, "/", kHoldsDir);
  if (::mkdir(holds.c_str(), 0755) != 0 && errno != EEXIST) {
    return ErrnoToStatus(errno, absl::StrCat("cannot create ", holds));
  }
  return WriteFileAtomic(path, absl::StrCat(absl::StrJoin(reasons, "\n"), "\n"));
}

}  // namespace

absl::Status HoldArtifact(const std::string& dir, const std::string& name, absl::string_view reason,
                          absl::string_view replace_prefix) {
  // An empty reason still holds: the hold is the file.
  return RewriteHold(dir, name, replace_prefix, reason.empty() ? "held" : reason);
}

absl::Status ReleaseHold(const std::string& dir, const std::string& name,
                         absl::string_view prefix) {
  if (prefix.empty()) return ReleaseArtifact(dir, name);
  return RewriteHold(dir, name, prefix, "");
}

absl::Status ReleaseArtifact(const std::string& dir, const std::string& name) {
  if (absl::Status s = CheckArtifactName(name); !s.ok()) return s;
  const std::string path = HoldPath(dir, name);
  if (::unlink(path.c_str()) != 0 && errno != ENOENT) {
    return ErrnoToStatus(errno, absl::StrCat("cannot release ", path));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<std::string>> HoldReasons(const std::string& dir,
                                                     const std::string& name) {
  if (absl::Status s = CheckArtifactName(name); !s.ok()) return s;
  absl::StatusOr<std::string> text = ReadFileToString(HoldPath(dir, name), kMaxHoldBytes);
  if (!text.ok()) return text.status();
  std::vector<std::string> reasons = absl::StrSplit(*text, '\n', absl::SkipEmpty());
  return reasons;
}

absl::StatusOr<std::vector<std::string>> ListHolds(const std::string& dir) {
  std::vector<std::string> names;
  std::error_code ec;
  const std::filesystem::path holds = std::filesystem::path(dir) / kHoldsDir;
  std::filesystem::directory_iterator it(holds, ec);
  if (ec == std::errc::no_such_file_or_directory) return names;
  if (ec) return ErrnoToStatus(ec.value(), absl::StrCat("cannot list ", holds.string()));
  for (; !ec && it != std::filesystem::directory_iterator(); it.increment(ec)) {
    std::string name = it->path().filename().string();
    if (!name.empty() && name[0] != '.') names.push_back(std::move(name));  // not a temporary
  }
  if (ec) return ErrnoToStatus(ec.value(), absl::StrCat("cannot list ", holds.string()));
  std::sort(names.begin(), names.end());
  return names;
}

absl::Status TouchArtifact(const std::string& dir, const std::string& name) {
  if (absl::Status s = CheckArtifactName(name); !s.ok()) return s;
  const std::string path = absl::StrCat(dir, "/", name);
  std::lock_guard<std::mutex> lock(RenewOrRemoveMutex());
  if (::utimensat(AT_FDCWD, path.c_str(), nullptr, AT_SYMLINK_NOFOLLOW) != 0) {
    return ErrnoToStatus(errno, absl::StrCat("cannot renew the lease of ", path));
  }
  return absl::OkStatus();
}

Janitor::Janitor(std::vector<ArtifactKind> kinds, RetentionPolicies policies,
                 std::function<void(absl::string_view line)> log)
    : kinds_(std::move(kinds)), policies_(std::move(policies)), log_(std::move(log)) {}

JanitorReport Janitor::RunOnce(absl::Time now) const {
  JanitorReport report;
  for (const ArtifactKind& kind : kinds_) {
    KindReport kr;
    kr.kind = kind.kind;
    absl::StatusOr<std::vector<OnDiskArtifact>> found = ListArtifacts(kind.dir);
    if (!found.ok()) {
      report.errors.push_back(std::string(found.status().message()));
      report.kinds.push_back(kr);
      continue;
    }
    const auto pit = policies_.find(kind.kind);
    const RetentionPolicy policy = pit != policies_.end() ? pit->second : RetentionPolicy{};
    std::int64_t rank = 0;
    std::uint64_t kept_bytes = 0;
    for (const OnDiskArtifact& f : *found) {
      const char* why = nullptr;
      if (!policy.keeps_everything()) {
        if (policy.keep_last > 0 && rank >= policy.keep_last) {
          why = "count";
        } else if (policy.max_age_s > 0 && now - f.mtime > absl::Seconds(policy.max_age_s)) {
          why = "age";
        } else if (policy.max_bytes > 0 && kept_bytes + f.bytes > policy.max_bytes) {
          why = "bytes";
        }
      }
      if (why != nullptr && now - f.mtime < absl::Seconds(policy.lease_s)) {
        ++kr.held_by_lease;
        why = nullptr;
      } else if (why != nullptr && IsHeld(kind, f.name)) {
        ++kr.held_by_hold;
        why = nullptr;
      }
      std::unique_lock<std::mutex> lock(RenewOrRemoveMutex(), std::defer_lock);
      if (why != nullptr) lock.lock();  // from the re-check through the removal
      if (why != nullptr && RenewedSinceListed(kind, f)) {
        ++kr.held_by_lease;  // reused since the listing: newest again, not ours to take
        why = nullptr;
      }
      if (why != nullptr) {
        absl::Status removed = RemoveArtifact(kind, f);
        lock.unlock();
        if (absl::Status s = std::move(removed); !s.ok()) {
          report.errors.push_back(std::string(s.message()));
        } else {
          report.removed.push_back({kind.kind, f.name, f.bytes, why});
          report.bytes_removed += f.bytes;
          if (log_) {
            log_(absl::StrCat("retention: removed ", kind.kind, " ", f.name, " (", f.bytes,
                              " bytes, outside the policy's ", why, " limit)"));
          }
          continue;
        }
      }
      ++rank;
      kept_bytes += f.bytes;
      ++kr.artifacts_held;
      kr.bytes_held += f.bytes;
    }
    report.kinds.push_back(kr);
  }
  if (log_ && (!report.removed.empty() || !report.errors.empty())) {
    std::string held;
    for (const KindReport& k : report.kinds) {
      absl::StrAppend(&held, held.empty() ? "" : ", ", k.kind, " ", k.artifacts_held, " (",
                      k.bytes_held, " bytes)");
    }
    log_(absl::StrCat("retention: removed ", report.removed.size(), " artifacts, ",
                      report.bytes_removed, " bytes; held: ", held,
                      report.errors.empty() ? "" : "; errors: ",
                      report.errors.empty() ? "" : report.errors.front()));
  }
  return report;
}

JanitorLoop::JanitorLoop(Janitor janitor, double period_s)
    : janitor_(std::move(janitor)), period_s_(period_s) {
  thread_ = std::thread([this] { Loop(); });
}

JanitorLoop::~JanitorLoop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

JanitorReport JanitorLoop::last() const {
  std::lock_guard<std::mutex> lock(mu_);
  return last_;
}

JanitorReport JanitorLoop::RunNow() {
  JanitorReport r;
  {
    std::lock_guard<std::mutex> run(run_mu_);
    r = janitor_.RunOnce(absl::Now());
  }
  std::lock_guard<std::mutex> lock(mu_);
  last_ = r;
  return r;
}

void JanitorLoop::Loop() {
  const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(period_s_));
  std::unique_lock<std::mutex> lock(mu_);
  while (!stop_) {
    lock.unlock();
    (void)RunNow();
    lock.lock();
    cv_.wait_for(lock, period, [this] { return stop_; });
  }
}

}  // namespace inkcell
