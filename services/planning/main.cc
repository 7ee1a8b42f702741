// inkcell-pland: the planning service daemon (inkcell.v1.PlanningService). See
// common/rpc/server.h for the shared flags (--listen, TLS, tokens, limits, pool) and
// plan_store.h for the data layout.
//
//   inkcell-pland --listen 127.0.0.1:7002 --data-dir /var/lib/inkcell --scan-data /var/lib/inkcell
//   # prints "listening on 127.0.0.1:7002"; SIGTERM → graceful shutdown, exit 0
#include <cstdio>
#include <iostream>

#include "common/rpc/flags.h"
#include "common/rpc/log.h"
#include "common/rpc/server.h"
#include "services/planning/server/planning_service.h"

int main(int argc, char** argv) {
  inkcell::rpc::BlockShutdownSignals();
  inkcell::rpc::SetLogService("inkcell-pland");
  inkcell::rpc::ServerOptions server_options;
  inkcell::planning_server::PlanStoreOptions store;
  store.data_dir = "inkcell-data";
  store.scan_data_dir = "inkcell-data";
  inkcell::rpc::FlagSet flags("inkcell-pland",
                              "The planning service: processed scan -> ordered ink curves with "
                              "tool poses and a preview (inkcell.v1.PlanningService).");
  inkcell::rpc::AddServerFlags(&flags, &server_options);
  flags.AddString("data-dir", &store.data_dir, "where plans are written (DIR/plans)");
  flags.AddString("scan-data", &store.scan_data_dir,
                  "the scan service's --data-dir (processed scans are read from DIR/scans)");
  if (absl::Status s = flags.Parse(argc, argv); !s.ok()) {
    std::cerr << "inkcell-pland: " << s.message() << "\n(see --help)\n";
    return 2;
  }
  if (flags.help_requested()) {
    std::cout << flags.Help();
    return 0;
  }
  auto server = inkcell::rpc::Server::Create(server_options, "inkcell-pland");
  if (!server.ok()) {
    std::cerr << "inkcell-pland: " << server.status().message() << "\n";
    return 2;
  }
  auto service = inkcell::planning_server::MakePlanningService(store, &(*server)->pool());
  if (!service.ok()) {
    std::cerr << "inkcell-pland: " << service.status().message() << "\n";
    return 2;
  }
  (*server)->AddService(*std::move(service), inkcell::planning_server::kPlanningServiceName,
                        inkcell::planning_server::PlanningServiceRoles());
  if (absl::Status s = (*server)->Start(); !s.ok()) {
    std::cerr << "inkcell-pland: " << s.message() << "\n";
    return 1;
  }
  std::printf("listening on %s\n", (*server)->address().c_str());
  std::fflush(stdout);
  return (*server)->RunUntilSignal();
}
