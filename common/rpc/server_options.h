// Options every inkcell daemon shares: where to listen, TLS/mTLS files, bearer tokens, message
// size limits, keepalive policy, shutdown bounds and the bounded worker pool. The flags that set
// them (--listen, --tls-cert, ...) are in flags.h.
//
// Shutdown is bounded whatever is in flight: it returns at most
// shutdown_deadline_s + shutdown_grace_s + 0.2 s after it began. Calls get
// shutdown_deadline_s to finish and are then cancelled; cancelled calls and queued pool work get
// shutdown_grace_s more; work still stuck after that (a task blocked on a FIFO) is abandoned.
//
//   inkcell::rpc::ServerOptions options;            // 127.0.0.1:0, insecure, 2 MiB receive limit
//   options.listen = "0.0.0.0:7001";
//   INKCELL_RETURN_IF_ERROR(options.Validate());    // refuses insecure on 0.0.0.0
#pragma once

#include <cstdint>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "common/rpc/worker_pool.h"

namespace inkcell::rpc {

struct ServerOptions {
  /// HOST:PORT ("127.0.0.1:7001", "[::1]:0", "0.0.0.0:7001"); port 0 picks a free port.
  std::string listen = "127.0.0.1:0";
  /// PEM server certificate chain and private key. Both empty = insecure (loopback only).
  std::string tls_cert, tls_key;
  /// PEM CA bundle. Set: mutual TLS, every client must present a certificate signed by it
  /// (GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY). Needs tls_cert/tls_key.
  std::string tls_ca;
  /// Bearer-token file (see auth.h for the format). Set: every call needs a token whose role the
  /// method allows. Needs TLS: tokens would travel in clear otherwise.
  std::string tokens_file;
  int max_receive_bytes =
      2 << 20;  ///< largest accepted message (bytes); larger → RESOURCE_EXHAUSTED
  int max_send_bytes = 64 << 20;  ///< largest sent message (bytes)
  /// Clients may ping this often without data (ms). 10 s lets clients ping every 30 s.
  int keepalive_min_ping_interval_ms = 10'000;
  int keepalive_time_ms = 60'000;     ///< the server pings idle connections this often (ms)
  int keepalive_timeout_ms = 20'000;  ///< and drops them when a ping is not answered in this (ms)
  double shutdown_deadline_s = 5.0;   ///< graceful-shutdown budget; then calls are cancelled
  /// After the deadline, this long for cancelled calls and queued work; then stuck work is
  /// abandoned and shutdown returns (s).
  double shutdown_grace_s = 5.0;
  WorkerPoolOptions pool;  ///< heavy work of the handlers
  /// Health says NOT_SERVING while a directory the daemon writes (Server::WatchFreeSpace) has
  /// less free space than this (bytes); 0 = never.
  std::uint64_t min_free_bytes = std::uint64_t{1} << 30;
  /// HOST:PORT of the Prometheus metrics endpoint (plain HTTP, GET /metrics, see
  /// common/metrics/http_exporter.h); empty = no metrics endpoint.
  std::string metrics_listen;

  /// INVALID_ARGUMENT naming the flag: malformed --listen, a TLS key without a certificate (or
  /// the reverse), --tls-ca or --tokens without TLS, insecure mode on an address that is not
  /// loopback, limits out of range (shutdown deadline and grace 0..600 s, --stuck-after
  /// 0.01..86400 s), a malformed --metrics-listen.
  absl::Status Validate() const;
  bool tls() const { return !tls_cert.empty(); }
};

/// Splits "HOST:PORT" / "[V6]:PORT". INVALID_ARGUMENT naming `--listen` when malformed.
absl::Status SplitHostPort(absl::string_view address, std::string* host, int* port);

/// True for localhost, 127.0.0.0/8 and ::1 (the only hosts insecure mode may bind).
bool IsLoopbackHost(absl::string_view host);

}  // namespace inkcell::rpc
