// inkcell-hmi's HTTP side: the operator page (plain HTML/CSS/JS served from the binary) and the
// small JSON API it polls, over the job and motion services' gRPC API only — the page never
// reads the job store. Every request carries the operator's own bearer token (the same tokens
// and roles as the gRPC API: the job service decides what a role may do, the page only shows
// its answer), kept server-side in a session whose id is an HttpOnly, SameSite=Strict cookie;
// every state-changing request also needs the session's CSRF token in X-CSRF-Token and, when
// the browser sends one, an Origin equal to the page's. Images (plan preview, inspection
// overlay) are the files the job record names, served only from beneath image_root; the
// trajectory plot is the motion service's (GetTrajectoryPlot, with the session's token).
//
//   HmiOptions o;  o.job_target = "127.0.0.1:7005";  o.job_tls_ca = "ca.pem";
//   auto hmi = HmiServer::Start(o);          // binds o.listen; (*hmi)->port()
//
// JSON API (all GET but login need a session; POSTs need X-CSRF-Token):
//   POST /api/login {token}          → {csrf}; 401 when the job service refuses the token
//   POST /api/logout
//   GET  /api/session                → {csrf}
//   GET  /api/cell                   → {current, queue[], jobs[], bus}: the live jobs listed by
//        state each poll, a GetJob for each that ended, a full listing only every 60 s
//   GET  /api/audit[?job=J]          → {records[]}: the newest 50 of the audit trail (ListAudit;
//        operator, admin, plant)
//   GET  /api/recipes                → {recipes[]}
//   POST /api/recipe {recipe}        → {recipe: {name, version}} (CreateRecipe: admin only)
//   GET  /api/job?id=J               → {job, events[]}
//   GET  /api/image?id=J&kind=preview|overlay|trajectory → image/png
//   POST /api/cancel {job_id, reason}, /api/resolve {job_id, inked, note} → {job}; all POSTs
//        answer
//        {error, code} with 400/401/403/404/409 for INVALID_ARGUMENT, UNAUTHENTICATED,
//        PERMISSION_DENIED, NOT_FOUND, FAILED_PRECONDITION
#pragma once

#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace inkcell::hmi {

struct HmiOptions {
  std::string listen = "127.0.0.1:8443";  ///< HOST:PORT; port 0 picks a free one
  /// PEM certificate chain and key of the page (HTTPS). Both empty: plain HTTP, loopback only.
  std::string tls_cert, tls_key;
  std::string job_target;  ///< the job service, HOST:PORT (required)
  /// The motion service (bus state, trajectory plots); empty = neither shown.
  std::string motion_target;
  /// CA bundles for TLS to the job and the motion service (empty: an insecure channel, loopback
  /// only; no token is sent on it, so that service must run without tokens).
  std::string job_tls_ca, motion_tls_ca;
  std::string peer_server_name;  ///< the services' certificate name when not their host
  /// Absolute directory beneath which the images a job names may be served; empty = none.
  std::string image_root;
  double session_ttl_s = 8 * 3600;  ///< a session ends this long after its login
  /// INVALID_ARGUMENT naming the field.
  absl::Status Validate() const;
};

class HmiServer {
 public:
  /// Binds and serves on a thread of its own. INVALID_ARGUMENT for bad options, UNAVAILABLE
  /// when the address cannot be bound, NOT_FOUND for a missing PEM file.
  static absl::StatusOr<std::unique_ptr<HmiServer>> Start(const HmiOptions& options);
  ~HmiServer();  ///< stops serving
  HmiServer(const HmiServer&) = delete;
  HmiServer& operator=(const HmiServer&) = delete;

  int port() const;
  std::string address() const;

 private:
  struct Impl;
  explicit HmiServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace inkcell::hmi
