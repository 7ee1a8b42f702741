// Client-supplied text quoted in errors, logs and job reasons, capped so a 10 000-character id
// can neither overflow a peer's metadata limit nor flood a log.
//
//   return absl::InvalidArgumentError(absl::StrCat("ball_id '", ClientText(id), "': ..."));
//
// The cap is 200 bytes of the input (never inside a UTF-8 character), then "...(N bytes)" naming
// the full length. Control characters (newlines included) and bytes that are not UTF-8 are shown
// as '?', so a quoted value is always one line of valid text.
#pragma once

#include <cstddef>
#include <string>

#include "absl/strings/string_view.h"

namespace inkcell {

/// Longest run of client input any message quotes, bytes.
inline constexpr std::size_t kMaxQuotedClientText = 200;

/// `text` made safe to quote: at most `max_bytes` of it, control characters and invalid UTF-8
/// replaced by '?', and "...(N bytes)" with the full length when it was cut. Printable text up
/// to the limit comes back unchanged.
std::string ClientText(absl::string_view text, std::size_t max_bytes = kMaxQuotedClientText);

}  // namespace inkcell
