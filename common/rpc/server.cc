#include "common/rpc/server.h"

#include <pthread.h>
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/strip.h"
#include "common/client_text.h"
#include "common/disk_space.h"
#include "common/file_util.h"
#include "common/rpc/call_metadata.h"
#include "common/rpc/log.h"
#include "common/rpc/metrics_interceptor.h"
#include "common/rpc/status.h"
#include "common/sha256.h"
#include "grpc/grpc_security_constants.h"
#include "grpcpp/ext/proto_server_reflection_plugin.h"
#include "grpcpp/health_check_service_interface.h"
#include "grpcpp/security/auth_metadata_processor.h"
#include "grpcpp/security/server_credentials.h"
#include "grpcpp/security/tls_certificate_provider.h"
#include "grpcpp/security/tls_credentials_options.h"
#include "grpcpp/server_builder.h"

namespace inkcell::rpc {
namespace {

sigset_t ShutdownSignals() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  return set;
}

// Checks the bearer token of every call against the method's roles (auth.h), with the back-off
// of AuthThrottle. Runs on gRPC's own thread for auth processing; the work is a hash lookup and
// nothing ever sleeps here.
class TokenAuthProcessor : public grpc::AuthMetadataProcessor {
 public:
  TokenAuthProcessor(std::shared_ptr<const TokenTable> tokens,
                     std::shared_ptr<const MethodRoles> roles,
                     metrics::Family<metrics::Counter>* refused, RefusalObserver on_refused)
      : tokens_(std::move(tokens)),
        roles_(std::move(roles)),
        refused_(refused),
        on_refused_(std::move(on_refused)) {}

  bool IsBlocking() const override { return false; }

  grpc::Status Process(const InputMetadata& md, grpc::AuthContext* context,
                       OutputMetadata* /*consumed*/, OutputMetadata* /*response*/) override {
    absl::string_view method, authorization, job_id;
    for (const auto& [key, value] : md) {
      const absl::string_view k(key.data(), key.size());
      if (k == ":path") method = absl::string_view(value.data(), value.size());
      if (k == "authorization") authorization = absl::string_view(value.data(), value.size());
      if (k == kJobIdMetadata) job_id = absl::string_view(value.data(), value.size());
    }
    if (method.empty()) return grpc::Status(grpc::StatusCode::INTERNAL, "call without :path");
    if (IsPublicMethod(method)) return grpc::Status::OK;  // probes work even during a lockout
    const std::string peer = PeerKey(context);
    absl::Status s = throttle_.Check(peer);
    if (s.ok()) {
      s = Authorize(*tokens_, *roles_, method, authorization);
      throttle_.Record(peer, s.code() != absl::StatusCode::kUnauthenticated);
    }
    if (!s.ok()) {
      Log(LogLevel::kWarning, "call refused",
          {.method = ClientText(method),
           .code = absl::StatusCodeToString(s.code()),
           .detail = s.message()});
      Refused(method, authorization, job_id, peer, s);
    }
    return ToGrpcStatus(s);
  }

 private:
  // The client certificate under mutual TLS (stable across reconnects), else the connection
  // (the AuthContext is per connection; we tag it on first sight).
  std::string PeerKey(grpc::AuthContext* context) {
    if (context == nullptr) return "unknown";
    // Calls of one connection may be processed on several threads at once, and the
    // AuthContext is not thread-safe: only this processor touches it after the handshake,
    // always under this mutex.
    std::lock_guard<std::mutex> lock(context_mu_);
    for (const grpc::string_ref& cert :
         context->FindPropertyValues(GRPC_X509_PEM_CERT_PROPERTY_NAME)) {
      return "cert:" + Sha256Hex(absl::string_view(cert.data(), cert.size()));
    }
    for (const grpc::string_ref& id : context->FindPropertyValues(kConnectionProperty)) {
      return std::string(id.data(), id.size());
    }
    const std::string id = absl::StrCat("conn:", next_connection_.fetch_add(1));
    context->AddProperty(kConnectionProperty, id);
    return id;
  }

  // Counts the refusal (a method outside the roles table is "unknown": a client must not make
  // labels up) and tells the observer.
  void Refused(absl::string_view method, absl::string_view authorization, absl::string_view job_id,
               const std::string& peer, const absl::Status& s) {
    std::string service = "unknown", name = "unknown";
    if (roles_->contains(method)) {
      const absl::string_view path = absl::StripPrefix(method, "/");
      const std::size_t slash = path.find('/');
      if (slash != absl::string_view::npos) {
        service = std::string(path.substr(0, slash));
        name = std::string(path.substr(slash + 1));
      }
    }
    if (refused_ != nullptr) {
      refused_->With({service, name, absl::StatusCodeToString(s.code())}).Inc();
    }
    if (!on_refused_) return;
    RefusedCall call;
    call.method = ClientText(method);
    call.peer = peer;
    call.job_id = ClientText(job_id);
    if (authorization.size() > 7 && absl::EqualsIgnoreCase(authorization.substr(0, 7), "bearer ")) {
      call.identity = tokens_->Find(absl::StripAsciiWhitespace(authorization.substr(7)));
    }
    call.status = s;
    on_refused_(call);
  }

  static constexpr char kConnectionProperty[] = "inkcell_connection";
  std::shared_ptr<const TokenTable> tokens_;
  std::shared_ptr<const MethodRoles> roles_;
  metrics::Family<metrics::Counter>* refused_;
  RefusalObserver on_refused_;
  AuthThrottle throttle_;
  std::mutex context_mu_;
  std::atomic<std::uint64_t> next_connection_{1};
};

absl::Status ReadPem(const std::string& path, const char* flag, std::string* out) {
  absl::StatusOr<std::string> text = ReadFileToString(path, std::size_t{1} << 20);
  if (!text.ok()) {
    return absl::Status(text.status().code(), absl::StrCat(flag, ": ", text.status().message()));
  }
  *out = *std::move(text);
  return absl::OkStatus();
}

}  // namespace

void BlockShutdownSignals() {
  const sigset_t set = ShutdownSignals();
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
}

Server::Server(const ServerOptions& options, std::string program)
    : options_(options), program_(std::move(program)) {}

absl::StatusOr<std::unique_ptr<Server>> Server::Create(const ServerOptions& options,
                                                       std::string program,
                                                       metrics::Registry* registry,
                                                       RefusalObserver on_refused) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  SetLogService(program);
  std::unique_ptr<Server> server(new Server(options, std::move(program)));
  int port = 0;
  if (absl::Status s = SplitHostPort(options.listen, &server->host_, &port); !s.ok()) return s;
  if (options.tls()) {
    if (absl::Status s = ReadPem(options.tls_cert, "--tls-cert", &server->cert_pem_); !s.ok())
      return s;
    if (absl::Status s = ReadPem(options.tls_key, "--tls-key", &server->key_pem_); !s.ok())
      return s;
    if (!options.tls_ca.empty()) {
      if (absl::Status s = ReadPem(options.tls_ca, "--tls-ca", &server->ca_pem_); !s.ok()) return s;
    }
  }
  if (!options.tokens_file.empty()) {
    absl::StatusOr<TokenTable> tokens = TokenTable::Load(options.tokens_file);
    if (!tokens.ok()) {
      return absl::Status(tokens.status().code(),
                          absl::StrCat("--tokens: ", tokens.status().message()));
    }
    server->tokens_ = std::make_shared<TokenTable>(*std::move(tokens));
    server->token_watcher_ =
        std::make_unique<TokenFileWatcher>(options.tokens_file, server->tokens_.get());
  }
  absl::StatusOr<std::unique_ptr<WorkerPool>> pool = WorkerPool::Create(options.pool);
  if (!pool.ok()) return pool.status();
  server->pool_ = *std::move(pool);
  if (registry == nullptr) {
    server->own_metrics_ = std::make_unique<metrics::Registry>();
    registry = server->own_metrics_.get();
  }
  server->metrics_ = registry;
  server->on_refused_ = std::move(on_refused);
  if (absl::Status s = server->RegisterMetrics(); !s.ok()) return s;
  return server;
}

absl::Status Server::RegisterMetrics() {
  absl::StatusOr<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>> factory =
      MakeMetricsInterceptorFactory(*metrics_);
  if (!factory.ok()) return factory.status();
  interceptor_factory_ = *std::move(factory);
  absl::StatusOr<metrics::Family<metrics::Counter>*> refused = metrics_->AddCounter(
      "inkcell_grpc_server_refused_total",
      "Calls the token check refused before they reached a service (UNAUTHENTICATED, "
      "PERMISSION_DENIED); grpc_method \"unknown\" for a method the server does not have.",
      {"grpc_service", "grpc_method", "grpc_code"});
  if (!refused.ok()) return refused.status();
  refused_ = *refused;
  WorkerPool* pool = pool_.get();
  auto one = [](double v) { return std::vector<metrics::GaugeSample>{{{}, v}}; };
  if (absl::Status s = metrics_->AddGaugeCallback(
          "inkcell_pool_queued_tasks", "Tasks waiting for a worker of the server's pool.", {},
          [pool, one] { return one(static_cast<double>(pool->queued())); });
      !s.ok()) {
    return s;
  }
  if (absl::Status s = metrics_->AddGaugeCallback(
          "inkcell_pool_running_tasks", "Tasks running on the server's pool.", {},
          [pool, one] { return one(static_cast<double>(pool->running())); });
      !s.ok()) {
    return s;
  }
  if (absl::Status s = metrics_->AddGaugeCallback(
          "inkcell_pool_capacity", "Worker threads and queue slots of the server's pool.", {"kind"},
          [pool] {
            return std::vector<metrics::GaugeSample>{
                {{"threads"}, static_cast<double>(pool->options().threads)},
                {{"queue"}, static_cast<double>(pool->options().queue_capacity)}};
          });
      !s.ok()) {
    return s;
  }
  if (absl::Status s = metrics_->AddGaugeCallback(
          "inkcell_pool_stuck", "1 while every worker runs a task older than --stuck-after.", {},
          [pool, one] { return one(pool->stuck() ? 1 : 0); });
      !s.ok()) {
    return s;
  }
  return metrics_->AddGaugeCallback(
      "inkcell_pool_task_exceptions", "Pool tasks that threw, since the start.", {},
      [pool, one] { return one(static_cast<double>(pool->exceptions())); });
}

std::optional<TokenIdentity> Server::Identify(const grpc::ServerContextBase& ctx) const {
  if (tokens_ == nullptr) return std::nullopt;
  const auto it = ctx.client_metadata().find("authorization");
  if (it == ctx.client_metadata().end()) return std::nullopt;
  const absl::string_view auth(it->second.data(), it->second.size());
  if (auth.size() < 7) return std::nullopt;
  return tokens_->Find(absl::StripAsciiWhitespace(auth.substr(7)));
}

std::string Server::Caller(const grpc::ServerContextBase& ctx) const {
  const std::optional<TokenIdentity> id = Identify(ctx);
  if (!id.has_value()) return "";
  return absl::StrCat(id->name, " (", RoleName(id->role), ")");
}

std::string Server::metrics_address() const {
  return exporter_ != nullptr ? exporter_->address() : std::string();
}

Server::~Server() {
  Shutdown();
  Wait();
  exporter_.reset();  // its thread reads the registry and the pool
  if (abandoned()) {
    // Abandoned threads still point into these: leave them be (the process is ending).
    (void)server_.release();
    (void)pool_.release();
    (void)own_metrics_.release();
    for (auto& s : services_) (void)s.release();
    return;
  }
  server_.reset();
  services_.clear();
}

void Server::AddService(std::unique_ptr<grpc::Service> service, std::string full_name,
                        MethodRoles roles) {
  for (auto& [method, allowed] : roles) (*roles_)[method] = std::move(allowed);
  serving_[full_name] = true;
  services_.push_back(std::move(service));
}

absl::Status Server::Start() {
  if (server_ != nullptr) return absl::FailedPreconditionError("server already started");
  // Both are process-wide settings read when a ServerBuilder is made.
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();

  std::shared_ptr<grpc::ServerCredentials> creds;
  if (options_.tls()) {
    // Re-read every second: a rotated certificate, key or CA serves the next handshake.
    std::shared_ptr<grpc::experimental::CertificateProviderInterface> provider =
        options_.tls_ca.empty()
            ? std::make_shared<grpc::experimental::FileWatcherCertificateProvider>(
                  options_.tls_key, options_.tls_cert, 1)
            : std::make_shared<grpc::experimental::FileWatcherCertificateProvider>(
                  options_.tls_key, options_.tls_cert, options_.tls_ca, 1);
    grpc::experimental::TlsServerCredentialsOptions tls(provider);
    tls.watch_identity_key_cert_pairs();
    if (!options_.tls_ca.empty()) tls.watch_root_certs();
    tls.set_cert_request_type(ca_pem_.empty()
                                  ? GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE
                                  : GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY);
    creds = grpc::experimental::TlsServerCredentials(tls);
    if (tokens_ != nullptr) {
      creds->SetAuthMetadataProcessor(
          std::make_shared<TokenAuthProcessor>(tokens_, roles_, refused_, on_refused_));
    }
  } else {
    creds = grpc::InsecureServerCredentials();
  }

  grpc::ServerBuilder builder;
  builder.AddListeningPort(options_.listen, creds, &port_);
  for (auto& s : services_) builder.RegisterService(s.get());
  if (interceptor_factory_ != nullptr) {
    std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>> creators;
    creators.push_back(std::move(interceptor_factory_));
    builder.experimental().SetInterceptorCreators(std::move(creators));
  }
  builder.SetMaxReceiveMessageSize(options_.max_receive_bytes);
  builder.SetMaxSendMessageSize(options_.max_send_bytes);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS,
                             options_.keepalive_min_ping_interval_ms);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PING_STRIKES, 2);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, options_.keepalive_time_ms);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, options_.keepalive_timeout_ms);
  server_ = builder.BuildAndStart();
  if (server_ == nullptr || port_ == 0) {
    server_.reset();
    return absl::UnavailableError(
        absl::StrCat("cannot listen on ", options_.listen, " (address in use or not local?)"));
  }
  if (!options_.metrics_listen.empty()) {
    std::string metrics_host;
    int metrics_port = 0;
    absl::Status s = SplitHostPort(options_.metrics_listen, &metrics_host, &metrics_port);
    absl::StatusOr<std::unique_ptr<metrics::HttpExporter>> exporter =
        s.ok() ? metrics::HttpExporter::Start(*metrics_, metrics_host, metrics_port)
               : absl::StatusOr<std::unique_ptr<metrics::HttpExporter>>(s);
    if (!exporter.ok()) {
      server_->Shutdown();
      server_.reset();
      return absl::Status(exporter.status().code(),
                          absl::StrCat("--metrics-listen: ", exporter.status().message()));
    }
    exporter_ = *std::move(exporter);
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    ApplyHealthLocked();
  }
  watchdog_ = std::thread([this] { WatchPool(); });
  Log(LogLevel::kInfo, "listening",
      {.detail = absl::StrCat(
           address(), options_.tls() ? (ca_pem_.empty() ? " tls" : " mtls") : " insecure-loopback",
           tokens_ ? " tokens" : "",
           exporter_ ? absl::StrCat(", metrics on ", exporter_->address()) : "")});
  return absl::OkStatus();
}

std::string Server::address() const {
  const bool v6 = host_.find(':') != std::string::npos;
  return v6 ? absl::StrCat("[", host_, "]:", port_) : absl::StrCat(host_, ":", port_);
}

void Server::SetServing(const std::string& full_name, bool serving) {
  std::lock_guard<std::mutex> lock(mu_);
  if (shutting_down_) return;
  serving_[full_name] = serving;
  ApplyHealthLocked();
}

void Server::WatchFreeSpace(std::string dir) { free_space_dirs_.push_back(std::move(dir)); }

std::string Server::low_disk() const {
  std::lock_guard<std::mutex> lock(mu_);
  return low_disk_;
}

void Server::ApplyHealthLocked() {
  if (server_ == nullptr || shutting_down_) return;
  grpc::HealthCheckServiceInterface* health = server_->GetHealthCheckService();
  const bool able = !pool_stuck_ && low_disk_.empty();
  bool all = true;
  for (const auto& [name, ok] : serving_) {
    health->SetServingStatus(name, ok && able);
    all = all && ok;
  }
  health->SetServingStatus("", all && able);
}

void Server::WatchFiles() {
  if (token_watcher_ != nullptr) {
    absl::StatusOr<bool> reloaded = token_watcher_->Poll();
    if (!reloaded.ok()) {
      Log(LogLevel::kError, "tokens file refused", {.detail = reloaded.status().message()});
    } else if (*reloaded) {
      Log(LogLevel::kInfo, "tokens file reloaded",
          {.detail = absl::StrCat(options_.tokens_file, ": ", tokens_->size(), " tokens")});
    }
  }
  if (options_.min_free_bytes == 0) return;
  std::string low;
  for (const std::string& dir : free_space_dirs_) {
    if (std::optional<std::string> why = BelowFreeFloor(dir, options_.min_free_bytes)) {
      low = *std::move(why);
      break;
    }
  }
  std::lock_guard<std::mutex> lock(mu_);
  if (low == low_disk_ || shutting_down_) return;
  const bool was_low = !low_disk_.empty();
  low_disk_ = low;
  ApplyHealthLocked();
  if (!low.empty()) {
    Log(LogLevel::kError, "disk space below the floor: health NOT_SERVING", {.detail = low});
  } else if (was_low) {
    Log(LogLevel::kInfo, "disk space above the floor again: health restored");
  }
}

void Server::WatchPool() {
  // Often enough to notice within a quarter of the bound, at most once a second.
  const double period_s = std::clamp(options_.pool.stuck_after_s / 4, 0.01, 1.0);
  const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(period_s));
  std::unique_lock<std::mutex> lock(mu_);
  while (!shutting_down_) {
    cv_.wait_for(lock, period, [this] { return shutting_down_; });
    if (shutting_down_) break;
    lock.unlock();
    WatchFiles();
    const bool stuck = pool_->stuck();
    const std::size_t running = pool_->running(), queued = pool_->queued();
    lock.lock();
    if (stuck == pool_stuck_ || shutting_down_) continue;
    pool_stuck_ = stuck;
    ApplyHealthLocked();
    lock.unlock();
    if (stuck) {
      Log(LogLevel::kError, "worker pool stuck: health NOT_SERVING",
          {.detail = absl::StrCat("every worker (", running, ") has run its task for more than ",
                                  options_.pool.stuck_after_s, " s; ", queued, " queued")});
    } else {
      Log(LogLevel::kInfo, "worker pool moving again: health restored");
    }
    lock.lock();
  }
}

bool Server::abandoned() const {
  std::lock_guard<std::mutex> lock(mu_);
  return abandoned_;
}

bool Server::pool_stuck() const {
  std::lock_guard<std::mutex> lock(mu_);
  return pool_stuck_;
}

void Server::Shutdown() {
  std::call_once(shutdown_once_, [this] {
    {
      std::lock_guard<std::mutex> lock(mu_);
      shutting_down_ = true;
    }
    cv_.notify_all();
    if (watchdog_.joinable()) watchdog_.join();
    const double deadline_s = options_.shutdown_deadline_s;
    const double bound_s = deadline_s + options_.shutdown_grace_s;
    const auto t0 = std::chrono::steady_clock::now();
    const auto bound = t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                std::chrono::duration<double>(bound_s));
    if (server_ != nullptr) {
      Log(LogLevel::kInfo, "shutting down",
          {.detail = absl::StrCat("deadline ", deadline_s, " s, then ", options_.shutdown_grace_s,
                                  " s grace; stuck work is abandoned after ", bound_s, " s")});
      // Freezes every status at NOT_SERVING, so load balancers stop sending first.
      server_->GetHealthCheckService()->Shutdown();
    }
    // gRPC's shutdown waits for every call to finish, and a call whose pool task is stuck never
    // does: run it on a thread of its own and stop waiting for it at the bound.
    // Its own state and raw pointers: when it is abandoned it may outlive this object (the
    // gRPC server and the pool are then leaked, never destroyed).
    struct StopState {
      std::mutex mu;
      std::condition_variable cv;
      bool done = false;
      std::size_t abandoned_workers = 0;
    };
    auto st = std::make_shared<StopState>();
    grpc::Server* grpc_server = server_.get();
    WorkerPool* pool = pool_.get();
    std::thread stopper([st, grpc_server, pool, deadline_s, bound] {
      if (grpc_server != nullptr) {
        grpc_server->Shutdown(std::chrono::system_clock::now() +
                              std::chrono::milliseconds(static_cast<long>(deadline_s * 1000)));
      }
      // Queued tasks still run (their calls are cancelled by now and finish quickly).
      if (pool != nullptr) {
        const double left =
            std::chrono::duration<double>(bound - std::chrono::steady_clock::now()).count();
        const std::size_t abandoned = pool->Shutdown(std::max(0.0, left));
        std::lock_guard<std::mutex> lock(st->mu);
        st->abandoned_workers = abandoned;
      }
      std::lock_guard<std::mutex> lock(st->mu);
      st->done = true;
      st->cv.notify_all();
    });
    bool done = false;
    std::size_t abandoned_workers = 0;
    {
      std::unique_lock<std::mutex> lock(st->mu);
      // A little beyond the bound, so that the pool's own bounded wait can end first.
      done =
          st->cv.wait_until(lock, bound + std::chrono::milliseconds(200), [&] { return st->done; });
      abandoned_workers = st->abandoned_workers;
    }
    if (done) {
      stopper.join();
      if (server_ != nullptr) Log(LogLevel::kInfo, "stopped");
    } else {
      stopper.detach();
      Log(LogLevel::kError, "shutdown bound reached: stuck work abandoned",
          {.detail =
               absl::StrCat(pool != nullptr ? pool->running() : 0,
                            " task(s) still running on the worker pool after ", bound_s, " s")});
    }
    {
      std::lock_guard<std::mutex> lock(mu_);
      stopped_ = true;
      // Abandoned workers still hold tasks that point into the services.
      abandoned_ = !done || abandoned_workers > 0;
    }
    cv_.notify_all();
  });
}

void Server::Wait() {
  std::unique_lock<std::mutex> lock(mu_);
  cv_.wait(lock, [this] { return stopped_; });
}

int Server::RunUntilSignal() {
  const sigset_t set = ShutdownSignals();
  int sig = 0;
  sigwait(&set, &sig);
  Log(LogLevel::kInfo, "signal", {.detail = sig == SIGTERM ? "SIGTERM" : "SIGINT"});
  Shutdown();
  Wait();
  if (abandoned()) {
    std::fflush(nullptr);
    std::_Exit(0);
  }
  return 0;
}

}  // namespace inkcell::rpc
