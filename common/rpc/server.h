// The bootstrap every inkcell daemon uses: one gRPC server with
//   - the services it registers (owned), on the callback API;
//   - grpc.health.v1.Health for "" and each service's full name (SetServing flips one; "" is
//     SERVING only while every service is), NOT_SERVING for all first thing on shutdown;
//   - server reflection (grpc.reflection.v1alpha);
//   - TLS / mutual TLS and bearer tokens with per-method roles when configured (auth.h), both
//     rotated without a restart: the certificate, key and CA files are re-read every second
//     (gRPC's FileWatcherCertificateProvider; a key that does not match its certificate is not
//     taken) and new connections get the new ones; the tokens file is reloaded when it changes
//     (a file that does not parse is refused, logged, and the old tokens stay);
//   - health NOT_SERVING while a watched data directory is below --min-free-bytes;
//   - message-size limits and a keepalive policy that lets clients ping every 30 s;
//   - a bounded WorkerPool for the handlers' heavy work, watched: while the pool is stuck (every
//     worker on a task older than --stuck-after, see worker_pool.h) every health status says
//     NOT_SERVING, and the services' own statuses come back when a worker is free again;
//   - Prometheus metrics (common/metrics) on --metrics-listen when set: per-method call counts
//     and latency by code (metrics_interceptor.h), the worker pool's queue, and whatever the
//     daemon registers on metrics();
//   - graceful shutdown with a deadline (on SIGTERM/SIGINT with Daemon::Serve or RunUntilSignal),
//     bounded whatever is in flight: it returns within shutdown_deadline_s + shutdown_grace_s
//     (see server_options.h); stuck work is abandoned rather than waited for.
//
// A daemon's main() goes through rpc::Daemon (daemon_main.h: flags, exit statuses, signals):
//
//   auto server = daemon.CreateServer();                 // Server::Create with the parsed flags
//   if (!server.ok()) return daemon.Fail(server.status());
//   (*server)->AddService(std::make_unique<FoodServiceImpl>(&(*server)->pool()),
//                         "inkcell.v1.FoodService", kFoodRoles);
//   return daemon.Serve(**server);  // Start, "listening on HOST:PORT", SIGTERM → Shutdown, 0
#pragma once

#include <condition_variable>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/metrics/http_exporter.h"
#include "common/metrics/registry.h"
#include "common/rpc/auth.h"
#include "common/rpc/server_options.h"
#include "common/rpc/worker_pool.h"
#include "grpcpp/impl/service_type.h"
#include "grpcpp/server.h"

namespace inkcell::rpc {

/// Blocks SIGTERM and SIGINT in the calling thread and every thread started after it, so that
/// RunUntilSignal can wait for them. Call first thing in main().
void BlockShutdownSignals();

/// A call the token check refused (UNAUTHENTICATED or PERMISSION_DENIED), for a daemon that
/// records them (the job service's audit trail). The token check sees no network address: `peer`
/// is its key for the client, "cert:SHA256" of the client certificate under mutual TLS, else
/// "conn:N" for the connection.
struct RefusedCall {
  std::string method;                     ///< full name, "/inkcell.v1.JobService/CancelJob"
  std::string peer;                       ///< see above
  std::optional<TokenIdentity> identity;  ///< the token's, when the token is known
  /// The call's inkcell-job-id metadata (call_metadata.h): the job the client says the call is
  /// for (the token check cannot read the request), at most 200 characters, or "".
  std::string job_id;
  absl::Status status;  ///< the refusal
};
/// Called on gRPC's authentication thread for every refused call: it must not block (queue the
/// work). Every refusal is also counted in inkcell_grpc_server_refused_total.
using RefusalObserver = std::function<void(const RefusedCall&)>;

class Server {
 public:
  /// Validates `options`, reads the TLS and token files and starts the worker pool. Nothing is
  /// bound yet. INVALID_ARGUMENT / NOT_FOUND naming the flag on bad options or files.
  /// `registry` (may be null: the server makes its own) receives the server's metrics and is
  /// what --metrics-listen serves; a daemon passes its own so that what it makes before the
  /// server (a store) can register too. It must outlive the server.
  /// `on_refused` (may be empty) sees every call the token check refuses.
  static absl::StatusOr<std::unique_ptr<Server>> Create(const ServerOptions& options,
                                                        std::string program,
                                                        metrics::Registry* registry = nullptr,
                                                        RefusalObserver on_refused = {});
  /// Shutdown() and Wait(), then the services are destroyed.
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  /// The pool handlers submit heavy work to; lives until after the gRPC server has stopped.
  WorkerPool& pool() { return *pool_; }
  const ServerOptions& options() const { return options_; }
  /// The daemon's metrics: served on options.metrics_listen from Start on (the services
  /// register theirs before Start; the registry lives as long as the server).
  metrics::Registry& metrics() { return *metrics_; }
  /// "HOST:PORT" of the metrics endpoint after Start, "" when it is off.
  std::string metrics_address() const;

  /// Registers a service before Start. `full_name` is its proto name ("inkcell.v1.ScanService"),
  /// used for health; `roles` its method table (used when tokens are on).
  void AddService(std::unique_ptr<grpc::Service> service, std::string full_name, MethodRoles roles);

  /// Binds and starts serving; every service SERVING. UNAVAILABLE when the address cannot be
  /// bound (in use, not local), FAILED_PRECONDITION when called twice.
  absl::Status Start();
  /// The bound port (after Start) and "HOST:PORT" with it.
  int port() const { return port_; }
  std::string address() const;

  /// Watches the free space of `dir`'s file system (before Start): while it is below
  /// options.min_free_bytes every health status says NOT_SERVING (logged once each way).
  void WatchFreeSpace(std::string dir);
  /// Why health is NOT_SERVING for free space ("DIR: N bytes free, below the floor of M"), or "".
  std::string low_disk() const;

  /// Health of one registered service (e.g. NOT_SERVING while a dependency is down). "" follows:
  /// SERVING only while every service is. Ignored after shutdown began.
  void SetServing(const std::string& full_name, bool serving);

  /// Graceful shutdown: health NOT_SERVING for all, stop accepting calls, give running calls
  /// options.shutdown_deadline_s to finish and cancel them after that, then finish the queued
  /// pool work. Idempotent; returns when the server has stopped, or after
  /// shutdown_deadline_s + shutdown_grace_s with the stuck work abandoned (abandoned() true:
  /// the gRPC server, the pool and the services are then never destroyed, since abandoned
  /// threads still use them).
  void Shutdown();
  /// Blocks until Shutdown (from another thread) has returned.
  void Wait();
  /// Waits for SIGTERM or SIGINT (see BlockShutdownSignals), logs it, Shutdown(). Returns 0.
  /// When work had to be abandoned, ends the process at once with status 0 (std::_Exit, after
  /// flushing stdio) instead of returning: the abandoned threads must not see destructors run.
  int RunUntilSignal();
  /// True after a Shutdown that had to abandon stuck work.
  bool abandoned() const;
  /// True while the worker pool is stuck (health is NOT_SERVING for it).
  bool pool_stuck() const;

  /// Who makes the call `ctx` belongs to: "NAME (ROLE)" of its bearer token when tokens are on
  /// (the token check already let it through), "" otherwise. Thread-safe.
  std::string Caller(const grpc::ServerContextBase& ctx) const;
  /// The identity of the call's bearer token when tokens are on, else nullopt. Thread-safe.
  std::optional<TokenIdentity> Identify(const grpc::ServerContextBase& ctx) const;

  grpc::Server* grpc_server() { return server_.get(); }

 private:
  Server(const ServerOptions& options, std::string program);
  void ApplyHealthLocked();        // under mu_
  void WatchPool();                // the watchdog thread
  void WatchFiles();               // on it: tokens file reload, free space
  absl::Status RegisterMetrics();  // the pool's gauges and the call interceptor's families

  ServerOptions options_;
  std::string program_;
  std::string host_;
  std::shared_ptr<TokenTable> tokens_;  // null when tokens are off
  std::string cert_pem_, key_pem_, ca_pem_;
  std::unique_ptr<WorkerPool> pool_;
  std::unique_ptr<metrics::Registry> own_metrics_;  // when Create was given none
  metrics::Registry* metrics_ = nullptr;
  std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface> interceptor_factory_;
  metrics::Family<metrics::Counter>* refused_ = nullptr;  // inkcell_grpc_server_refused_total
  RefusalObserver on_refused_;
  std::unique_ptr<metrics::HttpExporter> exporter_;
  std::vector<std::unique_ptr<grpc::Service>> services_;
  std::shared_ptr<MethodRoles> roles_ = std::make_shared<MethodRoles>();
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
  mutable std::mutex mu_;
  std::condition_variable cv_;  // watchdog stop, shutdown done
  std::map<std::string, bool> serving_;
  bool shutting_down_ = false;
  bool pool_stuck_ = false;
  std::vector<std::string> free_space_dirs_;         // set before Start
  std::string low_disk_;                             // under mu_: why free space is short, or ""
  std::unique_ptr<TokenFileWatcher> token_watcher_;  // the watchdog's only
  bool stopped_ = false;                             // Shutdown returned
  bool abandoned_ = false;                           // ... leaving stuck work behind
  std::thread watchdog_;
  std::once_flag shutdown_once_;
};

}  // namespace inkcell::rpc
