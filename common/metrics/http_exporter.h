// Serves a Registry over HTTP for Prometheus: GET /metrics answers the text exposition format
// 0.0.4 ("text/plain; version=0.0.4; charset=utf-8"); every other path is 404, every other
// method 405. Plain HTTP on its own port (the metrics carry counts and names, no job data), two
// threads, a 5 s read timeout per connection.
//
//   auto exporter = inkcell::metrics::HttpExporter::Start(registry, "127.0.0.1", 0);
//   if (!exporter.ok()) return exporter.status();
//   std::printf("metrics on %s\n", (*exporter)->address().c_str());   // curl HOST:PORT/metrics
#pragma once

#include <memory>
#include <string>
#include <thread>

#include "absl/status/statusor.h"
#include "common/metrics/registry.h"

namespace inkcell::metrics {

class HttpExporter {
 public:
  /// Binds `host` ("127.0.0.1", "::1", "0.0.0.0") and `port` (0 picks a free one) and serves
  /// `registry`, which must outlive the exporter. UNAVAILABLE when it cannot be bound.
  static absl::StatusOr<std::unique_ptr<HttpExporter>> Start(const Registry& registry,
                                                             const std::string& host, int port);
  /// Stops serving and joins the thread.
  ~HttpExporter();
  HttpExporter(const HttpExporter&) = delete;
  HttpExporter& operator=(const HttpExporter&) = delete;

  int port() const { return port_; }
  /// "HOST:PORT" with the bound port.
  std::string address() const;

 private:
  struct Impl;
  HttpExporter() = default;
  std::unique_ptr<Impl> impl_;
  std::string host_;
  int port_ = 0;
  std::thread thread_;
};

}  // namespace inkcell::metrics
