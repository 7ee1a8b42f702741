// rpc::OffloadUnary: the one way a unary handler of an inkcell service runs its work on the
// server's bounded worker pool (worker_pool.h) and finishes its call, so that every server
// answers and logs alike:
//   - pool full: RESOURCE_EXHAUSTED at once (UNAVAILABLE once shutdown began); the work never runs;
//   - before the work starts (the call may have waited in the queue) and again after it ends, a
//     call past its deadline ends DEADLINE_EXCEEDED and one the client cancelled ends CANCELLED —
//     the codes a gRPC client reports itself in those cases (the deadline is checked first: a
//     call past its deadline is also cancelled on the server side). A call refused before the
//     start never runs its work; one cut short while it ran has its result dropped;
//   - work that throws ends INTERNAL through the pool's on_exception path (the worker lives on);
//   - one log line per call with method, job_id (call metadata), ball_id, code and duration
//     (ms, from the handler's entry): "call done" at info (debug for reads that clients poll) or
//     "call failed" at warning with the error message as detail.
//
//   grpc::ServerUnaryReactor* PlanPath(grpc::CallbackServerContext* ctx,
//                                      const v1::PlanPathRequest* req,
//                                      v1::PlanPathResponse* resp) override {
//     if (req->scan_result_id().empty()) {
//       return rpc::RefuseUnary(ctx, {.method = "PlanPath"}, absl::InvalidArgumentError("..."));
//     }
//     return rpc::OffloadUnary(ctx, *pool_, {.method = "PlanPath"},
//                              [this, req, resp](std::string* note) -> absl::Status {
//                                ...fill *resp...;
//                                *note = plan_id;  // detail of the "call done" line
//                                return absl::OkStatus();
//                              });
//   }
//
// The request and response stay valid until the call is finished, so the work may use them.
// The work must not finish the call itself.
#pragma once

#include <functional>
#include <string>

#include "absl/status/status.h"
#include "common/rpc/worker_pool.h"
#include "grpcpp/server_context.h"
#include "grpcpp/support/server_callback.h"

namespace inkcell::rpc {

/// What the log line of a call names.
struct UnaryCall {
  std::string method = {};   ///< the RPC's name, "ProcessScan"
  std::string ball_id = {};  ///< the ball it concerns; empty: the call's kBallIdMetadata, if any
  /// A read that clients poll (GetJob): "call done" is logged at debug, failures as usual.
  bool polled = false;
};

/// The work of one call: fills the response and returns the call's status. `note` may be set to a
/// short text for the detail of the "call done" line ("plan-1f2e (stored)").
using UnaryWork = std::function<absl::Status(std::string* note)>;

/// Runs `work` on `pool` for the call `ctx` and finishes the call (see above). Returns the
/// reactor the handler returns.
grpc::ServerUnaryReactor* OffloadUnary(grpc::CallbackServerContext* ctx, WorkerPool& pool,
                                       UnaryCall call, UnaryWork work);
/// The same, for work without a note.
grpc::ServerUnaryReactor* OffloadUnary(grpc::CallbackServerContext* ctx, WorkerPool& pool,
                                       UnaryCall call, std::function<absl::Status()> work);

/// Finishes the call at once with `status` (a request refused before any work is queued), logged
/// as OffloadUnary logs.
grpc::ServerUnaryReactor* RefuseUnary(grpc::CallbackServerContext* ctx, const UnaryCall& call,
                                      const absl::Status& status);

}  // namespace inkcell::rpc
