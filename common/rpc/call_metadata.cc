#include "common/rpc/call_metadata.h"

#include <algorithm>

namespace inkcell::rpc {

std::string ClientMetadata(const grpc::ServerContextBase& ctx, absl::string_view key) {
  const auto& md = ctx.client_metadata();
  const auto it = md.find(grpc::string_ref(key.data(), key.size()));
  if (it == md.end()) return "";
  return std::string(it->second.data(), std::min<std::size_t>(it->second.size(), 128));
}

}  // namespace inkcell::rpc
