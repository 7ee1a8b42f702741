#include "common/rpc/server_options.h"

#include <arpa/inet.h>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"

namespace inkcell::rpc {

absl::Status SplitHostPort(absl::string_view address, std::string* host, int* port) {
  const auto bad = [&](absl::string_view why) {
    return absl::InvalidArgumentError(
        absl::StrCat("--listen: '", address, "' ", why, "; say HOST:PORT, e.g. 127.0.0.1:7001"));
  };
  std::size_t colon;
  if (!address.empty() && address[0] == '[') {
    const std::size_t close = address.find(']');
    if (close == absl::string_view::npos || close + 1 >= address.size() ||
        address[close + 1] != ':') {
      return bad("is not [V6]:PORT");
    }
    *host = std::string(address.substr(1, close - 1));
    colon = close + 1;
  } else {
    colon = address.rfind(':');
    if (colon == absl::string_view::npos) return bad("has no port");
    *host = std::string(address.substr(0, colon));
    if (host->find(':') != std::string::npos) return bad("needs brackets around an IPv6 host");
  }
  if (host->empty()) return bad("has no host");
  if (!absl::SimpleAtoi(address.substr(colon + 1), port) || *port < 0 || *port > 65535) {
    return bad("has no port in 0..65535");
  }
  return absl::OkStatus();
}

bool IsLoopbackHost(absl::string_view host) {
  if (host == "localhost") return true;
  const std::string h(host);
  in_addr v4{};
  if (inet_pton(AF_INET, h.c_str(), &v4) == 1) return (ntohl(v4.s_addr) >> 24) == 127;
  in6_addr v6{};
  if (inet_pton(AF_INET6, h.c_str(), &v6) == 1) return IN6_IS_ADDR_LOOPBACK(&v6);
  return false;
}

absl::Status ServerOptions::Validate() const {
  std::string host;
  int port = 0;
  if (absl::Status s = SplitHostPort(listen, &host, &port); !s.ok()) return s;
  if (!metrics_listen.empty()) {
    std::string metrics_host;
    int metrics_port = 0;
    if (absl::Status s = SplitHostPort(metrics_listen, &metrics_host, &metrics_port); !s.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("--metrics-listen: '", metrics_listen.substr(0, 100), "' is not HOST:PORT"));
    }
  }
  if (tls_cert.empty() != tls_key.empty()) {
    return absl::InvalidArgumentError(
        "--tls-cert and --tls-key go together: give both (TLS) or neither (loopback only)");
  }
  if (!tls_ca.empty() && !tls()) {
    return absl::InvalidArgumentError("--tls-ca (mutual TLS) needs --tls-cert and --tls-key");
  }
  if (!tokens_file.empty() && !tls()) {
    return absl::InvalidArgumentError(
        "--tokens needs --tls-cert and --tls-key: bearer tokens must not travel in clear");
  }
  if (!tls() && !IsLoopbackHost(host)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--listen ", listen,
        ": insecure mode (no --tls-cert/--tls-key) is only allowed on a loopback address "
        "(127.0.0.1, ::1, localhost); give TLS files or listen on 127.0.0.1"));
  }
  if (max_receive_bytes < 1024 || max_receive_bytes > (64 << 20)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--max-receive-bytes: ", max_receive_bytes, "; must be 1 KiB..64 MiB"));
  }
  if (max_send_bytes < 1024) {
    return absl::InvalidArgumentError(
        absl::StrCat("--max-send-bytes: ", max_send_bytes, "; must be ≥ 1 KiB"));
  }
  if (keepalive_min_ping_interval_ms < 1000 || keepalive_time_ms < 1000 ||
      keepalive_timeout_ms < 1000) {
    return absl::InvalidArgumentError("keepalive intervals must be ≥ 1000 ms");
  }
  if (!(shutdown_deadline_s >= 0 && shutdown_deadline_s <= 600)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--shutdown-deadline: ", shutdown_deadline_s, " s; must be 0..600"));
  }
  if (!(shutdown_grace_s >= 0 && shutdown_grace_s <= 600)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--shutdown-grace: ", shutdown_grace_s, " s; must be 0..600"));
  }
  if (absl::Status s = pool.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("--workers/--queue/--stuck-after: ", s.message()));
  }
  return absl::OkStatus();
}

}  // namespace inkcell::rpc
