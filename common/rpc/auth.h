// Bearer tokens and roles, deny by default.
//
// A token file has one token per line: `ROLE TOKEN [NAME]` (whitespace-separated; '#' starts a
// comment), ROLE one of mes, operator, admin:
//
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

#include <string>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace inkcell::rpc {

enum class Role { kMes, kOperator, kAdmin };

/// "mes", "operator", "admin" → Role; INVALID_ARGUMENT otherwise.
absl::StatusOr<Role> ParseRole(absl::string_view name);
const char* RoleName(Role role);

/// Full method name ("/inkcell.v1.ScanService/UploadScan") → the roles that may call it.
using MethodRoles = absl::flat_hash_map<std::string, std::vector<Role>>;

/// True for the methods every caller may use without a token (health, reflection).
bool IsPublicMethod(absl::string_view method);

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
  /// token, a token shorter than 16 characters or a duplicate.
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

}  // namespace inkcell::rpc
