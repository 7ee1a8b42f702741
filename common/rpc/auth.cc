#include "common/rpc/auth.h"

#include <algorithm>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "common/file_util.h"
#include "common/sha256.h"

namespace inkcell::rpc {

absl::StatusOr<Role> ParseRole(absl::string_view name) {
  if (name == "mes") return Role::kMes;
  if (name == "operator") return Role::kOperator;
  if (name == "admin") return Role::kAdmin;
  return absl::InvalidArgumentError(
      absl::StrCat("role '", name, "' is not one of mes, operator, admin"));
}

const char* RoleName(Role role) {
  switch (role) {
    case Role::kMes:
      return "mes";
    case Role::kOperator:
      return "operator";
    case Role::kAdmin:
      return "admin";
  }
  return "?";
}

bool IsPublicMethod(absl::string_view method) {
  return absl::StartsWith(method, "/grpc.health.v1.Health/") ||
         absl::StartsWith(method, "/grpc.reflection.v1alpha.ServerReflection/") ||
         absl::StartsWith(method, "/grpc.reflection.v1.ServerReflection/");
}

absl::StatusOr<TokenTable> TokenTable::Parse(absl::string_view text) {
  TokenTable table;
  int line_no = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++line_no;
    if (const std::size_t hash = line.find('#'); hash != absl::string_view::npos) {
      line = line.substr(0, hash);
    }
    const std::vector<absl::string_view> cols =
        absl::StrSplit(line, absl::ByAnyChar(" \t\r"), absl::SkipEmpty());
    if (cols.empty()) continue;
    const std::string where = absl::StrCat("tokens line ", line_no, ": ");
    if (cols.size() < 2 || cols.size() > 3) {
      return absl::InvalidArgumentError(absl::StrCat(where, "want 'ROLE TOKEN [NAME]'"));
    }
    absl::StatusOr<Role> role = ParseRole(cols[0]);
    if (!role.ok()) return absl::InvalidArgumentError(absl::StrCat(where, role.status().message()));
    if (cols[1].size() < 16) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, "token is ", cols[1].size(), " characters; use at least 16"));
    }
    TokenIdentity id{*role, cols.size() == 3 ? std::string(cols[2])
                                             : absl::StrCat(RoleName(*role), "-", line_no)};
    if (!table.by_hash_.emplace(Sha256Hex(cols[1]), std::move(id)).second) {
      return absl::InvalidArgumentError(absl::StrCat(where, "duplicate token"));
    }
  }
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

const TokenIdentity* TokenTable::Find(absl::string_view token) const {
  const auto it = by_hash_.find(Sha256Hex(token));
  return it == by_hash_.end() ? nullptr : &it->second;
}

absl::Status Authorize(const TokenTable& tokens, const MethodRoles& roles, absl::string_view method,
                       absl::string_view authorization) {
  if (IsPublicMethod(method)) return absl::OkStatus();
  if (authorization.empty()) {
    return absl::UnauthenticatedError(
        "no 'authorization' metadata; send 'authorization: Bearer TOKEN'");
  }
  if (authorization.size() < 7 || !absl::EqualsIgnoreCase(authorization.substr(0, 7), "bearer ")) {
    return absl::UnauthenticatedError("'authorization' metadata is not 'Bearer TOKEN'");
  }
  const TokenIdentity* id = tokens.Find(absl::StripAsciiWhitespace(authorization.substr(7)));
  if (id == nullptr) return absl::UnauthenticatedError("unknown bearer token");
  const auto it = roles.find(method);
  if (it == roles.end() ||
      std::find(it->second.begin(), it->second.end(), id->role) == it->second.end()) {
    return absl::PermissionDeniedError(
        absl::StrCat("role '", RoleName(id->role), "' (", id->name, ") may not call ", method));
  }
  return absl::OkStatus();
}

}  // namespace inkcell::rpc
