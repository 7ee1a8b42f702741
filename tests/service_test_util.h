// Helpers for the per-service integration tests: temp dirs, a cached simulated scan, in-process
// servers on 127.0.0.1:0, uploads, a reflection probe and a throwaway TLS CA (openssl CLI).
#pragma once

#include <memory>
#include <string>

#include "common/point_cloud.h"
#include "common/rpc/server.h"
#include "grpcpp/channel.h"
#include "grpcpp/support/status.h"
#include "inkcell/v1/scan.grpc.pb.h"
#include "sim/scan/scan_simulator.h"

namespace inkcell::testing {

/// A fresh directory under the test temp dir.
std::string MakeTempDir(const std::string& prefix);

/// The seed-paper ball, 100 k points in mm, seed 11: generated once per process.
const sim::SimulatedScan& SmallScan();
/// The same ball with the point density the planner needs for clean curves (200 k points;
/// at 100 k some rings break into pieces).
const sim::SimulatedScan& PlanningScan();

/// Little-endian float32 xyz bytes of a cloud (CLOUD_LAYOUT_XYZ_F32_LE).
std::string XyzBytes(const PointCloud& cloud);

/// Options for an in-process test server: loopback, port 0, a short shutdown deadline.
rpc::ServerOptions TestServerOptions();

/// A started in-process server with the scan service (data in `dir`) and, with `with_planning`,
/// the planning service (plans in `dir`, scans read from `dir`). Fails the test on error.
std::unique_ptr<rpc::Server> StartServer(const rpc::ServerOptions& options, const std::string& dir,
                                         bool with_planning);

/// An insecure channel to a loopback server.
std::shared_ptr<grpc::Channel> LoopbackChannel(int port);

/// A header for `bytes` in CLOUD_LAYOUT_XYZ_F32_LE, mm.
v1::ScanHeader HeaderFor(const std::string& scan_id, const std::string& bytes);

/// Streams header + `bytes` in chunks of `chunk_bytes` (0: no chunks); `send_header` false
/// leaves the header out.
grpc::Status Upload(v1::ScanService::Stub* stub, const v1::ScanHeader& header,
                    const std::string& bytes, std::size_t chunk_bytes,
                    v1::UploadScanResponse* response = nullptr, bool send_header = true,
                    grpc::ClientContext* context = nullptr);

/// The raw ListServiceResponse bytes of a grpc.reflection.v1alpha list_services request, or the
/// call's error.
grpc::Status ListServicesViaReflection(const std::shared_ptr<grpc::Channel>& channel,
                                       std::string* response_bytes);

/// PEM files of a throwaway CA and certificates made with the openssl CLI: ca.pem, server.pem /
/// server.key (SAN localhost, 127.0.0.1), client.pem / client.key, and a foreign CA's
/// foreign.pem / foreign.key. Empty when openssl is unavailable.
struct TestPki {
  std::string dir;
  std::string ca, server_cert, server_key, client_cert, client_key, foreign_cert, foreign_key;
};
TestPki MakeTestPki();

}  // namespace inkcell::testing
