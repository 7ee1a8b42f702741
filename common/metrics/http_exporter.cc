#include "common/metrics/http_exporter.h"

#include <chrono>
#include <cstdlib>

#include "absl/strings/str_cat.h"
#include "httplib.h"

namespace inkcell::metrics {

struct HttpExporter::Impl {
  httplib::Server server;
};

absl::StatusOr<std::unique_ptr<HttpExporter>> HttpExporter::Start(const Registry& registry,
                                                                  const std::string& host,
                                                                  int port) {
  std::unique_ptr<HttpExporter> e(new HttpExporter());
  e->host_ = host;
  e->impl_ = std::make_unique<Impl>();
  httplib::Server& srv = e->impl_->server;
  srv.new_task_queue = [] { return new httplib::ThreadPool(2); };
  // SO_REUSEADDR only: httplib's default adds SO_REUSEPORT, with which a second process could
  // bind the same port and take half of the scrapes.
  srv.set_socket_options([](socket_t sock) {
    int yes = 1;
    setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
  });
  srv.set_read_timeout(5, 0);
  srv.set_write_timeout(5, 0);
  srv.Get("/metrics", [&registry](const httplib::Request&, httplib::Response& res) {
    res.set_content(registry.Render(), "text/plain; version=0.0.4; charset=utf-8");
  });
  auto not_allowed = [](const httplib::Request&, httplib::Response& res) {
    res.status = 405;
    res.set_content("only GET /metrics\n", "text/plain");
  };
  srv.Post("/metrics", not_allowed);
  srv.Put("/metrics", not_allowed);
  srv.Delete("/metrics", not_allowed);
  if (port == 0) {
    port = srv.bind_to_any_port(e->host_);
    if (port <= 0) port = 0;
  } else if (!srv.bind_to_port(e->host_, port)) {
    port = 0;
  }
  if (port == 0) {
    return absl::UnavailableError(absl::StrCat("cannot listen on ", e->address(),
                                               " for metrics (address in use or not local?)"));
  }
  e->port_ = port;
  e->thread_ = std::thread([impl = e->impl_.get()] { impl->server.listen_after_bind(); });
  // stop() is a no-op until the loop runs: wait for it, so that the destructor can always end it.
  for (int i = 0; i < 5000 && !srv.is_running(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return e;
}

HttpExporter::~HttpExporter() {
  if (impl_ != nullptr) impl_->server.stop();
  if (thread_.joinable()) thread_.join();
}

std::string HttpExporter::address() const {
  const bool v6 = host_.find(':') != std::string::npos;
  return v6 ? absl::StrCat("[", host_, "]:", port_) : absl::StrCat(host_, ":", port_);
}

}  // namespace inkcell::metrics
