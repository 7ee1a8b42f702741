// Status helpers used at every module boundary.
//
//   absl::StatusOr<Foo> MakeFoo();
//   absl::Status Use() {
//     INKCELL_ASSIGN_OR_RETURN(Foo foo, MakeFoo());
//     INKCELL_RETURN_IF_ERROR(foo.Check());
//     return absl::OkStatus();
//   }
#pragma once

#include "absl/status/status.h"
#include "absl/status/statusor.h"

#define INKCELL_STATUS_CONCAT_INNER(a, b) a##b
#define INKCELL_STATUS_CONCAT(a, b) INKCELL_STATUS_CONCAT_INNER(a, b)

/// Returns from the enclosing function when `expr` (an absl::Status) is not OK.
#define INKCELL_RETURN_IF_ERROR(expr)                  \
  do {                                                 \
    ::absl::Status inkcell_status_ = (expr);           \
    if (!inkcell_status_.ok()) return inkcell_status_; \
  } while (false)

#define INKCELL_ASSIGN_OR_RETURN_IMPL(tmp, lhs, expr) \
  auto tmp = (expr);                                  \
  if (!tmp.ok()) return tmp.status();                 \
  lhs = std::move(tmp).value()

/// Evaluates `expr` (an absl::StatusOr<T>); on error returns its status, otherwise assigns the
/// value to `lhs` (which may be a declaration).
#define INKCELL_ASSIGN_OR_RETURN(lhs, expr) \
  INKCELL_ASSIGN_OR_RETURN_IMPL(INKCELL_STATUS_CONCAT(inkcell_statusor_, __LINE__), lhs, expr)
