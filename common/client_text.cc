#include "common/client_text.h"

#include "absl/strings/str_cat.h"

namespace inkcell {

std::string ClientText(absl::string_view text, std::size_t max_bytes) {
  std::size_t n = text.size() <= max_bytes ? text.size() : max_bytes;
  // Never end inside a multi-byte UTF-8 sequence: back up over continuation bytes (10xxxxxx) and
  // the lead byte they belong to.
  if (n < text.size()) {
    std::size_t k = n;
    while (k > 0 && (static_cast<unsigned char>(text[k]) & 0xC0) == 0x80) --k;
    n = k;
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
