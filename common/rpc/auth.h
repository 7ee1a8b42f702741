// Bearer tokens and roles, deny by default.
//
// A token file has one token per line: `ROLE TOKEN [NAME]` (whitespace-separated), ROLE one of
// mes, operator, admin, plant (the plant's view across cells: reads only). A line whose first non-blank character is '#' is a comment; a '#'
// anywhere else is refused (never a silent cut: "TOKEN#x" would otherwise authenticate its
// prefix). Tokens are kMinTokenLength (32) to 4096 printable ASCII characters without '#', e.g.
// `openssl rand -hex 16`:
//
//   # role   token                              name
//   mes       9f1c...e2   mes-line-3
//   operator  77ab...01   shift-lead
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
#include <functional>
#include <mutex>
#include <string>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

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
};

/// The tokens of a --tokens file. Looked up by the token's SHA-256, so the lookup time says
/// nothing about how close a guess was.
class TokenTable {
 public:
  /// Parses the file format above. INVALID_ARGUMENT naming the line for a bad role, a missing
  /// token, a token shorter than kMinTokenLength, longer than 4096 or with a '#' or a
  /// non-printable character, extra columns, or a duplicate (messages never quote a token).
  static absl::StatusOr<TokenTable> Parse(absl::string_view text);
  /// Reads and parses a file (NOT_FOUND when missing).
  static absl::StatusOr<TokenTable> Load(const std::string& path);

  /// The identity of `token`, or nullptr.
  const TokenIdentity* Find(absl::string_view token) const;
  std::size_t size() const { return by_hash_.size(); }

 private:
  absl::flat_hash_map<std::string, TokenIdentity> by_hash_;
};

/// The decision for one call of `method` whose `authorization` metadata is `authorization`
/// (empty when absent). OK, UNAUTHENTICATED or PERMISSION_DENIED (messages never echo tokens).
absl::Status Authorize(const TokenTable& tokens, const MethodRoles& roles, absl::string_view method,
                       absl::string_view authorization);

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
