#include "common/rpc/metrics_interceptor.h"

#include <chrono>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "absl/strings/strip.h"

namespace inkcell::rpc {
namespace {

struct RpcFamilies {
  metrics::Family<metrics::Counter>* started = nullptr;
  metrics::Family<metrics::Counter>* handled = nullptr;
  metrics::Family<metrics::Histogram>* seconds = nullptr;
};

const char* CallType(grpc::experimental::ServerRpcInfo::Type t) {
  using Type = grpc::experimental::ServerRpcInfo::Type;
  switch (t) {
    case Type::UNARY:
      return "unary";
    case Type::SERVER_STREAMING:
      return "server_stream";
    case Type::CLIENT_STREAMING:
      return "client_stream";
    default:
      return "bidi_stream";
  }
}

class MetricsInterceptor final : public grpc::experimental::Interceptor {
 public:
  MetricsInterceptor(const RpcFamilies& f, grpc::experimental::ServerRpcInfo* info)
      : f_(f), start_(std::chrono::steady_clock::now()) {
    // "/inkcell.v1.JobService/GetJob" → service, method.
    const absl::string_view full = info->method() != nullptr ? info->method() : "";
    const absl::string_view path = absl::StripPrefix(full, "/");
    const std::size_t slash = path.find('/');
    service_ = std::string(slash == absl::string_view::npos ? "unknown" : path.substr(0, slash));
    method_ = std::string(slash == absl::string_view::npos ? path : path.substr(slash + 1));
    type_ = CallType(info->type());
    f_.started->With({service_, method_, type_}).Inc();
  }

  void Intercept(grpc::experimental::InterceptorBatchMethods* methods) override {
    if (methods->QueryInterceptionHookPoint(
            grpc::experimental::InterceptionHookPoints::PRE_SEND_STATUS)) {
      const grpc::Status s = methods->GetSendStatus();
      const std::string code =
          absl::StatusCodeToString(static_cast<absl::StatusCode>(s.error_code()));
      const double seconds =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
      f_.handled->With({service_, method_, type_, code}).Inc();
      f_.seconds->With({service_, method_, code}).Observe(seconds);
    }
    methods->Proceed();
  }

 private:
  const RpcFamilies& f_;
  const std::chrono::steady_clock::time_point start_;
  std::string service_, method_, type_;
};

class MetricsInterceptorFactory final
    : public grpc::experimental::ServerInterceptorFactoryInterface {
 public:
  explicit MetricsInterceptorFactory(RpcFamilies f) : f_(f) {}
  grpc::experimental::Interceptor* CreateServerInterceptor(
      grpc::experimental::ServerRpcInfo* info) override {
    return new MetricsInterceptor(f_, info);
  }

 private:
  const RpcFamilies f_;
};

}  // namespace

absl::StatusOr<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>>
MakeMetricsInterceptorFactory(metrics::Registry& registry) {
  RpcFamilies f;
  auto started =
      registry.AddCounter("inkcell_grpc_server_started_total", "gRPC calls started on the server.",
                          {"grpc_service", "grpc_method", "grpc_type"});
  if (!started.ok()) return started.status();
  auto handled = registry.AddCounter("inkcell_grpc_server_handled_total",
                                     "gRPC calls completed on the server, by status code.",
                                     {"grpc_service", "grpc_method", "grpc_type", "grpc_code"});
  if (!handled.ok()) return handled.status();
  auto seconds =
      registry.AddHistogram("inkcell_grpc_server_handling_seconds",
                            "Time from a gRPC call's start to its status, by status code, seconds.",
                            {"grpc_service", "grpc_method", "grpc_code"}, metrics::kLatencyBuckets);
  if (!seconds.ok()) return seconds.status();
  f.started = *started;
  f.handled = *handled;
  f.seconds = *seconds;
  return std::make_unique<MetricsInterceptorFactory>(f);
}

}  // namespace inkcell::rpc
