// Identifiers a client names things by — ball ids, job ids, recipe names — and how they are
// checked. Ids are never paths: one rule for all of them, so that an id can be used as a file
// name component (it cannot be empty, ".", "..", contain '/' or start with '-') and fits in a
// log line or a gRPC metadata value.
//
//   Rule: 1–64 characters of [A-Za-z0-9._-], the first a letter or a digit.
//
//   INKCELL_RETURN_IF_ERROR(ValidateId("ball_id", req.ball_id()));
//
// Request ids (idempotency keys) are opaque and never used as names: 1–128 printable ASCII
// characters. Every error quotes at most 200 characters of the input (ClientText, client_text.h).
#pragma once

#include <cstddef>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace inkcell {

inline constexpr std::size_t kMaxIdLength = 64;
inline constexpr std::size_t kMaxRequestIdLength = 128;
/// Whether `id` follows the rule above.
bool IsValidId(absl::string_view id);

/// OK, or INVALID_ARGUMENT "FIELD: ..." saying what is wrong and quoting a bounded prefix.
absl::Status ValidateId(absl::string_view field, absl::string_view id);

/// 1–128 printable ASCII characters (0x21–0x7E); INVALID_ARGUMENT naming `field` otherwise.
absl::Status ValidateRequestId(absl::string_view field, absl::string_view id);

}  // namespace inkcell
