// inkcell-scand: the scan service daemon (inkcell.v1.ScanService). See common/rpc/server.h for
// the shared flags (--listen, TLS, tokens, limits, pool), common/rpc/daemon_main.h for start-up,
// shutdown and exit statuses, and scan_store.h for the data layout.
//
//   inkcell-scand --listen 127.0.0.1:7001 --data-dir /var/lib/inkcell
//   # prints "listening on 127.0.0.1:7001"; SIGTERM → graceful shutdown, exit 0
#include "common/allocator_tuning.h"
#include "common/rpc/daemon_main.h"
#include "services/scan/server/scan_service.h"

int main(int argc, char** argv) {
  // Large images/clouds: transparent huge pages and freed memory kept in the process (first
  // touches of fresh pages are expensive; see common/allocator_tuning.h).
  inkcell::ReexecWithHugePageHeap(argv);
  inkcell::KeepFreedMemoryInProcess();
  inkcell::rpc::Daemon daemon("inkcell-scand",
                              "The scan service: uploads, and raw scan -> sphere, ball frame and "
                              "groove points (inkcell.v1.ScanService).");
  inkcell::scan_server::ScanStoreOptions store;
  store.data_dir = "inkcell-data";
  inkcell::rpc::FlagSet& flags = daemon.flags();
  flags.AddString("data-dir", &store.data_dir, "uploads and results (DIR/uploads, DIR/scans)");
  flags.AddUint64("max-points", &store.max_points, "largest accepted scan, points");
  flags.AddUint64("max-file-bytes", &store.max_file_bytes,
                  "largest accepted whole-file upload or file_path source, bytes");
  flags.AddString("file-root", &store.file_root,
                  "file_path sources are opened beneath this directory only (default "
                  "DATA_DIR/files, created)");
  inkcell::scan_server::ScanUploadOptions uploads;
  flags.AddInt("max-upload-streams", &uploads.max_streams,
               "UploadScan streams open at once; more get RESOURCE_EXHAUSTED");
  flags.AddDouble("upload-idle-timeout", &uploads.idle_timeout_s,
                  "seconds an UploadScan stream may send nothing before it is cancelled and its "
                  "temporary file removed");
  flags.AddUint64("max-upload-bytes", &uploads.max_upload_bytes,
                  "largest total_bytes an upload may declare; larger gets RESOURCE_EXHAUSTED");
  if (std::optional<int> exit = daemon.ParseFlags(argc, argv)) return *exit;
  auto server = daemon.CreateServer();
  if (!server.ok()) return daemon.Fail(server.status());
  auto service = inkcell::scan_server::MakeScanService(store, &(*server)->pool(), uploads);
  if (!service.ok()) return daemon.Fail(service.status());
  (*server)->AddService(*std::move(service), inkcell::scan_server::kScanServiceName,
                        inkcell::scan_server::ScanServiceRoles());
  return daemon.Serve(**server);
}
