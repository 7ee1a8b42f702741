// inkcell-inspectd: the inspection service daemon (inkcell.v1.InspectionService): before/after
// images of a ball → coverage, overflow, pass/fail. See common/rpc/server.h for the shared flags.
//
//   inkcell-inspectd --listen 127.0.0.1:7004
#include <cstdio>
#include <iostream>

#include "common/allocator_tuning.h"
#include "common/rpc/flags.h"
#include "common/rpc/log.h"
#include "common/rpc/server.h"
#include "services/inspection/server/inspection_service.h"

int main(int argc, char** argv) {
  // Large images/clouds: transparent huge pages and freed memory kept in the process (first
  // touches of fresh pages are expensive; see common/allocator_tuning.h).
  inkcell::ReexecWithHugePageHeap(argv);
  inkcell::KeepFreedMemoryInProcess();
  inkcell::rpc::BlockShutdownSignals();
  inkcell::rpc::SetLogService("inkcell-inspectd");
  inkcell::rpc::ServerOptions server_options;
  server_options.listen = "127.0.0.1:7004";
  inkcell::inspection_server::InspectionServiceOptions options;
  inkcell::rpc::FlagSet flags(
      "inkcell-inspectd",
      "The inspection service: before/after images of a ball -> registration, groove and ink "
      "masks, coverage, overflow and pass/fail against the recipe (inkcell.v1.InspectionService).");
  inkcell::rpc::AddServerFlags(&flags, &server_options);
  flags.AddString("file-root", &options.file_root,
                  "image, recipe and overlay paths are opened beneath this directory only "
                  "(default inkcell-data/files, created)");
  flags.AddString("model", &options.model_path,
                  "ONNX segmentation model (empty: classical segmentation)");
  if (absl::Status s = flags.Parse(argc, argv); !s.ok()) {
    std::cerr << "inkcell-inspectd: " << s.message() << "\n(see --help)\n";
    return 2;
  }
  if (flags.help_requested()) {
    std::cout << flags.Help();
    return 0;
  }
  if (absl::Status s = inkcell::inspection_server::PrepareFileRoot(options); !s.ok()) {
    std::cerr << "inkcell-inspectd: " << s.message() << "\n";
    return 2;
  }
  auto server = inkcell::rpc::Server::Create(server_options, "inkcell-inspectd");
  if (!server.ok()) {
    std::cerr << "inkcell-inspectd: " << server.status().message() << "\n";
    return 2;
  }
  (*server)->AddService(
      inkcell::inspection_server::MakeInspectionService(options, &(*server)->pool()),
      inkcell::inspection_server::kInspectionServiceName,
      inkcell::inspection_server::InspectionServiceRoles());
  if (absl::Status s = (*server)->Start(); !s.ok()) {
    std::cerr << "inkcell-inspectd: " << s.message() << "\n";
    return 1;
  }
  std::printf("listening on %s\n", (*server)->address().c_str());
  std::fflush(stdout);
  return (*server)->RunUntilSignal();
}
