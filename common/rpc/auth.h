// Bearer tokens and roles, deny by default.
//
// A token file has one token per line: `ROLE TOKEN [NAME] [expires=TIME]` (whitespace-
// separated), ROLE one of mes, operator, admin, plant (the plant's view across cells: reads
// only), TIME an RFC 3339 UTC time after which the token is refused (UNAUTHENTICATED "token
// expired"). A line whose first non-blank character is '#' is a comment; a '#' anywhere else is
// refused (never a silent cut: "TOKEN#x" would otherwise authenticate its prefix). Tokens are
// kMinTokenLength (32) to 4096 printable ASCII characters without '#', e.g.
// `openssl rand -hex 16`:
//
//   # role   token                              name
//   mes       9f1c...e2   mes-line-3
//   operator  77ab...01   shift-lead   expires=2027-03-01T06:00:00Z
//
// Rotation: the server reloads the file when it changes (server.h); a new table replaces the old
// one in one step (TokenTable::Replace), so a call sees either table whole. A file that no longer
// parses is refused and the old table stays (logged).
//
// A client sends `authorization: Bearer TOKEN` metadata (grpc::AccessTokenCredentials does).
// Each service declares which roles may call each of its methods (a MethodRoles table); a method
// missing from the table is refused for everybody. The health and reflection services are open
// (orchestrator probes send no tokens). Errors: UNAUTHENTICATED for a missing, malformed or
// unknown token; PERMISSION_DENIED for a known token whose role the method does not allow.
//
//   inkcell::rpc::MethodRoles roles = {
//       {"/inkcell.v1.ScanService/ProcessScan", {Role::kOperator, Role::kAdmin}}};
//   absl::Status s = inkcell::rpc::Authorize(tokens, roles, method, "Bearer 9f1c...e2");
//
// The check runs in a grpc::AuthMetadataProcessor on TLS servers (see server.h); tokens are
// refused without TLS (ServerOptions::Validate).
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"

namespace inkcell::rpc {

enum class Role { kMes, kOperator, kAdmin, kPlant };

/// "mes", "operator", "admin", "plant" → Role; INVALID_ARGUMENT otherwise.
absl::StatusOr<Role> ParseRole(absl::string_view name);
const char* RoleName(Role role);

/// Full method name ("/inkcell.v1.ScanService/UploadScan") → the roles that may call it.
using MethodRoles = absl::flat_hash_map<std::string, std::vector<Role>>;

/// True for the methods every caller may use without a token (health, reflection).
bool IsPublicMethod(absl::string_view method);

/// Shortest token a token file may hold.
inline constexpr std::size_t kMinTokenLength = 32;

/// Who a token belongs to.
struct TokenIdentity {
  Role role = Role::kMes;
  std::string name;  ///< from the file's third column, or "<role>-<line>"
  absl::Time expires = absl::InfiniteFuture();  ///< from expires=TIME
};

/// The tokens of a --tokens file. Looked up by the token's SHA-256, so the lookup time says
/// nothing about how close a guess was. Thread-safe: Find may run while Replace swaps the table.
class TokenTable {
 public:
  TokenTable();
  TokenTable(TokenTable&&) noexcept;
  TokenTable& operator=(TokenTable&&) noexcept;
  ~TokenTable();

  /// Parses the file format above. INVALID_ARGUMENT naming the line for a bad role, a missing
  /// token, a token shorter than kMinTokenLength, longer than 4096 or with a '#' or a
  /// non-printable character, extra columns, a malformed expires=, or a duplicate (messages
  /// never quote a token).
  static absl::StatusOr<TokenTable> Parse(absl::string_view text);
  /// Reads and parses a file (NOT_FOUND when missing).
  static absl::StatusOr<TokenTable> Load(const std::string& path);

  /// The identity of `token` (also when expired: Authorize says so), or nullopt.
  std::optional<TokenIdentity> Find(absl::string_view token) const;
  std::size_t size() const;
  /// Takes `other`'s tokens in one step (calls in flight see the old or the new table).
  void Replace(TokenTable&& other);

 private:
  using Map = absl::flat_hash_map<std::string, TokenIdentity>;
  mutable std::mutex mu_;
  std::shared_ptr<const Map> by_hash_;
};

/// Reloads a tokens file into a TokenTable when the file changes (another inode, size or
/// modification time: an editor's save, a rename into place, a Kubernetes Secret's symlink swap).
/// Poll() is cheap (one stat) and meant to run every second or so.
class TokenFileWatcher {
 public:
  /// `table` must outlive the watcher; its current contents are taken as the file's.
  TokenFileWatcher(std::string path, TokenTable* table);
  /// Reloads when the file changed since the last load: true and OK when the table was replaced;
  /// false and OK when nothing changed; false and the error when the new file is unreadable or
  /// does not parse (the old table stays; the same broken file is not reported twice).
  absl::StatusOr<bool> Poll();

 private:
  std::string path_;
  TokenTable* table_;
  struct Stamp {
    std::uint64_t dev = 0, ino = 0, size = 0;
    std::int64_t mtime_ns = 0;
    bool operator==(const Stamp&) const = default;
  };
  Stamp loaded_, refused_;
  static Stamp StampOf(const std::string& path);
};

/// The decision for one call of `method` whose `authorization` metadata is `authorization`
/// (empty when absent), at time `now`. OK, UNAUTHENTICATED (also for an expired token) or
/// PERMISSION_DENIED (messages never echo tokens).
absl::Status Authorize(const TokenTable& tokens, const MethodRoles& roles, absl::string_view method,
                       absl::string_view authorization, absl::Time now = absl::Now());

struct AuthThrottleOptions {
  int free_failures = 3;           ///< failures a peer may have before it is locked out
  double first_penalty_s = 1.0;    ///< lockout after the first failure beyond those
  double max_penalty_s = 60.0;     ///< doubling stops here
  double forget_after_s = 600.0;   ///< a peer's failures are forgotten after this long quiet
  double global_burst = 50;        ///< failures over all peers before the global lockout
  double global_per_s = 10;        ///< ... and its refill rate
  std::size_t max_peers = 10'000;  ///< peers remembered (then only the global budget counts)
  /// Empty = std::chrono::steady_clock::now (tests inject one).
  std::function<std::chrono::steady_clock::time_point()> clock = {};
};

/// Per-peer and global back-off after failed authentication (see above). Thread-safe; every
/// call is a map lookup under a mutex.
class AuthThrottle {
 public:
  explicit AuthThrottle(AuthThrottleOptions options = {});

  /// OK, or UNAUTHENTICATED "too many failed authentications ...; retry in N s" while `peer`
  /// is locked out.
  absl::Status Check(absl::string_view peer);
  /// The outcome of one token check of `peer` (true: the token was known, whatever its role).
  void Record(absl::string_view peer, bool authenticated);

 private:
  struct Peer {
    int failures = 0;
    bool ever_ok = false;
    std::chrono::steady_clock::time_point last_failure{}, locked_until{};
  };
  std::chrono::steady_clock::time_point Now() const;
  void RefillLocked(std::chrono::steady_clock::time_point now);

  const AuthThrottleOptions options_;
  std::mutex mu_;
  absl::flat_hash_map<std::string, Peer> peers_;
  double budget_;
  std::chrono::steady_clock::time_point budget_time_{};
};

}  // namespace inkcell::rpc
