// inkcell-scand: the scan service daemon (inkcell.v1.ScanService). See common/rpc/flags.h for
// the shared flags (--listen, TLS, tokens, limits, pool), common/rpc/daemon_main.h for start-up,
// shutdown and exit statuses, and scan_store.h for the data layout.
//
//   inkcell-scand --listen 127.0.0.1:7001 --data-dir /var/lib/inkcell
//   # prints "listening on 127.0.0.1:7001"; SIGTERM → graceful shutdown, exit 0
#include <cstdint>
#include <string>

#include "absl/flags/flag.h"
#include "common/allocator_tuning.h"
#include "common/retention_flags.h"
#include "common/rpc/daemon_main.h"
#include "common/rpc/log.h"
#include "services/scan/server/scan_service.h"

ABSL_FLAG(std::string, data_dir, "inkcell-data", "uploads and results (DIR/uploads, DIR/scans)");
ABSL_FLAG(std::uint64_t, max_points, inkcell::scan_server::ScanStoreOptions{}.max_points,
          "largest accepted scan, points");
ABSL_FLAG(std::uint64_t, max_file_bytes, inkcell::scan_server::ScanStoreOptions{}.max_file_bytes,
          "largest accepted whole-file upload or file_path source, bytes");
ABSL_FLAG(std::string, file_root, inkcell::scan_server::ScanStoreOptions{}.file_root,
          "file_path sources are opened beneath this directory only (default DATA_DIR/files, "
          "created)");
ABSL_FLAG(int, max_upload_streams, inkcell::scan_server::ScanUploadOptions{}.max_streams,
          "UploadScan streams open at once; more get RESOURCE_EXHAUSTED");
ABSL_FLAG(double, upload_idle_timeout, inkcell::scan_server::ScanUploadOptions{}.idle_timeout_s,
          "seconds an UploadScan stream may send nothing before it is cancelled and its "
          "temporary file removed");
ABSL_FLAG(std::uint64_t, max_upload_bytes,
          inkcell::scan_server::ScanUploadOptions{}.max_upload_bytes,
          "largest total_bytes an upload may declare; larger gets RESOURCE_EXHAUSTED");

int main(int argc, char** argv) {
  // Large images/clouds: freed memory kept in the process, so only the first request faults
  // its pages in (see common/allocator_tuning.h; the images set GLIBC_TUNABLES for huge pages).
  inkcell::KeepFreedMemoryInProcess();
  inkcell::rpc::Daemon daemon("inkcell-scand",
                              "The scan service: uploads, and raw scan -> sphere, ball frame and "
                              "groove points (inkcell.v1.ScanService).",
                              "inkcell-scand --listen 127.0.0.1:7001 --data-dir /var/lib/inkcell");
  inkcell::TakeRetentionFlags(daemon.command_line());
  if (std::optional<int> exit = daemon.ParseFlags(argc, argv)) return *exit;
  inkcell::scan_server::ScanStoreOptions store;
  store.data_dir = absl::GetFlag(FLAGS_data_dir);
  store.max_points = absl::GetFlag(FLAGS_max_points);
  store.max_file_bytes = absl::GetFlag(FLAGS_max_file_bytes);
  store.file_root = absl::GetFlag(FLAGS_file_root);
  inkcell::scan_server::ScanUploadOptions uploads;
  uploads.max_streams = absl::GetFlag(FLAGS_max_upload_streams);
  uploads.idle_timeout_s = absl::GetFlag(FLAGS_upload_idle_timeout);
  uploads.max_upload_bytes = absl::GetFlag(FLAGS_max_upload_bytes);
  auto server = daemon.CreateServer();
  if (!server.ok()) return daemon.Fail(server.status());
  auto service = inkcell::scan_server::MakeScanService(store, &(*server)->pool(), uploads);
  if (!service.ok()) return daemon.Fail(service.status());
  (*server)->AddService(*std::move(service), inkcell::scan_server::kScanServiceName,
                        inkcell::scan_server::ScanServiceRoles());
  (*server)->WatchFreeSpace(store.data_dir);
  auto janitor = inkcell::StartJanitorFromFlags(
      {{.kind = "uploads", .dir = store.data_dir + "/uploads", .record_suffix = ".json"},
       {.kind = "scans", .dir = store.data_dir + "/scans"}},
      [](absl::string_view line) { inkcell::rpc::Log(inkcell::rpc::LogLevel::kInfo, line); });
  if (!janitor.ok()) return daemon.Fail(janitor.status());
  return daemon.Serve(**server);
}
