// A bounded worker pool: N threads and a queue of at most Q waiting tasks. gRPC callback
// handlers hand heavy work (scan stage, planning, OpenCV) to it so they never block the reactor
// threads; when the pool is full, Submit says RESOURCE_EXHAUSTED at once instead of queueing
// without bound, and the handler finishes the call with that code.
//
//   absl::StatusOr<std::unique_ptr<inkcell::rpc::WorkerPool>> pool =
//       inkcell::rpc::WorkerPool::Create({.threads = 2, .queue_capacity = 8});
//   auto fail = [reactor](const absl::Status& s) { reactor->Finish(inkcell::rpc::ToGrpcStatus(s));
//   }; absl::Status s = (*pool)->Submit([reactor] { ...; reactor->Finish(grpc::Status::OK); },
//   fail); if (!s.ok()) fail(s);                                             // RESOURCE_EXHAUSTED
//
// A unary handler goes through rpc::OffloadUnary (offload_unary.h), which adds the deadline and
// cancel checks and the call's log line; Submit is for what that does not cover.
//
// One bad task never takes the process down:
// - A task that throws is caught (whatever it throws), logged with the exception's text, and its
//   `on_exception` gets INTERNAL, so the handler can finish its call; the worker lives on.
//   A task must finish its call as its last step, so that a throw means "not finished yet".
// - A task that never returns (blocked on a FIFO, a hung device) is visible: the pool is *stuck*
//   when every worker runs a task that started more than `stuck_after_s` ago — then no worker can
//   take the next task, the queue cannot drain, and rpc::Server reports NOT_SERVING until a
//   worker is free again.
// - Shutdown waits a bounded time for the workers, then abandons (detaches) the ones still stuck
//   instead of joining them forever; the pool's own state outlives it for them.
#pragma once

#include <chrono>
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
  /// A task running longer than this counts as stuck (s). The default leaves room for the
  /// slowest legitimate stage call (a 20 M-point scan) on a loaded 2-core machine.
  double stuck_after_s = 60.0;
  /// How long Shutdown() (and the destructor) wait for running and queued tasks before the
  /// workers still busy are abandoned (s).
  double shutdown_wait_s = 5.0;
  /// The clock the stuck test reads; empty = std::chrono::steady_clock::now (tests inject one).
  std::function<std::chrono::steady_clock::time_point()> clock = {};

  /// INVALID_ARGUMENT unless 1 ≤ threads ≤ 256, 0 ≤ queue_capacity ≤ 100000,
  /// 0.01 ≤ stuck_after_s ≤ 86400 and 0 ≤ shutdown_wait_s ≤ 600.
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
  /// wait already; UNAVAILABLE after Shutdown. When `task` throws, the exception is logged and
  /// `on_exception` (if any) is called on the worker with INTERNAL (the message does not quote
  /// the exception: it may carry paths or client input; the log has it).
  absl::Status Submit(std::function<void()> task,
                      std::function<void(const absl::Status&)> on_exception = nullptr);

  /// Stops accepting tasks, lets the queued ones run, and waits for the workers up to
  /// options.shutdown_wait_s (or `wait_s`); workers still busy after that are detached and
  /// left to finish on their own. Returns how many were abandoned. Idempotent (a second call
  /// returns 0 at once).
  std::size_t Shutdown();
  std::size_t Shutdown(double wait_s);

  /// Tasks waiting (not yet started) and tasks running, at this instant.
  std::size_t queued() const;
  std::size_t running() const;
  /// True while every worker runs a task older than options.stuck_after_s (see above).
  bool stuck() const;
  /// Tasks that threw, since the start.
  std::size_t exceptions() const;
  const WorkerPoolOptions& options() const { return options_; }

 private:
  struct State;
  explicit WorkerPool(const WorkerPoolOptions& options);

  const WorkerPoolOptions options_;
  std::shared_ptr<State> state_;  // shared with the worker threads, which may outlive the pool
};

}  // namespace inkcell::rpc
