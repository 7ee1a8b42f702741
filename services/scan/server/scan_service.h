// inkcell.v1.ScanService over gRPC (callback API): UploadScan as a client-streaming reactor that
// checks the header, chunk sizes, running byte total and SHA-256 while it streams to disk, within
// the bounds of ScanUploadOptions (streams open at once, idle timeout, declared size), and
// ProcessScan, which runs the scan stage on the server's bounded worker pool. Storage, ids and
// the stage call live in scan_store.h; this file only translates protos and statuses.
//
//   auto server = inkcell::rpc::Server::Create(server_options, "inkcell-scand");
//   auto scan = inkcell::scan_server::MakeScanService(store_options, &(*server)->pool());
//   (*server)->AddService(*std::move(scan), inkcell::scan_server::kScanServiceName,
//                         inkcell::scan_server::ScanServiceRoles());
#pragma once

#include <cstdint>
#include <memory>

#include "absl/status/statusor.h"
#include "common/rpc/auth.h"
#include "common/rpc/worker_pool.h"
#include "grpcpp/impl/service_type.h"
#include "services/scan/server/scan_store.h"

namespace inkcell::scan_server {

/// The proto service name, for health.
inline constexpr char kScanServiceName[] = "inkcell.v1.ScanService";

/// Largest chunk UploadScan accepts (the API says ≤ 1 MiB); bigger ones get INVALID_ARGUMENT.
inline constexpr std::size_t kMaxChunkBytes = std::size_t{1} << 20;

/// Bounds of UploadScan streams. Each open stream holds a temporary file and its descriptor, so
/// at most max_streams × max_upload_bytes of disk (2 GiB by default) is ever held by uploads.
struct ScanUploadOptions {
  /// UploadScan streams open at once; more are RESOURCE_EXHAUSTED at once.
  int max_streams = 8;
  /// A stream that sends nothing for this long is cancelled (the client sees CANCELLED) and its
  /// temporary file removed (s).
  double idle_timeout_s = 30;
  /// Largest header.total_bytes an upload may declare; larger is RESOURCE_EXHAUSTED before any
  /// file is made. 256 MiB holds the largest cloud --max-points allows (20 M points × 12 bytes).
  std::uint64_t max_upload_bytes = std::uint64_t{256} << 20;

  /// INVALID_ARGUMENT naming the flag: --max-upload-streams 1–1024, --upload-idle-timeout
  /// 0.1–3600 s, --max-upload-bytes ≥ 1.
  absl::Status Validate() const;
};

/// Who may call what when tokens are on: the stage services are for the job service and for
/// engineering use, so operator and admin; MES goes through the job service.
rpc::MethodRoles ScanServiceRoles();

/// Prepares the data directory (see scan_store.h) and makes the service. `pool` must outlive
/// it (rpc::Server guarantees that for its own pool).
absl::StatusOr<std::unique_ptr<grpc::Service>> MakeScanService(
    const ScanStoreOptions& options, rpc::WorkerPool* pool, const ScanUploadOptions& uploads = {});

}  // namespace inkcell::scan_server
