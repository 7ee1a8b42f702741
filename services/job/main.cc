// inkcell-jobd: the job service. The one service the plant's MES/PLC talks to in production: it
// keeps one job per ball in its store (an SQLite file, or a PostgreSQL database several cells
// share, --store / --cell) and drives each through the scan, planning, motion
// and inspection services (proto/inkcell/v1/job.proto). Start-up, flags and exit statuses are
// those of every daemon (common/rpc/daemon_main.h).
//
// Shutdown (SIGTERM/SIGINT) is bounded whatever is in flight: health goes NOT_SERVING, watch
// streams end, every stage call in flight is cancelled and no retry starts; the process exits
// within --shutdown-deadline + --shutdown-grace + 5 s (15 s by default). An idempotent stage cut
// short leaves its job where it was (resumed at the next start); an execution cut short is
// quick-stopped by the motion service and its job is IN_DOUBT for an operator.
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "common/recipe.h"
#include "common/retention_flags.h"
#include "common/rpc/client.h"
#include "common/rpc/daemon_main.h"
#include "common/rpc/log.h"
#include "services/job/core/artifact_holds.h"
#include "services/job/core/job_runner.h"
#include "services/job/core/notifying_job_store.h"
#include "services/job/core/open_job_store.h"
#include "services/job/server/camera.h"
#include "services/job/server/grpc_stage_runner.h"
#include "services/job/server/job_metrics.h"
#include "services/job/server/job_service.h"
#include "services/job/server/logging_job_store.h"
#include "services/job/server/peer_health.h"
#include "services/job/server/refusal_audit.h"

namespace {

using inkcell::rpc::Role;

inkcell::rpc::MethodRoles JobRoles() {
  const std::string p = "/inkcell.v1.JobService/";
  const std::vector<Role> readers = {Role::kMes, Role::kOperator, Role::kAdmin, Role::kPlant};
  return {
      {p + "CreateJob", {Role::kMes, Role::kAdmin}},
      {p + "GetJob", readers},
      {p + "ListJobs", readers},
      {p + "ListPlantJobs", {Role::kPlant, Role::kAdmin}},
      {p + "WatchJob", readers},
      {p + "ListJobEvents", readers},
      {p + "CancelJob", {Role::kOperator, Role::kAdmin}},
      {p + "ResolveInDoubt", {Role::kOperator, Role::kAdmin}},
      {p + "ReleaseArtifacts", {Role::kOperator, Role::kAdmin}},
      {p + "CreateRecipe", {Role::kAdmin}},
      {p + "GetRecipe", readers},
      {p + "ListRecipes", readers},
      // Who did what in the cell: the people who run it and the plant, not the MES.
      {p + "ListAudit", {Role::kOperator, Role::kAdmin, Role::kPlant}},
  };
}

// The part of the shutdown bound beyond the server's own (--shutdown-deadline + --shutdown-grace,
// common/rpc/server.h): the runner stops meanwhile, bounded by one store write per worker
// (the store's wait, 5 s: SQLite's busy timeout, PostgreSQL's statement timeout) and the peers'
// health round (1 s per peer).
constexpr double kShutdownSlackS = 5.0;

}  // namespace

ABSL_FLAG(std::string, store, "inkcell-jobs.db",
          "the job store: an SQLite file (PATH or sqlite:PATH, created when missing) or a "
          "PostgreSQL database several cells share (postgresql://USER@HOST/DB, or "
          "postgresql:///DB?host=/run/postgresql for a Unix socket; needs --cell)");
ABSL_FLAG(std::string, cell, "",
          "this cell's name in a PostgreSQL store (an id, e.g. cell-3): the job service sees "
          "only this cell's jobs and recipes; not used with an SQLite file");
ABSL_FLAG(std::string, scan, "127.0.0.1:7001", "scan service HOST:PORT");
ABSL_FLAG(std::string, planning, "127.0.0.1:7002", "planning service HOST:PORT");
ABSL_FLAG(std::string, motion, "127.0.0.1:7003", "motion service HOST:PORT");
ABSL_FLAG(std::string, inspection, "127.0.0.1:7004", "inspection service HOST:PORT");
ABSL_FLAG(std::string, peer_tls_ca, "", "CA bundle for TLS to the peers (empty: insecure)");
ABSL_FLAG(std::string, peer_tls_cert, "", "client certificate for mTLS to the peers");
ABSL_FLAG(std::string, peer_tls_key, "", "client key for mTLS to the peers");
ABSL_FLAG(std::string, peer_token, "", "bearer token sent to the peers (needs TLS)");
ABSL_FLAG(std::string, peer_token_file, "",
          "file holding the bearer token for the peers (keeps it off the command line)");
ABSL_FLAG(std::string, camera_dir, "",
          "where the camera writes DIR/<ball_id>/{before,after}.png (required)");
ABSL_FLAG(std::string, scan_root, inkcell::job::kDefaultScanRoot,
          "absolute directory a job's scan_path must lie beneath (relative paths are taken "
          "beneath it); the scan service reads ROOT/REL beneath its own --file-root, which must "
          "be this same directory");
ABSL_FLAG(double, camera_wait_s, 30, "how long inspection waits for the camera's images (s)");
ABSL_FLAG(double, ink_speed_mm_s, 0,
          "pen speed on the curves for every job, mm/s (0 = the recipe's)");
ABSL_FLAG(int, job_workers, 2,
          "jobs advanced at once: with 2 or more, the next balls are scanned and planned and the "
          "last one inspected while one is inked; the robot inks one ball at a time, in the "
          "order the jobs came (1: one ball through every stage before the next)");
ABSL_FLAG(int, max_attempts, 3, "attempts per idempotent stage");
ABSL_FLAG(double, stage_unavailable_wait_s, 10,
          "how long a stage service that is restarting is waited for, s (0..600): an idempotent "
          "stage (scan, plan, inspect) answering UNAVAILABLE is retried past --max-attempts for "
          "this long (0: --max-attempts only), and an execution waits this long for the motion "
          "service's connection before its request is sent. An execution is never sent twice");
ABSL_FLAG(std::string, hold_dirs, "",
          "where the stages keep each kind of a job's artifacts, as this service sees the shared "
          "data volume: 'scans=DIR,plans=DIR,trajectories=DIR,executions=DIR,images=DIR' "
          "(absolute). A running job holds what it has so far (DIR/.holds/NAME, reason 'job ID in "
          "use') until it passes or is cancelled; one that ends REJECTED, FAILED or IN_DOUBT "
          "holds every artifact until an operator calls ReleaseArtifacts. The stages' janitors "
          "keep what is held. Empty: nothing is held (the stages' leases alone protect a running "
          "job)");

int main(int argc, char** argv) {
  inkcell::rpc::ServerOptions defaults;
  defaults.listen = "127.0.0.1:7005";
  // Store reads are short; many MES clients may ask at once.
  defaults.pool.threads = 4;
  defaults.pool.queue_capacity = 256;
  inkcell::rpc::Daemon daemon(
      "inkcell-jobd",
      "The job service: one job per ball, persisted in SQLite or PostgreSQL, driven through "
      "scan → plan → execute → inspect by calling the other four services. A job found EXECUTING "
      "at start becomes IN_DOUBT and waits for an operator (ResolveInDoubt); execution is never "
      "retried. With --store postgresql://... several cells share one database, each job service "
      "seeing only its --cell's jobs. "
      "Ball ids, job ids and recipe names are ids: 1–64 characters of A-Z a-z 0-9 . _ -, the "
      "first a letter or digit. A job's scan_path must name a file beneath --scan-root. "
      "On SIGTERM/SIGINT the process exits within --shutdown-deadline + --shutdown-grace + 5 s "
      "whatever is in "
      "flight: stage calls are cancelled (an interrupted scan, plan or inspection is resumed at "
      "the next start; an interrupted execution is quick-stopped and its job is IN_DOUBT).",
      "inkcell-jobd --listen 127.0.0.1:7005 --store /var/lib/inkcell/jobs.db --camera-dir "
      "/data/camera --scan-root /data/scan/files",
      defaults);
  // The janitor here looks after the camera's images (DIR/<ball_id>, --camera-dir).
  inkcell::TakeRetentionFlags(daemon.command_line());
  if (std::optional<int> exit = daemon.ParseFlags(argc, argv)) return *exit;
  const std::string store_spec = absl::GetFlag(FLAGS_store), cell = absl::GetFlag(FLAGS_cell);
  const std::string scan_peer = absl::GetFlag(FLAGS_scan),
                    plan_peer = absl::GetFlag(FLAGS_planning),
                    motion_peer = absl::GetFlag(FLAGS_motion),
                    inspect_peer = absl::GetFlag(FLAGS_inspection);
  const std::string peer_ca = absl::GetFlag(FLAGS_peer_tls_ca),
                    peer_cert = absl::GetFlag(FLAGS_peer_tls_cert),
                    peer_key = absl::GetFlag(FLAGS_peer_tls_key),
                    peer_token_file = absl::GetFlag(FLAGS_peer_token_file);
  std::string peer_token = absl::GetFlag(FLAGS_peer_token);
  const std::string camera_dir = absl::GetFlag(FLAGS_camera_dir);
  const std::string scan_root = absl::GetFlag(FLAGS_scan_root);
  const int workers = absl::GetFlag(FLAGS_job_workers),
            max_attempts = absl::GetFlag(FLAGS_max_attempts);
  const double camera_wait_s = absl::GetFlag(FLAGS_camera_wait_s);
  const double unavailable_wait_s = absl::GetFlag(FLAGS_stage_unavailable_wait_s);
  const double ink_speed = absl::GetFlag(FLAGS_ink_speed_mm_s);
  if (!peer_token_file.empty()) {
    absl::StatusOr<std::string> t = inkcell::ReadFileToString(peer_token_file, 4096);
    if (!t.ok()) return daemon.Fail(t.status(), "--peer-token-file");
    peer_token = std::string(absl::StripAsciiWhitespace(*t));
  }
  if (camera_dir.empty()) return daemon.Fail(absl::InvalidArgumentError("--camera-dir: required"));
  if (scan_root.empty() || scan_root[0] != '/') {
    return daemon.Fail(absl::InvalidArgumentError("--scan-root: must be an absolute directory"));
  }
  if (!(camera_wait_s >= 0 && camera_wait_s <= 3600)) {
    return daemon.Fail(absl::InvalidArgumentError("--camera-wait-s: must be 0..3600"));
  }
  if (!(unavailable_wait_s >= 0 && unavailable_wait_s <= 600)) {
    return daemon.Fail(absl::InvalidArgumentError("--stage-unavailable-wait-s: must be 0..600"));
  }
  if (!(ink_speed == 0 ||
        (ink_speed >= inkcell::kInkSpeedBounds.lo && ink_speed <= inkcell::kInkSpeedBounds.hi))) {
    return daemon.Fail(absl::InvalidArgumentError(
        absl::StrCat("--ink-speed-mm-s: 0 (the recipe's) or ", inkcell::kInkSpeedBounds.lo, "..",
                     inkcell::kInkSpeedBounds.hi)));
  }

  auto hold_dirs = inkcell::job::ParseHoldDirs(absl::GetFlag(FLAGS_hold_dirs));
  if (!hold_dirs.ok()) return daemon.Fail(hold_dirs.status());
  auto log_info = [](absl::string_view line) {
    inkcell::rpc::Log(inkcell::rpc::LogLevel::kInfo, line);
  };
  auto janitor = inkcell::StartJanitorFromFlags({{.kind = "images", .dir = camera_dir}}, log_info);
  if (!janitor.ok()) return daemon.Fail(janitor.status());

  auto opened = inkcell::job::OpenJobStore(store_spec, cell);
  if (!opened.ok()) return daemon.Fail(opened.status(), "store");
  // A change that leaves a job REJECTED, FAILED or IN_DOUBT holds its artifacts (artifact_holds.h).
  auto holding =
      std::make_unique<inkcell::job::HoldingJobStore>(*std::move(opened), *hold_dirs, log_info);
  // Every state change passes the metrics (services/job/server/job_metrics.h) on its way in.
  // ... and is logged, one line per change, the ball first (logging_job_store.h).
  auto logged = std::make_unique<inkcell::job::LoggingJobStore>(std::move(holding));
  auto observed = inkcell::job::MetricsJobStore::Create(std::move(logged), daemon.metrics());
  if (!observed.ok()) return daemon.Fail(observed.status(), "metrics");
  inkcell::job::NotifyingJobStore store(*std::move(observed));

  inkcell::job::StagePeers peers;
  for (auto [target, channel] :
       {std::pair{&scan_peer, &peers.scan}, std::pair{&plan_peer, &peers.planning},
        std::pair{&motion_peer, &peers.motion}, std::pair{&inspect_peer, &peers.inspection}}) {
    inkcell::rpc::ChannelOptions co;
    co.target = *target;
    co.tls_ca = peer_ca;
    co.tls_cert = peer_cert;
    co.tls_key = peer_key;
    co.token = peer_token;
    auto ch = inkcell::rpc::MakeChannel(co);
    if (!ch.ok()) return daemon.Fail(ch.status(), absl::StrCat("peer ", *target));
    *channel = *ch;
  }
  inkcell::job::DirectoryCamera camera(camera_dir, absl::Seconds(camera_wait_s));
  inkcell::job::StageDeadlines deadlines;
  deadlines.ink_speed_mm_s = ink_speed;
  deadlines.scan_root = scan_root;
  deadlines.motion_connect_wait = absl::Seconds(unavailable_wait_s);
  inkcell::job::GrpcStageRunner stages(store, peers, deadlines, camera);
  inkcell::job::JobRunnerOptions ro;
  ro.workers = workers;
  ro.orchestrator.max_attempts = max_attempts;
  ro.orchestrator.unavailable_wait = absl::Seconds(unavailable_wait_s);
  inkcell::job::JobRunner runner(store, stages, ro);

  // The calls the token check refuses go to the audit trail too; it outlives the server.
  inkcell::job::RefusalAudit refusals(store, {});
  // After the runner and the store: the server and its service go first.
  auto server = daemon.CreateServer(refusals.Observer());
  if (!server.ok()) return daemon.Fail(server.status());
  // Health is NOT_SERVING below --min-free-bytes where the job service writes: an SQLite store's
  // directory (a PostgreSQL store is another machine's disk) and the camera's images.
  if (!absl::StartsWith(store_spec, "postgresql://") &&
      !absl::StartsWith(store_spec, "postgres://")) {
    const std::string file =
        absl::StartsWith(store_spec, "sqlite:") ? store_spec.substr(7) : store_spec;
    const std::string parent = std::filesystem::path(file).parent_path().string();
    (*server)->WatchFreeSpace(parent.empty() ? "." : parent);
  }
  (*server)->WatchFreeSpace(camera_dir);
  inkcell::job::JobServiceOptions service_options;
  service_options.scan_root = scan_root;
  service_options.hold_dirs = *hold_dirs;
  inkcell::rpc::Server* server_ptr = server->get();
  service_options.caller = [server_ptr](const grpc::ServerContextBase& ctx) {
    inkcell::job::CallerIdentity who;
    if (std::optional<inkcell::rpc::TokenIdentity> id = server_ptr->Identify(ctx)) {
      who.name = id->name;
      who.role = inkcell::rpc::RoleName(id->role);
    }
    return who;
  };
  auto service = std::make_unique<inkcell::job::JobServiceImpl>(store, runner, (*server)->pool(),
                                                                service_options);
  inkcell::job::JobServiceImpl* service_ptr = service.get();
  (*server)->AddService(std::move(service), "inkcell.v1.JobService", JobRoles());
  // Health follows the peers: NOT_SERVING while any stage service is down (a job would stall).
  inkcell::job::PeerHealthWatcher watch(
      {{"scan", peers.scan},
       {"planning", peers.planning},
       {"motion", peers.motion},
       {"inspection", peers.inspection}},
      absl::Seconds(2), [&](bool all_up, const std::string& down) {
        // LogFields holds a view: the text must outlive the Log call.
        const std::string detail = all_up ? "every peer serving" : "peer down: " + down;
        inkcell::rpc::LogFields f;
        f.detail = detail;
        inkcell::rpc::Log(all_up ? inkcell::rpc::LogLevel::kInfo : inkcell::rpc::LogLevel::kWarning,
                          "dependency health", f);
        (*server)->SetServing("inkcell.v1.JobService", all_up);
      });
  inkcell::rpc::ServeOptions serve;
  serve.on_started = [&]() -> absl::Status {
    // Resume what a previous run left (EXECUTING → IN_DOUBT first), after the server is up so
    // operators can already look at the jobs.
    if (absl::Status s = runner.Start(); !s.ok()) {
      return absl::Status(s.code(), absl::StrCat("recovery: ", s.message()));
    }
    watch.Start();
    return absl::OkStatus();
  };
  // Alongside the server's drain (health NOT_SERVING first), so the bound is the longest part,
  // not the sum: watch streams end, the runner cancels its stage calls and records where each
  // job was left.
  serve.on_shutdown = [&] {
    service_ptr->Shutdown();
    runner.Stop();
    watch.Stop();
  };
  serve.shutdown_slack_s = kShutdownSlackS;
  return daemon.Serve(**server, serve);
}
