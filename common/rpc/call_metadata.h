// Per-call metadata the inkcell services read for their logs: a caller (the job service) sets
//   ctx.AddMetadata(inkcell::rpc::kJobIdMetadata, job_id);
// on its ClientContext, and every stage service logs that job_id with the call.
//
//   std::string job = inkcell::rpc::ClientMetadata(*server_ctx, inkcell::rpc::kJobIdMetadata);
#pragma once

#include <string>

#include "absl/strings/string_view.h"
#include "grpcpp/server_context.h"

namespace inkcell::rpc {

/// The job a call works for (logged as job_id).
inline constexpr char kJobIdMetadata[] = "inkcell-job-id";
/// The ball a call concerns, when the request itself has no ball_id field.
inline constexpr char kBallIdMetadata[] = "inkcell-ball-id";

/// The first value of client metadata `key` (lower-case), or "" (at most 128 characters kept).
std::string ClientMetadata(const grpc::ServerContextBase& ctx, absl::string_view key);

}  // namespace inkcell::rpc
