// inkcell-inspectd: the inspection service daemon (inkcell.v1.InspectionService): before/after
// images of a ball → coverage, overflow, pass/fail. See common/rpc/server.h for the shared flags
// and common/rpc/daemon_main.h for start-up, shutdown and exit statuses.
//
//   inkcell-inspectd --listen 127.0.0.1:7004
#include "common/allocator_tuning.h"
#include "common/rpc/daemon_main.h"
#include "services/inspection/server/inspection_service.h"

int main(int argc, char** argv) {
  // Large images/clouds: transparent huge pages and freed memory kept in the process (first
  // touches of fresh pages are expensive; see common/allocator_tuning.h).
  inkcell::ReexecWithHugePageHeap(argv);
  inkcell::KeepFreedMemoryInProcess();
  inkcell::rpc::ServerOptions defaults;
  defaults.listen = "127.0.0.1:7004";
  inkcell::rpc::Daemon daemon(
      "inkcell-inspectd",
      "The inspection service: before/after images of a ball -> registration, groove and ink "
      "masks, coverage, overflow and pass/fail against the recipe (inkcell.v1.InspectionService).",
      defaults);
  inkcell::inspection_server::InspectionServiceOptions options;
  daemon.flags().AddString("file-root", &options.file_root,
                           "image, recipe and overlay paths are opened beneath this directory "
                           "only (default inkcell-data/files, created)");
  daemon.flags().AddString("model", &options.model_path,
                           "ONNX segmentation model (empty: classical segmentation)");
  if (std::optional<int> exit = daemon.ParseFlags(argc, argv)) return *exit;
  if (absl::Status s = inkcell::inspection_server::PrepareFileRoot(options); !s.ok()) {
    return daemon.Fail(s);
  }
  auto server = daemon.CreateServer();
  if (!server.ok()) return daemon.Fail(server.status());
  (*server)->AddService(
      inkcell::inspection_server::MakeInspectionService(options, &(*server)->pool()),
      inkcell::inspection_server::kInspectionServiceName,
      inkcell::inspection_server::InspectionServiceRoles());
  return daemon.Serve(**server);
}
