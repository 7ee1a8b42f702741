// inkcell-scand: the scan service daemon (inkcell.v1.ScanService). See common/rpc/server.h for
// the shared flags (--listen, TLS, tokens, limits, pool) and scan_store.h for the data layout.
//
//   inkcell-scand --listen 127.0.0.1:7001 --data-dir /var/lib/inkcell
//   # prints "listening on 127.0.0.1:7001"; SIGTERM → graceful shutdown, exit 0
#include <cstdio>
#include <iostream>

#include "common/allocator_tuning.h"
#include "common/rpc/flags.h"
#include "common/rpc/log.h"
#include "common/rpc/server.h"
#include "services/scan/server/scan_service.h"

int main(int argc, char** argv) {
  // Large images/clouds: transparent huge pages and freed memory kept in the process (first
  // touches of fresh pages are expensive; see common/allocator_tuning.h).
  inkcell::ReexecWithHugePageHeap(argv);
  inkcell::KeepFreedMemoryInProcess();
  inkcell::rpc::BlockShutdownSignals();
  inkcell::rpc::SetLogService("inkcell-scand");
  inkcell::rpc::ServerOptions server_options;
  inkcell::scan_server::ScanStoreOptions store;
  store.data_dir = "inkcell-data";
  inkcell::rpc::FlagSet flags("inkcell-scand",
                              "The scan service: uploads, and raw scan -> sphere, ball frame and "
                              "groove points (inkcell.v1.ScanService).");
  inkcell::rpc::AddServerFlags(&flags, &server_options);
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
  if (absl::Status s = flags.Parse(argc, argv); !s.ok()) {
    std::cerr << "inkcell-scand: " << s.message() << "\n(see --help)\n";
    return 2;
  }
  if (flags.help_requested()) {
    std::cout << flags.Help();
    return 0;
  }
  auto server = inkcell::rpc::Server::Create(server_options, "inkcell-scand");
  if (!server.ok()) {
    std::cerr << "inkcell-scand: " << server.status().message() << "\n";
    return 2;
  }
  auto service = inkcell::scan_server::MakeScanService(store, &(*server)->pool(), uploads);
  if (!service.ok()) {
    std::cerr << "inkcell-scand: " << service.status().message() << "\n";
    return 2;
  }
  (*server)->AddService(*std::move(service), inkcell::scan_server::kScanServiceName,
                        inkcell::scan_server::ScanServiceRoles());
  if (absl::Status s = (*server)->Start(); !s.ok()) {
    std::cerr << "inkcell-scand: " << s.message() << "\n";
    return 1;
  }
  std::printf("listening on %s\n", (*server)->address().c_str());
  std::fflush(stdout);
  return (*server)->RunUntilSignal();
}
