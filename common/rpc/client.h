// Client side of the bootstrap: channels to inkcell services with the matching TLS, token and
// keepalive settings, and a grpc.health.v1 check without generated health stubs.
//
//   inkcell::rpc::ChannelOptions o;
//   o.target = "scan.cell-3:7001";
//   o.tls_ca = "/etc/inkcell/ca.pem";                   // TLS; plus tls_cert/tls_key for mTLS
//   o.token = "9f1c...e2";                               // sent as "authorization: Bearer ..."
//   absl::StatusOr<std::shared_ptr<grpc::Channel>> ch = inkcell::rpc::MakeChannel(o);
//   auto stub = inkcell::v1::ScanService::NewStub(*ch);
//   absl::StatusOr<bool> up = inkcell::rpc::CheckHealth(*ch, "inkcell.v1.ScanService", 2.0);
#pragma once

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "grpcpp/channel.h"

namespace inkcell::rpc {

struct ChannelOptions {
  std::string target;  ///< HOST:PORT
  /// PEM files. tls_ca empty = insecure channel (loopback servers only). tls_cert + tls_key:
  /// the client certificate for mutual TLS.
  std::string tls_ca, tls_cert, tls_key;
  /// Expected server name in its certificate when it differs from the target host.
  std::string server_name;
  /// Bearer token for every call (needs TLS: gRPC drops call credentials on insecure channels).
  std::string token;
  int max_receive_bytes = 64 << 20;  ///< largest accepted response (bytes)
  int keepalive_time_ms = 30'000;    ///< ping the server this often (the servers permit 30 s)
};

/// INVALID_ARGUMENT for an empty target, a token without TLS or half a client certificate;
/// NOT_FOUND when a PEM file is missing. The channel connects lazily.
absl::StatusOr<std::shared_ptr<grpc::Channel>> MakeChannel(const ChannelOptions& options);

/// grpc.health.v1.Health/Check of `service` ("" = the whole server) within `timeout_s` seconds:
/// true for SERVING, false for NOT_SERVING or UNKNOWN; the call's error otherwise (NOT_FOUND for
/// a service the server does not know, UNAVAILABLE when it is down).
/// Blocks the calling thread: never call it from a callback reaction.
absl::StatusOr<bool> CheckHealth(const std::shared_ptr<grpc::Channel>& channel,
                                 absl::string_view service, double timeout_s);

}  // namespace inkcell::rpc
