#include "services/job/server/peer_health.h"

#include <chrono>
#include <optional>

#include "common/rpc/client.h"

namespace inkcell::job {

PeerHealthWatcher::PeerHealthWatcher(
    std::vector<std::pair<std::string, std::shared_ptr<grpc::Channel>>> peers,
    absl::Duration period, std::function<void(bool, const std::string&)> on_change)
    : peers_(std::move(peers)), period_(period), on_change_(std::move(on_change)) {}

PeerHealthWatcher::~PeerHealthWatcher() { Stop(); }

void PeerHealthWatcher::Start() {
  stop_ = false;
  thread_ = std::thread([this] { Run(); });
}

void PeerHealthWatcher::Stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

void PeerHealthWatcher::Run() {
  std::optional<bool> last;
  while (!stop_.load()) {
    bool all = true;
    std::string down;
    for (const auto& [name, channel] : peers_) {
      absl::StatusOr<bool> up = rpc::CheckHealth(channel, "", 1.0);
      if (!up.ok() || !*up) {
        if (all) down = name;
        all = false;
      }
    }
    if (!last || *last != all) {
      on_change_(all, down);
      last = all;
    }
    const absl::Time until = absl::Now() + period_;
    while (!stop_.load() && absl::Now() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
}

}  // namespace inkcell::job
