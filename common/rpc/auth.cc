#include "common/rpc/auth.h"

#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "common/client_text.h"
#include "common/file_util.h"
#include "common/sha256.h"

namespace inkcell::rpc {

absl::StatusOr<Role> ParseRole(absl::string_view name) {
  if (name == "mes") return Role::kMes;
  if (name == "operator") return Role::kOperator;
  if (name == "admin") return Role::kAdmin;
  if (name == "plant") return Role::kPlant;
  return absl::InvalidArgumentError(
      absl::StrCat("role '", name, "' is not one of mes, operator, admin, plant"));
}

const char* RoleName(Role role) {
  switch (role) {
    case Role::kMes:
      return "mes";
    case Role::kOperator:
      return "operator";
    case Role::kAdmin:
      return "admin";
    case Role::kPlant:
      return "plant";
  }
  return "?";
}

bool IsPublicMethod(absl::string_view method) {
  return absl::StartsWith(method, "/grpc.health.v1.Health/") ||
         absl::StartsWith(method, "/grpc.reflection.v1alpha.ServerReflection/") ||
         absl::StartsWith(method, "/grpc.reflection.v1.ServerReflection/");
}

TokenTable::TokenTable() : by_hash_(std::make_shared<const Map>()) {}
TokenTable::TokenTable(TokenTable&& o) noexcept : by_hash_(std::make_shared<const Map>()) {
  Replace(std::move(o));
}
TokenTable& TokenTable::operator=(TokenTable&& o) noexcept {
  if (this != &o) Replace(std::move(o));
  return *this;
}
TokenTable::~TokenTable() = default;

void TokenTable::Replace(TokenTable&& other) {
  std::shared_ptr<const Map> next;
  {
    std::lock_guard<std::mutex> lock(other.mu_);
    next = std::exchange(other.by_hash_, std::make_shared<const Map>());
  }
  std::lock_guard<std::mutex> lock(mu_);
  by_hash_ = std::move(next);
}

std::size_t TokenTable::size() const {
  std::lock_guard<std::mutex> lock(mu_);
  return by_hash_->size();
}

absl::StatusOr<TokenTable> TokenTable::Parse(absl::string_view text) {
  Map map;
  int line_no = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++line_no;
    // A comment only when '#' opens the line: a '#' inside a token must never cut it short.
    if (absl::StartsWith(absl::StripLeadingAsciiWhitespace(line), "#")) continue;
    const std::vector<absl::string_view> cols =
        absl::StrSplit(line, absl::ByAnyChar(" \t\r"), absl::SkipEmpty());
    if (cols.empty()) continue;
    const std::string where = absl::StrCat("tokens line ", line_no, ": ");
    absl::Time expires = absl::InfiniteFuture();
    std::vector<absl::string_view> rest(cols.begin() + std::min<std::size_t>(cols.size(), 2),
                                        cols.end());
    if (!rest.empty() && absl::StartsWith(rest.back(), "expires=")) {
      std::string err;
      if (!absl::ParseTime(absl::RFC3339_full, rest.back().substr(8), &expires, &err)) {
        return absl::InvalidArgumentError(
            absl::StrCat(where, "expires= is not an RFC 3339 time (2027-03-01T06:00:00Z)"));
      }
      rest.pop_back();
    }
    if (cols.size() < 2 || rest.size() > 1) {
      return absl::InvalidArgumentError(
          absl::StrCat(where,
                       "want 'ROLE TOKEN [NAME] [expires=TIME]' (a '#' comment must be on a "
                       "line of its own)"));
    }
    absl::StatusOr<Role> role = ParseRole(cols[0]);
    if (!role.ok()) return absl::InvalidArgumentError(absl::StrCat(where, role.status().message()));
    const absl::string_view token = cols[1];
    if (token.size() < kMinTokenLength || token.size() > 4096) {
      return absl::InvalidArgumentError(absl::StrCat(where, "token is ", token.size(),
                                                     " characters; use ", kMinTokenLength,
                                                     " to 4096 (e.g. openssl rand -hex 16)"));
    }
    for (char c : token) {
      if (c == '#' || c < 0x21 || c > 0x7e) {
        return absl::InvalidArgumentError(
            absl::StrCat(where,
                         "token has a '#' or a non-printable character; tokens are printable ASCII "
                         "without '#' ('#' starts a comment only at the start of a line)"));
      }
    }
    if (!rest.empty() && absl::StrContains(rest[0], '#')) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, "name has a '#' (a '#' comment must be on a line of its own)"));
    }
    TokenIdentity id{
        *role, !rest.empty() ? std::string(rest[0]) : absl::StrCat(RoleName(*role), "-", line_no),
        expires};
    if (!map.emplace(Sha256Hex(token), std::move(id)).second) {
      return absl::InvalidArgumentError(absl::StrCat(where, "duplicate token"));
    }
  }
  TokenTable table;
  table.by_hash_ = std::make_shared<const Map>(std::move(map));
  return table;
}

absl::StatusOr<TokenTable> TokenTable::Load(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileToString(path, std::size_t{1} << 20);
  if (!text.ok()) return text.status();
  absl::StatusOr<TokenTable> table = Parse(*text);
  if (!table.ok()) {
    return absl::Status(table.status().code(), absl::StrCat(path, ": ", table.status().message()));
  }
  return table;
}

std::optional<TokenIdentity> TokenTable::Find(absl::string_view token) const {
  std::shared_ptr<const Map> map;
  {
    std::lock_guard<std::mutex> lock(mu_);
    map = by_hash_;
  }
  const auto it = map->find(Sha256Hex(token));
  if (it == map->end()) return std::nullopt;
  return it->second;
}

TokenFileWatcher::TokenFileWatcher(std::string path, TokenTable* table)
    : path_(std::move(path)), table_(table), loaded_(StampOf(path_)) {}

TokenFileWatcher::Stamp TokenFileWatcher::StampOf(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return {};
  return {.dev = static_cast<std::uint64_t>(st.st_dev),
          .ino = static_cast<std::uint64_t>(st.st_ino),
          .size = static_cast<std::uint64_t>(st.st_size),
          .mtime_ns =
              static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1'000'000'000 + st.st_mtim.tv_nsec};
}

absl::StatusOr<bool> TokenFileWatcher::Poll() {
  const Stamp now = StampOf(path_);
  if (now == loaded_ || (now == refused_ && now.ino != 0)) return false;
  absl::StatusOr<TokenTable> next = TokenTable::Load(path_);
  if (!next.ok()) {
    if (now == refused_) return false;  // missing still: said once
    refused_ = now;
    return absl::Status(
        next.status().code(),
        absl::StrCat("--tokens: not reloaded, the old tokens stay: ", next.status().message()));
  }
  table_->Replace(*std::move(next));
  loaded_ = now;
  refused_ = {};
  return true;
}

absl::Status Authorize(const TokenTable& tokens, const MethodRoles& roles, absl::string_view method,
                       absl::string_view authorization, absl::Time now) {
  if (IsPublicMethod(method)) return absl::OkStatus();
  if (authorization.empty()) {
    return absl::UnauthenticatedError(
        "no 'authorization' metadata; send 'authorization: Bearer TOKEN'");
  }
  if (authorization.size() < 7 || !absl::EqualsIgnoreCase(authorization.substr(0, 7), "bearer ")) {
    return absl::UnauthenticatedError("'authorization' metadata is not 'Bearer TOKEN'");
  }
  const std::optional<TokenIdentity> id =
      tokens.Find(absl::StripAsciiWhitespace(authorization.substr(7)));
  if (!id.has_value()) return absl::UnauthenticatedError("unknown bearer token");
  if (now >= id->expires) {
    return absl::UnauthenticatedError(
        absl::StrCat("token ", id->name, " expired at ",
                     absl::FormatTime(absl::RFC3339_sec, id->expires, absl::UTCTimeZone())));
  }
  const auto it = roles.find(method);
  if (it == roles.end() ||
      std::find(it->second.begin(), it->second.end(), id->role) == it->second.end()) {
    return absl::PermissionDeniedError(absl::StrCat("role '", RoleName(id->role), "' (", id->name,
                                                    ") may not call ", ClientText(method)));
  }
  return absl::OkStatus();
}

AuthThrottle::AuthThrottle(AuthThrottleOptions options)
    : options_(std::move(options)), budget_(options_.global_burst), budget_time_(Now()) {}

std::chrono::steady_clock::time_point AuthThrottle::Now() const {
  return options_.clock ? options_.clock() : std::chrono::steady_clock::now();
}

void AuthThrottle::RefillLocked(std::chrono::steady_clock::time_point now) {
  const double dt = std::chrono::duration<double>(now - budget_time_).count();
  if (dt > 0) {
    budget_ = std::min(options_.global_burst, budget_ + dt * options_.global_per_s);
    budget_time_ = now;
  }
}

absl::Status AuthThrottle::Check(absl::string_view peer) {
  const auto now = Now();
  std::lock_guard<std::mutex> lock(mu_);
  RefillLocked(now);
  const auto it = peers_.find(peer);
  if (it != peers_.end() && now < it->second.locked_until) {
    const double wait = std::chrono::duration<double>(it->second.locked_until - now).count();
    return absl::UnauthenticatedError(absl::StrFormat(
        "too many failed authentications from this client; retry in %.0f s", std::ceil(wait)));
  }
  const bool known_good = it != peers_.end() && it->second.ever_ok;
  if (budget_ < 1 && !known_good) {
    const double wait = (1 - budget_) / options_.global_per_s;
    return absl::UnauthenticatedError(absl::StrFormat(
        "too many failed authentications at this server; retry in %.0f s", std::ceil(wait)));
  }
  return absl::OkStatus();
}

void AuthThrottle::Record(absl::string_view peer, bool authenticated) {
  const auto now = Now();
  std::lock_guard<std::mutex> lock(mu_);
  RefillLocked(now);
  auto it = peers_.find(peer);
  if (it == peers_.end()) {
    if (peers_.size() >= options_.max_peers) {
      // Forget the peers that are neither locked out nor known good; then, if still full,
      // this one is not remembered (the global budget still counts its failures).
      for (auto p = peers_.begin(); p != peers_.end();) {
        auto cur = p++;
        if (!cur->second.ever_ok && now >= cur->second.locked_until) peers_.erase(cur);
      }
    }
    if (peers_.size() < options_.max_peers) it = peers_.emplace(std::string(peer), Peer{}).first;
  }
  if (authenticated) {
    if (it != peers_.end()) it->second = Peer{.ever_ok = true};
    return;
  }
  budget_ = std::max(0.0, budget_ - 1);
  if (it == peers_.end()) return;
  Peer& p = it->second;
  if (p.failures > 0 &&
      std::chrono::duration<double>(now - p.last_failure).count() > options_.forget_after_s) {
    p.failures = 0;
  }
  ++p.failures;
  p.last_failure = now;
  const int beyond = p.failures - options_.free_failures;
  if (beyond > 0) {
    const double penalty =
        std::min(options_.max_penalty_s,
                 options_.first_penalty_s * std::ldexp(1.0, std::min(beyond - 1, 30)));
    p.locked_until = now + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                               std::chrono::duration<double>(penalty));
  }
}

}  // namespace inkcell::rpc
