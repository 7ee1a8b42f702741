#include "common/rpc/client.h"

#include <chrono>
#include <future>

#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "common/rpc/status.h"
#include "grpcpp/create_channel.h"
#include "grpcpp/generic/generic_stub.h"
#include "grpcpp/security/credentials.h"
#include "grpcpp/support/byte_buffer.h"
#include "grpcpp/support/channel_arguments.h"

namespace inkcell::rpc {
namespace {

absl::Status ReadPem(const std::string& path, std::string* out) {
  if (path.empty()) return absl::OkStatus();
  absl::StatusOr<std::string> text = ReadFileToString(path, std::size_t{1} << 20);
  if (!text.ok()) return text.status();
  *out = *std::move(text);
  return absl::OkStatus();
}

// Reads a protobuf varint at `*pos`; false at the end of `bytes` or on a malformed one.
bool ReadVarint(const std::string& bytes, std::size_t* pos, std::uint64_t* value) {
  *value = 0;
  for (int shift = 0; shift < 64 && *pos < bytes.size(); shift += 7) {
    const auto b = static_cast<std::uint8_t>(bytes[(*pos)++]);
    *value |= std::uint64_t{b & 0x7fu} << shift;
    if ((b & 0x80) == 0) return true;
  }
  return false;
}

}  // namespace

absl::StatusOr<std::shared_ptr<grpc::Channel>> MakeChannel(const ChannelOptions& o) {
  if (o.target.empty()) return absl::InvalidArgumentError("channel: empty target");
  if (!o.token.empty() && o.tls_ca.empty()) {
    return absl::InvalidArgumentError("channel: a token needs TLS (tls_ca)");
  }
  if (o.tls_cert.empty() != o.tls_key.empty()) {
    return absl::InvalidArgumentError("channel: tls_cert and tls_key go together");
  }
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(o.max_receive_bytes);
  args.SetInt(GRPC_ARG_KEEPALIVE_TIME_MS, o.keepalive_time_ms);
  args.SetInt(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, 20'000);
  if (!o.server_name.empty()) args.SetSslTargetNameOverride(o.server_name);
  std::shared_ptr<grpc::ChannelCredentials> creds;
  if (o.tls_ca.empty()) {
    creds = grpc::InsecureChannelCredentials();
  } else {
    grpc::SslCredentialsOptions ssl;
    if (absl::Status s = ReadPem(o.tls_ca, &ssl.pem_root_certs); !s.ok()) return s;
    if (absl::Status s = ReadPem(o.tls_cert, &ssl.pem_cert_chain); !s.ok()) return s;
    if (absl::Status s = ReadPem(o.tls_key, &ssl.pem_private_key); !s.ok()) return s;
    creds = grpc::SslCredentials(ssl);
    if (!o.token.empty()) {
      creds = grpc::CompositeChannelCredentials(creds, grpc::AccessTokenCredentials(o.token));
    }
  }
  return grpc::CreateCustomChannel(o.target, creds, args);
}

absl::StatusOr<bool> CheckHealth(const std::shared_ptr<grpc::Channel>& channel,
                                 absl::string_view service, double timeout_s) {
  // HealthCheckRequest { string service = 1; } encoded by hand: the health protos are not
  // generated in this build (the server side is built into libgrpc++).
  std::string request;
  if (!service.empty()) {
    request.push_back(0x0a);
    std::uint64_t n = service.size();
    while (n >= 0x80) {
      request.push_back(static_cast<char>((n & 0x7f) | 0x80));
      n >>= 7;
    }
    request.push_back(static_cast<char>(n));
    request.append(service.data(), service.size());
  }
  grpc::Slice slice(request);
  grpc::ByteBuffer req(&slice, 1), resp;
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() +
                   std::chrono::milliseconds(static_cast<long>(timeout_s * 1000)));
  grpc::GenericStub stub(channel);
  std::promise<grpc::Status> done;
  stub.UnaryCall(&ctx, "/grpc.health.v1.Health/Check", grpc::StubOptions(), &req, &resp,
                 [&done](grpc::Status s) { done.set_value(std::move(s)); });
  const grpc::Status status = done.get_future().get();
  if (!status.ok()) return FromGrpcStatus(status);
  std::vector<grpc::Slice> slices;
  if (!resp.Dump(&slices).ok()) return absl::InternalError("health: unreadable response");
  std::string bytes;
  for (const grpc::Slice& s : slices) {
    bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
  }
  // HealthCheckResponse { ServingStatus status = 1; }  SERVING = 1.
  std::size_t pos = 0;
  std::uint64_t serving = 0;
  while (pos < bytes.size()) {
    std::uint64_t tag = 0, value = 0;
    if (!ReadVarint(bytes, &pos, &tag) || (tag & 7) != 0 || !ReadVarint(bytes, &pos, &value)) {
      return absl::InternalError("health: malformed response");
    }
    if (tag >> 3 == 1) serving = value;
  }
  return serving == 1;
}

}  // namespace inkcell::rpc
