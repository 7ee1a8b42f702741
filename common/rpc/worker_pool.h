// A bounded worker pool: N threads and a queue of at most Q waiting tasks. gRPC callback
// handlers hand heavy work (scan stage, planning, OpenCV) to it so they never block the reactor
// threads; when the pool is full, Submit says RESOURCE_EXHAUSTED at once instead of queueing
// without bound, and the handler finishes the call with that code.
//
//   absl::StatusOr<std::unique_ptr<inkcell::rpc::WorkerPool>> pool =
//       inkcell::rpc::WorkerPool::Create({.threads = 2, .queue_capacity = 8});
//   absl::Status s = (*pool)->Submit([reactor] { ...; reactor->Finish(grpc::Status::OK); });
//   if (!s.ok()) reactor->Finish(inkcell::rpc::ToGrpcStatus(s));   // RESOURCE_EXHAUSTED
#pragma once

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace inkcell::rpc {

struct WorkerPoolOptions {
  int threads = 2;         ///< worker threads (the heavy stages are single-threaded each)
  int queue_capacity = 8;  ///< tasks waiting beyond the running ones; 0 = only idle workers

  /// INVALID_ARGUMENT unless 1 ≤ threads ≤ 256 and 0 ≤ queue_capacity ≤ 100000.
  absl::Status Validate() const;
};

class WorkerPool {
 public:
  static absl::StatusOr<std::unique_ptr<WorkerPool>> Create(const WorkerPoolOptions& options);
  /// Shutdown().
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  /// Runs `task` on a worker. RESOURCE_EXHAUSTED when `threads` tasks run and `queue_capacity`
  /// wait already; UNAVAILABLE after Shutdown. A task must not throw.
  absl::Status Submit(std::function<void()> task);

  /// Stops accepting tasks, runs the queued ones to the end and joins the threads. Idempotent.
  void Shutdown();

  /// Tasks waiting (not yet started) and tasks running, at this instant.
  std::size_t queued() const;
  std::size_t running() const;
  const WorkerPoolOptions& options() const { return options_; }

 private:
  explicit WorkerPool(const WorkerPoolOptions& options);
  void Run();

  const WorkerPoolOptions options_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::function<void()>> queue_;
  std::size_t running_ = 0;
  bool stopping_ = false;
  std::vector<std::thread> threads_;
};

}  // namespace inkcell::rpc
