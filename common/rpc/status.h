// absl::Status ⇄ grpc::Status. The codes are the same numbers (DESIGN.md §3: "gRPC code is the
// same code"), so the conversion is 1:1 and keeps the message.
//
//   absl::StatusOr<Foo> foo = core::MakeFoo(...);
//   if (!foo.ok()) return inkcell::rpc::ToGrpcStatus(foo.status());
//   absl::Status s = inkcell::rpc::FromGrpcStatus(stub->Call(&ctx, req, &resp));
#pragma once

#include "absl/status/status.h"
#include "grpcpp/support/status.h"

namespace inkcell::rpc {

/// Same code, same message.
grpc::Status ToGrpcStatus(const absl::Status& status);
/// Same code, same message (the error details blob is dropped).
absl::Status FromGrpcStatus(const grpc::Status& status);

}  // namespace inkcell::rpc
