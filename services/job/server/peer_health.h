// Watches the job service's peers (the four stage services) with grpc.health.v1 checks and
// reports when their overall health changes, so the job service can say NOT_SERVING while a
// dependency is down (a job would only stall).
//
//   PeerHealthWatcher w({{"scan", scan_ch}, ...}, absl::Seconds(2),
//                       [&](bool all_up, const std::string& down) {
//                         server->SetServing("inkcell.v1.JobService", all_up); });
//   w.Start();
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "absl/time/time.h"
#include "grpcpp/channel.h"

namespace inkcell::job {

class PeerHealthWatcher {
 public:
  /// `on_change(all_up, first_down_name)` is called from the watcher's thread after the first
  /// round and whenever the overall state changes.
  PeerHealthWatcher(std::vector<std::pair<std::string, std::shared_ptr<grpc::Channel>>> peers,
                    absl::Duration period,
                    std::function<void(bool all_up, const std::string& down)> on_change);
  ~PeerHealthWatcher();  ///< Stop()s
  void Start();
  void Stop();

 private:
  void Run();
  std::vector<std::pair<std::string, std::shared_ptr<grpc::Channel>>> peers_;
  absl::Duration period_;
  std::function<void(bool, const std::string&)> on_change_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace inkcell::job
