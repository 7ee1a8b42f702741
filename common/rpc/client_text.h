// Client-derived text in error messages and logs, bounded: an id, a path or a reason a client
// sent is quoted through ClientText, so a 10 000-character id can neither overflow the client's
// metadata limit (grpc-message travels in a header) nor flood the logs.
//
//   return absl::InvalidArgumentError(
//       absl::StrCat("plan_id: '", inkcell::rpc::ClientText(req.plan_id()), "' is unknown"));
#pragma once

#include <cstddef>
#include <string>

#include "absl/strings/string_view.h"

namespace inkcell::rpc {

/// Longest client-derived text quoted in a message, in bytes (before the truncation note).
inline constexpr std::size_t kMaxClientText = 200;

/// `text` with control characters and bytes that are not UTF-8 replaced by '?', cut to at most
/// kMaxClientText bytes (at a character boundary) with "...(N bytes)" appended when it was
/// longer. Printable text up to the limit comes back unchanged.
std::string ClientText(absl::string_view text);

}  // namespace inkcell::rpc
