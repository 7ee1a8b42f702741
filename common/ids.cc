#include "common/ids.h"

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "common/client_text.h"

namespace inkcell {

namespace {

bool IdChar(char c) { return absl::ascii_isalnum(c) || c == '.' || c == '_' || c == '-'; }

}  // namespace

bool IsValidId(absl::string_view id) {
  if (id.empty() || id.size() > kMaxIdLength || !absl::ascii_isalnum(id[0])) return false;
  for (char c : id) {
    if (!IdChar(c)) return false;
  }
  return true;
}

absl::Status ValidateId(absl::string_view field, absl::string_view id) {
  if (id.empty()) return absl::InvalidArgumentError(absl::StrCat(field, ": empty"));
  if (id.size() > kMaxIdLength) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": '", ClientText(id, 32),
                                                   "' is longer than ", kMaxIdLength,
                                                   " characters (", id.size(), ")"));
  }
  if (!absl::ascii_isalnum(id[0])) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ": '", ClientText(id), "' must start with a letter or a digit"));
  }
  for (char c : id) {
    if (!IdChar(c)) {
      return absl::InvalidArgumentError(
          absl::StrCat(field, ": '", ClientText(id),
                       "' has a character outside A-Z a-z 0-9 . _ - (ids are never paths)"));
    }
  }
  return absl::OkStatus();
}

absl::Status ValidateRequestId(absl::string_view field, absl::string_view id) {
  if (id.empty() || id.size() > kMaxRequestIdLength) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ": must be 1–", kMaxRequestIdLength, " characters, got ", id.size()));
  }
  for (char c : id) {
    if (c < 0x21 || c > 0x7e) {
      return absl::InvalidArgumentError(
          absl::StrCat(field, ": '", ClientText(id), "' has a character outside printable ASCII"));
    }
  }
  return absl::OkStatus();
}

}  // namespace inkcell
