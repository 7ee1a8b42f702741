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
/// Server initial metadata a client stream gets once the server has admitted it under its stream
/// cap (value "admitted"); a refused stream ends RESOURCE_EXHAUSTED without it. A client can wait
/// for it (ClientWriter::WaitForInitialMetadata) before it sends a large upload.
inline constexpr char kStreamAdmittedMetadata[] = "inkcell-stream";

/// The first value of client metadata `key` (lower-case), or "" (at most 128 characters kept).
std::string ClientMetadata(const grpc::ServerContextBase& ctx, absl::string_view key);

}  // namespace inkcell::rpc
