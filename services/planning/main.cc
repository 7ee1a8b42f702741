// inkcell-pland: the planning service daemon (inkcell.v1.PlanningService). See
// common/rpc/flags.h for the shared flags (--listen, TLS, tokens, limits, pool),
// common/rpc/daemon_main.h for start-up, shutdown and exit statuses, and plan_store.h for the
// data layout.
//
//   inkcell-pland --listen 127.0.0.1:7002 --data-dir /var/lib/inkcell --scan-data /var/lib/inkcell
//   # prints "listening on 127.0.0.1:7002"; SIGTERM → graceful shutdown, exit 0
#include <string>

#include "absl/flags/flag.h"
#include "common/allocator_tuning.h"
#include "common/retention_flags.h"
#include "common/rpc/daemon_main.h"
#include "common/rpc/log.h"
#include "services/planning/server/planning_service.h"

ABSL_FLAG(std::string, data_dir, "inkcell-data", "where plans are written (DIR/plans)");
ABSL_FLAG(std::string, scan_data, "inkcell-data",
          "the scan service's --data-dir (processed scans are read from DIR/scans)");

int main(int argc, char** argv) {
  // Large clouds, as in the scan and inspection services: freed memory is kept in the process,
  // so the working set is faulted in on the first plans and stays (common/allocator_tuning.h).
  // With glibc's sliding thresholds a restarted planning service climbed to that plateau over
  // hundreds of balls (67 -> 78 MiB over balls 630-994 of a soak; its first life sat at 77).
  inkcell::KeepFreedMemoryInProcess();
  inkcell::rpc::Daemon daemon(
      "inkcell-pland",
      "The planning service: processed scan -> ordered ink curves with tool poses and a preview "
      "(inkcell.v1.PlanningService).",
      "inkcell-pland --listen 127.0.0.1:7002 --data-dir /var/lib/inkcell --scan-data "
      "/var/lib/inkcell");
  inkcell::TakeRetentionFlags(daemon.command_line());
  if (std::optional<int> exit = daemon.ParseFlags(argc, argv)) return *exit;
  inkcell::planning_server::PlanStoreOptions store;
  store.data_dir = absl::GetFlag(FLAGS_data_dir);
  store.scan_data_dir = absl::GetFlag(FLAGS_scan_data);
  auto server = daemon.CreateServer();
  if (!server.ok()) return daemon.Fail(server.status());
  auto service = inkcell::planning_server::MakePlanningService(store, &(*server)->pool());
  if (!service.ok()) return daemon.Fail(service.status());
  (*server)->AddService(*std::move(service), inkcell::planning_server::kPlanningServiceName,
                        inkcell::planning_server::PlanningServiceRoles());
  (*server)->WatchFreeSpace(store.data_dir);
  auto janitor = inkcell::StartJanitorFromFlags(
      {{.kind = "plans", .dir = store.data_dir + "/plans"}},
      [](absl::string_view line) { inkcell::rpc::Log(inkcell::rpc::LogLevel::kInfo, line); });
  if (!janitor.ok()) return daemon.Fail(janitor.status());
  return daemon.Serve(**server);
}
