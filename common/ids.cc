#include "common/ids.h"

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"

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
    return absl::InvalidArgumentError(absl::StrCat(field, ": '", QuoteInput(id, 32),
                                                   "' is longer than ", kMaxIdLength,
                                                   " characters (", id.size(), ")"));
  }
  if (!absl::ascii_isalnum(id[0])) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ": '", QuoteInput(id), "' must start with a letter or a digit"));
  }
  for (char c : id) {
    if (!IdChar(c)) {
      return absl::InvalidArgumentError(
          absl::StrCat(field, ": '", QuoteInput(id),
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
          absl::StrCat(field, ": '", QuoteInput(id), "' has a character outside printable ASCII"));
    }
  }
  return absl::OkStatus();
}

std::string QuoteInput(absl::string_view text, std::size_t max_chars) {
  std::size_t n = text.size() <= max_chars ? text.size() : max_chars;
  // Back up to the start of a UTF-8 sequence, so the cut leaves valid text.
  if (n < text.size()) {
    while (n > 0 && (static_cast<unsigned char>(text[n]) & 0xC0) == 0x80) --n;
  }
  std::string out;
  out.reserve(n + 24);
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    out.push_back(c < 0x20 || c == 0x7F ? '?' : static_cast<char>(c));
  }
  if (n < text.size()) absl::StrAppend(&out, "…(", text.size(), " bytes)");
  return out;
}

}  // namespace inkcell
