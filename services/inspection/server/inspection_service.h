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
#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "common/rpc/auth.h"
#include "common/rpc/worker_pool.h"
#include "grpcpp/impl/service_type.h"
#include "inkcell/v1/inspection.pb.h"
#include "services/inspection/core/groove_model.h"

namespace inkcell::inspection_server {

inline constexpr char kInspectionServiceName[] = "inkcell.v1.InspectionService";
/// The file root when none is configured, relative to the daemon's working directory.
inline constexpr char kDefaultFileRoot[] = "inkcell-data/files";

struct InspectionServiceOptions {
  /// Image paths, recipe files and the overlay path are opened beneath this directory and
  /// nowhere else (common/file_root.h). Empty = kDefaultFileRoot.
  std::string file_root;
  /// ONNX segmentation model for every request (empty: classical segmentation).
  std::string model_path;
  /// The station camera's calibration (--camera-calibration): requests that carry the scan's
  /// grooves and the ball's pose in the cell (InspectRequest.groove_model_json, t_w_b) are
  /// judged against the grooves projected through it. Unset: such requests are judged from the
  /// images alone (metric groove_model_used 0).
  std::optional<inspection::CameraCalibration> camera_calibration;

  /// `file_root`, or kDefaultFileRoot when that is empty.
  std::string EffectiveFileRoot() const {
    return file_root.empty() ? std::string(kDefaultFileRoot) : file_root;
  }
};

/// Creates the default file root when it is the one in force; INVALID_ARGUMENT / NOT_FOUND
/// naming --file-root when a configured root is missing or not a directory.
absl::Status PrepareFileRoot(const InspectionServiceOptions& options);

/// The stage services are for the job service and engineering use: operator and admin.
rpc::MethodRoles InspectionServiceRoles();

/// The work of one Inspect call, without gRPC: INVALID_ARGUMENT naming the field (before.path,
/// after.data, recipe, overlay_png_path) for bad input (a path outside the file root, a FIFO or
/// device, an image whose header declares too many pixels); NOT_FOUND for a missing image; the
/// stage's errors otherwise (FAILED_PRECONDITION when registration fails).
absl::StatusOr<v1::InspectionReport> RunInspect(const v1::InspectRequest& request,
                                                const InspectionServiceOptions& options);

/// The service; `pool` must outlive it.
std::unique_ptr<grpc::Service> MakeInspectionService(const InspectionServiceOptions& options,
                                                     rpc::WorkerPool* pool);

}  // namespace inkcell::inspection_server
