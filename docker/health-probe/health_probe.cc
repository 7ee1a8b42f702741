// inkcell-health-probe: one grpc.health.v1.Health/Check against a daemon, for container health
// checks (Dockerfile HEALTHCHECK, compose healthcheck, Kubernetes exec probes). Kubernetes'
// built-in gRPC probe speaks no TLS, and the daemons serve TLS (mutual TLS when they have
// --tls-ca) whenever they listen off loopback, so the images carry this probe instead.
//
//   inkcell-health-probe --addr 127.0.0.1:7001                  # TLS from /secrets/tls
//   inkcell-health-probe --addr 127.0.0.1:7005 --service inkcell.v1.JobService --tls-dir ''
//
// With --tls-dir DIR (default /secrets/tls, the layout of deploy/compose.yaml and deploy/k8s):
// DIR/ca.pem verifies the server, DIR/client.pem + DIR/client.key are the client certificate
// for mutual TLS (either may be absent: then no client certificate is sent); --tls-ca,
// --tls-cert and --tls-key name the files one by one instead. No CA at all: an insecure channel
// (a daemon on loopback without TLS). The server's certificate is checked for --server-name
// (default localhost, which the cell's server certificate carries for these probes). Health is
// open to every caller: no token is sent.
//
// Exit status: 0 SERVING; 1 NOT_SERVING, UNKNOWN or the call failed (one line on stderr); 2 a
// wrong command line.
#include <unistd.h>

#include <cstdio>
#include <optional>
#include <string>

#include "absl/flags/flag.h"
#include "common/command_line.h"
#include "common/rpc/client.h"

ABSL_FLAG(std::string, addr, "", "HOST:PORT of the daemon (e.g. 127.0.0.1:7001)");
ABSL_FLAG(std::string, service, "",
          "service name to ask for (\"\" = the whole server; e.g. inkcell.v1.ScanService)");
ABSL_FLAG(std::string, tls_dir, "/secrets/tls",
          "directory with ca.pem and client.pem/client.key; '' or a directory without ca.pem: "
          "insecure unless --tls-ca is given");
ABSL_FLAG(std::string, tls_ca, "", "PEM CA bundle that verifies the server (overrides DIR/ca.pem)");
ABSL_FLAG(std::string, tls_cert, "", "PEM client certificate (overrides DIR/client.pem)");
ABSL_FLAG(std::string, tls_key, "", "PEM client key (overrides DIR/client.key)");
ABSL_FLAG(std::string, server_name, "localhost", "name the server's certificate must carry");
ABSL_FLAG(double, timeout, 3, "seconds to wait for the answer");

namespace {

bool Readable(const std::string& path) { return !path.empty() && access(path.c_str(), R_OK) == 0; }

// `flag` when given, else DIR/name when that file is readable, else "".
std::string Pick(const std::string& flag, const std::string& dir, const char* name) {
  if (!flag.empty()) return flag;
  if (dir.empty()) return "";
  const std::string path = dir + "/" + name;
  return Readable(path) ? path : "";
}

}  // namespace

int main(int argc, char** argv) {
  inkcell::CommandLine cl(
      "inkcell-health-probe",
      "usage: inkcell-health-probe --addr HOST:PORT [flags]\n\n"
      "One grpc.health.v1.Health/Check against an inkcell daemon, over TLS when a CA is found; "
      "exit 0 when it answers SERVING (container health checks and Kubernetes exec probes).\n\n"
      "example:\n  inkcell-health-probe --addr 127.0.0.1:7001 --service inkcell.v1.ScanService\n");
  cl.TakeFlagsDefinedIn(__FILE__).Require(FLAGS_addr);
  if (std::optional<int> exit = cl.ParseForMain(argc, argv)) return *exit;

  const std::string dir = absl::GetFlag(FLAGS_tls_dir);
  inkcell::rpc::ChannelOptions o;
  o.target = absl::GetFlag(FLAGS_addr);
  o.tls_ca = Pick(absl::GetFlag(FLAGS_tls_ca), dir, "ca.pem");
  if (!o.tls_ca.empty()) {
    o.tls_cert = Pick(absl::GetFlag(FLAGS_tls_cert), dir, "client.pem");
    o.tls_key = Pick(absl::GetFlag(FLAGS_tls_key), dir, "client.key");
    if (o.tls_cert.empty() || o.tls_key.empty()) o.tls_cert = o.tls_key = "";
    o.server_name = absl::GetFlag(FLAGS_server_name);
  }
  const std::string service = absl::GetFlag(FLAGS_service);
  const std::string what = o.target + (service.empty() ? "" : " " + service);
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel = inkcell::rpc::MakeChannel(o);
  if (!channel.ok()) {
    std::fprintf(stderr, "inkcell-health-probe: %s\n", channel.status().ToString().c_str());
    return 1;
  }
  absl::StatusOr<bool> serving =
      inkcell::rpc::CheckHealth(*channel, service, absl::GetFlag(FLAGS_timeout));
  if (!serving.ok()) {
    std::fprintf(stderr, "inkcell-health-probe: %s: %s\n", what.c_str(),
                 serving.status().ToString().c_str());
    return 1;
  }
  if (!*serving) {
    std::fprintf(stderr, "inkcell-health-probe: %s: NOT_SERVING\n", what.c_str());
    return 1;
  }
  std::printf("%s: SERVING (%s)\n", what.c_str(), o.tls_ca.empty() ? "insecure" : "TLS");
  return 0;
}
