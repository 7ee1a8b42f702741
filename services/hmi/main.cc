// inkcell-hmi: the operator page of a cell, in the browser of a panel PC. A small HTTPS service
// that talks to the job and motion services over their gRPC API only (hmi_server.h): the cell
// now (current ball and state, bus state, the queue), each job's states with times, the plan
// preview, inspection overlay and trajectory plot, coverage and overflow against the recipe, the
// reason of a failure; an operator cancels a queued job or resolves an IN_DOUBT one, each confirmed
// on the page and recorded in the job's events with who did it. Logins are the cell's bearer
// tokens.
//
//   inkcell-hmi --listen 0.0.0.0:8443 --tls-cert hmi.pem --tls-key hmi.key
//       --job jobd.cell-3:7005 --motion motiond.cell-3:7003 --job-tls-ca ca.pem --motion-tls-ca
//       ca.pem
//       --image-root /data
//
// Logs one line per login, logout and action on stderr (--log-format text or json, log.h).
// Prints "listening on HOST:PORT" once serving; SIGTERM/SIGINT stop it (exit 0). Exit 2 for a
// bad command line, 1 when it cannot start.
#include <signal.h>

#include <cstdio>
#include <iostream>

#include "absl/flags/flag.h"
#include "common/command_line.h"
#include "common/rpc/log.h"
#include "services/hmi/hmi_server.h"

ABSL_FLAG(std::string, listen, inkcell::hmi::HmiOptions{}.listen,
          "HOST:PORT to serve the page on (port 0: a free one); plain HTTP only on loopback");
ABSL_FLAG(std::string, tls_cert, "", "PEM certificate chain of the page (HTTPS)");
ABSL_FLAG(std::string, tls_key, "", "PEM private key of the page");
ABSL_FLAG(std::string, job, "127.0.0.1:7005", "the job service, HOST:PORT");
ABSL_FLAG(std::string, motion, "",
          "the motion service, HOST:PORT (bus state, trajectory plots); empty = not shown");
ABSL_FLAG(std::string, job_tls_ca, "",
          "CA bundle for TLS to the job service; the operator's token is sent on each call "
          "(empty: an insecure loopback channel to a job service without tokens)");
ABSL_FLAG(std::string, motion_tls_ca, "", "the same for the motion service");
ABSL_FLAG(std::string, peer_server_name, "", "the services' certificate name when not their host");
ABSL_FLAG(std::string, image_root, "",
          "absolute directory beneath which the preview and overlay images a job names are "
          "served (empty: no images)");
ABSL_FLAG(std::string, log_format, "text",
          "stderr log lines: 'text' (one line of words per event, the ball first) or 'json' "
          "(one JSON object per line, for a log collector)");
ABSL_FLAG(double, session_ttl_s, inkcell::hmi::HmiOptions{}.session_ttl_s,
          "a login lasts this long, s (60..604800)");

int main(int argc, char** argv) {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);  // before any thread: sigwait below takes them
  inkcell::CommandLine cl("inkcell-hmi",
                          "usage: inkcell-hmi [flags]\n\nThe operator page of a cell (see the "
                          "header of services/hmi/main.cc).\n\nexample:\n  inkcell-hmi --listen "
                          "127.0.0.1:8443 --job 127.0.0.1:7005 --motion 127.0.0.1:7003\n");
  cl.TakeFlagsDefinedIn(__FILE__);
  if (absl::Status s = cl.Parse(argc, argv); !s.ok()) {
    std::cerr << "inkcell-hmi: " << s.message() << "\n(see --help)\n";
    return 2;
  }
  if (cl.help()) {
    std::cout << cl.Help();
    return 0;
  }
  absl::StatusOr<inkcell::rpc::LogFormat> format =
      inkcell::rpc::ParseLogFormat(absl::GetFlag(FLAGS_log_format));
  if (!format.ok()) {
    std::cerr << "inkcell-hmi: " << format.status().message() << "\n(see --help)\n";
    return 2;
  }
  inkcell::rpc::SetLogFormat(*format);
  inkcell::rpc::SetLogService("inkcell-hmi");
  inkcell::hmi::HmiOptions o;
  o.listen = absl::GetFlag(FLAGS_listen);
  o.tls_cert = absl::GetFlag(FLAGS_tls_cert);
  o.tls_key = absl::GetFlag(FLAGS_tls_key);
  o.job_target = absl::GetFlag(FLAGS_job);
  o.motion_target = absl::GetFlag(FLAGS_motion);
  o.job_tls_ca = absl::GetFlag(FLAGS_job_tls_ca);
  o.motion_tls_ca = absl::GetFlag(FLAGS_motion_tls_ca);
  o.peer_server_name = absl::GetFlag(FLAGS_peer_server_name);
  o.image_root = absl::GetFlag(FLAGS_image_root);
  o.session_ttl_s = absl::GetFlag(FLAGS_session_ttl_s);
  auto hmi = inkcell::hmi::HmiServer::Start(o);
  if (!hmi.ok()) {
    std::cerr << "inkcell-hmi: " << hmi.status().message() << "\n";
    return hmi.status().code() == absl::StatusCode::kInvalidArgument ? 2 : 1;
  }
  std::printf("listening on %s\n", (*hmi)->address().c_str());
  std::fflush(stdout);
  int sig = 0;
  sigwait(&set, &sig);
  hmi->reset();
  return 0;
}
