#include "common/rpc/flags.h"

#include <cstdint>
#include <string>

#include "absl/flags/flag.h"
#include "common/rpc/log.h"

// Defaults are ServerOptions' own; a daemon replaces them with SetServerFlagDefaults.
ABSL_FLAG(std::string, listen, inkcell::rpc::ServerOptions{}.listen,
          "HOST:PORT to serve on; port 0 picks a free port");
ABSL_FLAG(std::string, tls_cert, "", "PEM server certificate chain (enables TLS)");
ABSL_FLAG(std::string, tls_key, "", "PEM server private key");
ABSL_FLAG(std::string, tls_ca, "",
          "PEM CA bundle: require and verify client certificates (mutual TLS)");
ABSL_FLAG(std::string, tokens, "",
          "bearer-token file, lines 'ROLE TOKEN [NAME]', roles mes/operator/admin; tokens 32+ "
          "printable characters without '#', '#' comments on lines of their own; a client that "
          "fails authentication 3 times is locked out for 1 s, doubling per further failure up "
          "to 60 s (needs TLS)");
ABSL_FLAG(int, max_receive_bytes, inkcell::rpc::ServerOptions{}.max_receive_bytes,
          "largest accepted message, bytes (1 KiB..64 MiB)");
ABSL_FLAG(int, max_send_bytes, inkcell::rpc::ServerOptions{}.max_send_bytes,
          "largest sent message, bytes");
ABSL_FLAG(int, workers, inkcell::rpc::ServerOptions{}.pool.threads,
          "worker threads for the heavy stage work");
ABSL_FLAG(int, queue, inkcell::rpc::ServerOptions{}.pool.queue_capacity,
          "tasks that may wait for a worker; beyond it calls get RESOURCE_EXHAUSTED");
ABSL_FLAG(double, stuck_after, inkcell::rpc::ServerOptions{}.pool.stuck_after_s,
          "seconds after which a running task counts as stuck; while every worker runs a stuck "
          "task, health says NOT_SERVING");
ABSL_FLAG(std::string, metrics_listen, "",
          "HOST:PORT to serve Prometheus metrics on (plain HTTP, GET /metrics); empty = off");
ABSL_FLAG(std::uint64_t, min_free_bytes, inkcell::rpc::ServerOptions{}.min_free_bytes,
          "health says NOT_SERVING while the data directory's file system has less free space "
          "than this, bytes (0 = never); writes that find the disk full fail with "
          "RESOURCE_EXHAUSTED naming the directory");
ABSL_FLAG(double, shutdown_deadline, inkcell::rpc::ServerOptions{}.shutdown_deadline_s,
          "seconds calls get to finish on SIGTERM before they are cancelled (0..600)");
ABSL_FLAG(double, shutdown_grace, inkcell::rpc::ServerOptions{}.shutdown_grace_s,
          "seconds cancelled calls and queued work get after the deadline; then stuck work is "
          "abandoned, so shutdown ends within --shutdown-deadline + --shutdown-grace seconds "
          "whatever is in flight (0..600)");

ABSL_FLAG(std::string, log_format, "text",
          "stderr log lines: 'text' (one line of words per event, the ball first) or 'json' "
          "(one JSON object per line, for a log collector)");

namespace inkcell::rpc {

absl::Status ApplyLogFlags() {
  absl::StatusOr<LogFormat> f = ParseLogFormat(absl::GetFlag(FLAGS_log_format));
  if (!f.ok()) return f.status();
  SetLogFormat(*f);
  return absl::OkStatus();
}

void SetServerFlagDefaults(const ServerOptions& d) {
  absl::SetFlag(&FLAGS_listen, d.listen);
  absl::SetFlag(&FLAGS_tls_cert, d.tls_cert);
  absl::SetFlag(&FLAGS_tls_key, d.tls_key);
  absl::SetFlag(&FLAGS_tls_ca, d.tls_ca);
  absl::SetFlag(&FLAGS_tokens, d.tokens_file);
  absl::SetFlag(&FLAGS_max_receive_bytes, d.max_receive_bytes);
  absl::SetFlag(&FLAGS_max_send_bytes, d.max_send_bytes);
  absl::SetFlag(&FLAGS_workers, d.pool.threads);
  absl::SetFlag(&FLAGS_queue, d.pool.queue_capacity);
  absl::SetFlag(&FLAGS_stuck_after, d.pool.stuck_after_s);
  absl::SetFlag(&FLAGS_metrics_listen, d.metrics_listen);
  absl::SetFlag(&FLAGS_min_free_bytes, d.min_free_bytes);
  absl::SetFlag(&FLAGS_shutdown_deadline, d.shutdown_deadline_s);
  absl::SetFlag(&FLAGS_shutdown_grace, d.shutdown_grace_s);
}

void TakeServerFlags(CommandLine& cl) {
  cl.Take(FLAGS_listen)
      .Take(FLAGS_tls_cert)
      .Take(FLAGS_tls_key)
      .Take(FLAGS_tls_ca)
      .Take(FLAGS_tokens)
      .Take(FLAGS_max_receive_bytes)
      .Take(FLAGS_max_send_bytes)
      .Take(FLAGS_workers)
      .Take(FLAGS_queue)
      .Take(FLAGS_stuck_after)
      .Take(FLAGS_metrics_listen)
      .Take(FLAGS_min_free_bytes)
      .Take(FLAGS_shutdown_deadline)
      .Take(FLAGS_shutdown_grace)
      .Take(FLAGS_log_format);
}

ServerOptions ServerOptionsFromFlags(ServerOptions o) {
  o.listen = absl::GetFlag(FLAGS_listen);
  o.tls_cert = absl::GetFlag(FLAGS_tls_cert);
  o.tls_key = absl::GetFlag(FLAGS_tls_key);
  o.tls_ca = absl::GetFlag(FLAGS_tls_ca);
  o.tokens_file = absl::GetFlag(FLAGS_tokens);
  o.max_receive_bytes = absl::GetFlag(FLAGS_max_receive_bytes);
  o.max_send_bytes = absl::GetFlag(FLAGS_max_send_bytes);
  o.pool.threads = absl::GetFlag(FLAGS_workers);
  o.pool.queue_capacity = absl::GetFlag(FLAGS_queue);
  o.pool.stuck_after_s = absl::GetFlag(FLAGS_stuck_after);
  o.metrics_listen = absl::GetFlag(FLAGS_metrics_listen);
  o.min_free_bytes = absl::GetFlag(FLAGS_min_free_bytes);
  o.shutdown_deadline_s = absl::GetFlag(FLAGS_shutdown_deadline);
  o.shutdown_grace_s = absl::GetFlag(FLAGS_shutdown_grace);
  return o;
}

}  // namespace inkcell::rpc
