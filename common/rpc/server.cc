#include "common/rpc/server.h"

#include <pthread.h>
#include <signal.h>

#include <chrono>

#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "common/rpc/log.h"
#include "common/rpc/status.h"
#include "grpcpp/ext/proto_server_reflection_plugin.h"
#include "grpcpp/health_check_service_interface.h"
#include "grpcpp/security/auth_metadata_processor.h"
#include "grpcpp/security/server_credentials.h"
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

// Checks the bearer token of every call against the method's roles (auth.h). Runs on gRPC's
// own thread for auth processing; the work is a hash lookup.
class TokenAuthProcessor : public grpc::AuthMetadataProcessor {
 public:
  TokenAuthProcessor(std::shared_ptr<const TokenTable> tokens,
                     std::shared_ptr<const MethodRoles> roles)
      : tokens_(std::move(tokens)), roles_(std::move(roles)) {}

  bool IsBlocking() const override { return false; }

  grpc::Status Process(const InputMetadata& md, grpc::AuthContext* /*context*/,
                       OutputMetadata* /*consumed*/, OutputMetadata* /*response*/) override {
    absl::string_view method, authorization;
    for (const auto& [key, value] : md) {
      const absl::string_view k(key.data(), key.size());
      if (k == ":path") method = absl::string_view(value.data(), value.size());
      if (k == "authorization") authorization = absl::string_view(value.data(), value.size());
    }
    if (method.empty()) return grpc::Status(grpc::StatusCode::INTERNAL, "call without :path");
    absl::Status s = Authorize(*tokens_, *roles_, method, authorization);
    if (!s.ok()) {
      Log(LogLevel::kWarning, "call refused",
          {.method = method, .code = absl::StatusCodeToString(s.code()), .detail = s.message()});
    }
    return ToGrpcStatus(s);
  }

 private:
  std::shared_ptr<const TokenTable> tokens_;
  std::shared_ptr<const MethodRoles> roles_;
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
                                                       std::string program) {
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
  }
  absl::StatusOr<std::unique_ptr<WorkerPool>> pool = WorkerPool::Create(options.pool);
  if (!pool.ok()) return pool.status();
  server->pool_ = *std::move(pool);
  return server;
}

Server::~Server() {
  Shutdown();
  Wait();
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
    grpc::SslServerCredentialsOptions ssl(
        ca_pem_.empty() ? GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE
                        : GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY);
    ssl.pem_root_certs = ca_pem_;
    ssl.pem_key_cert_pairs.push_back({key_pem_, cert_pem_});
    creds = grpc::SslServerCredentials(ssl);
    if (tokens_ != nullptr) {
      creds->SetAuthMetadataProcessor(std::make_shared<TokenAuthProcessor>(tokens_, roles_));
    }
  } else {
    creds = grpc::InsecureServerCredentials();
  }

  grpc::ServerBuilder builder;
  builder.AddListeningPort(options_.listen, creds, &port_);
  for (auto& s : services_) builder.RegisterService(s.get());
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
  {
    std::lock_guard<std::mutex> lock(mu_);
    grpc::HealthCheckServiceInterface* health = server_->GetHealthCheckService();
    for (const auto& [name, ok] : serving_) health->SetServingStatus(name, ok);
    health->SetServingStatus("", true);
  }
  Log(LogLevel::kInfo, "listening",
      {.detail = absl::StrCat(
           address(), options_.tls() ? (ca_pem_.empty() ? " tls" : " mtls") : " insecure-loopback",
           tokens_ ? " tokens" : "")});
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
  if (server_ == nullptr) return;
  grpc::HealthCheckServiceInterface* health = server_->GetHealthCheckService();
  health->SetServingStatus(full_name, serving);
  bool all = true;
  for (const auto& [name, ok] : serving_) all = all && ok;
  health->SetServingStatus("", all);
}

void Server::Shutdown() {
  std::call_once(shutdown_once_, [this] {
    {
      std::lock_guard<std::mutex> lock(mu_);
      shutting_down_ = true;
    }
    if (server_ != nullptr) {
      Log(LogLevel::kInfo, "shutting down",
          {.detail = absl::StrCat("deadline ", options_.shutdown_deadline_s, " s")});
      // Freezes every status at NOT_SERVING, so load balancers stop sending first.
      server_->GetHealthCheckService()->Shutdown();
      const auto deadline =
          std::chrono::system_clock::now() +
          std::chrono::milliseconds(static_cast<long>(options_.shutdown_deadline_s * 1000));
      server_->Shutdown(deadline);
    }
    // Queued tasks still run (their calls are cancelled by now and finish quickly).
    if (pool_ != nullptr) pool_->Shutdown();
    if (server_ != nullptr) Log(LogLevel::kInfo, "stopped");
  });
}

void Server::Wait() {
  if (server_ != nullptr) server_->Wait();
}

int Server::RunUntilSignal() {
  const sigset_t set = ShutdownSignals();
  int sig = 0;
  sigwait(&set, &sig);
  Log(LogLevel::kInfo, "signal", {.detail = sig == SIGTERM ? "SIGTERM" : "SIGINT"});
  Shutdown();
  Wait();
  return 0;
}

}  // namespace inkcell::rpc
