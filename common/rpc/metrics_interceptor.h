// Request metrics of a gRPC server, recorded by a server interceptor on every call that reaches
// a service (calls the token check refuses are refused before any interceptor runs; the server
// counts them in inkcell_grpc_server_refused_total{grpc_service,grpc_method,grpc_code},
// server.h, and logs "call refused"):
//   inkcell_grpc_server_started_total{grpc_service,grpc_method,grpc_type}
//   inkcell_grpc_server_handled_total{grpc_service,grpc_method,grpc_type,grpc_code}
//   inkcell_grpc_server_handling_seconds{grpc_service,grpc_method,grpc_code}  (histogram, from
//     the call's start to the status sent, s; kLatencyBuckets)
// grpc_service is the proto name ("inkcell.v1.JobService"), grpc_method the method name,
// grpc_type "unary" / "server_stream" / "client_stream" / "bidi_stream", grpc_code the canonical
// code name ("OK", "NOT_FOUND", ...).
//
//   auto factory = inkcell::rpc::MakeMetricsInterceptorFactory(registry);   // once per server
//   if (!factory.ok()) return factory.status();
//   std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>> v;
//   v.push_back(*std::move(factory));
//   builder.experimental().SetInterceptorCreators(std::move(v));
#pragma once

#include <memory>

#include "absl/status/statusor.h"
#include "common/metrics/registry.h"
#include "grpcpp/support/server_interceptor.h"

namespace inkcell::rpc {

/// Registers the three families above on `registry` (which must outlive the server) and returns
/// the factory the server builder takes. ALREADY_EXISTS when they are registered already.
absl::StatusOr<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>>
MakeMetricsInterceptorFactory(metrics::Registry& registry);

}  // namespace inkcell::rpc
