// inkcell.v1.InspectionService over gRPC (callback API): Inspect reads the before/after images
// (file paths or inline bytes), runs the inspection stage (services/inspection/core) on the
// server's bounded worker pool and answers with the report; optionally it writes the overlay PNG.
// No algorithm lives here: this file translates protos and statuses.
//
//   auto server = inkcell::rpc::Server::Create(options, "inkcell-inspectd");
//   (*server)->AddService(inkcell::inspection_server::MakeInspectionService({},
//   &(*server)->pool()),
//                         inkcell::inspection_server::kInspectionServiceName,
//                         inkcell::inspection_server::InspectionServiceRoles());
#pragma once

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "common/rpc/auth.h"
#include "common/rpc/worker_pool.h"
#include "grpcpp/impl/service_type.h"
#include "inkcell/v1/inspection.pb.h"

namespace inkcell::inspection_server {

inline constexpr char kInspectionServiceName[] = "inkcell.v1.InspectionService";

struct InspectionServiceOptions {
  /// Image paths and the overlay path must lie under this directory (empty: any path).
  std::string file_root;
  /// ONNX segmentation model for every request (empty: classical segmentation).
  std::string model_path;
};

/// The stage services are for the job service and engineering use: operator and admin.
rpc::MethodRoles InspectionServiceRoles();

/// The work of one Inspect call, without gRPC: INVALID_ARGUMENT naming the field (before.path,
/// after.data, recipe, overlay_png_path) for bad input; the stage's errors otherwise
/// (FAILED_PRECONDITION when registration fails).
absl::StatusOr<v1::InspectionReport> RunInspect(const v1::InspectRequest& request,
                                                const InspectionServiceOptions& options);

/// The service; `pool` must outlive it.
std::unique_ptr<grpc::Service> MakeInspectionService(const InspectionServiceOptions& options,
                                                     rpc::WorkerPool* pool);

}  // namespace inkcell::inspection_server
