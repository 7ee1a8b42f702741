#include "common/rpc/worker_pool.h"

#include "absl/strings/str_cat.h"

namespace inkcell::rpc {

absl::Status WorkerPoolOptions::Validate() const {
  if (threads < 1 || threads > 256) {
    return absl::InvalidArgumentError(absl::StrCat("threads: ", threads, "; must be 1..256"));
  }
  if (queue_capacity < 0 || queue_capacity > 100000) {
    return absl::InvalidArgumentError(
        absl::StrCat("queue_capacity: ", queue_capacity, "; must be 0..100000"));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<WorkerPool>> WorkerPool::Create(const WorkerPoolOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  return std::unique_ptr<WorkerPool>(new WorkerPool(options));
}

WorkerPool::WorkerPool(const WorkerPoolOptions& options) : options_(options) {
  threads_.reserve(static_cast<std::size_t>(options.threads));
  for (int i = 0; i < options.threads; ++i) threads_.emplace_back([this] { Run(); });
}

WorkerPool::~WorkerPool() { Shutdown(); }

absl::Status WorkerPool::Submit(std::function<void()> task) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stopping_) return absl::UnavailableError("worker pool: shutting down");
    const std::size_t idle = threads_.size() - running_;
    // Tasks already queued will take the idle workers first.
    const std::size_t free_slots =
        idle + static_cast<std::size_t>(options_.queue_capacity) > queue_.size()
            ? idle + static_cast<std::size_t>(options_.queue_capacity) - queue_.size()
            : 0;
    if (free_slots == 0) {
      return absl::ResourceExhaustedError(absl::StrCat(
          "server busy: ", running_, " task(s) running and ", queue_.size(), " queued (capacity ",
          options_.threads, " threads + ", options_.queue_capacity, " queued); retry later"));
    }
    queue_.push_back(std::move(task));
  }
  cv_.notify_one();
  return absl::OkStatus();
}

void WorkerPool::Shutdown() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stopping_ && threads_.empty()) return;
    stopping_ = true;
  }
  cv_.notify_all();
  std::vector<std::thread> threads;
  {
    std::lock_guard<std::mutex> lock(mu_);
    threads.swap(threads_);
  }
  for (std::thread& t : threads) t.join();
}

std::size_t WorkerPool::queued() const {
  std::lock_guard<std::mutex> lock(mu_);
  return queue_.size();
}

std::size_t WorkerPool::running() const {
  std::lock_guard<std::mutex> lock(mu_);
  return running_;
}

void WorkerPool::Run() {
  for (;;) {
    std::function<void()> task;
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stopping and drained
      task = std::move(queue_.front());
      queue_.pop_front();
      ++running_;
    }
    task();
    std::lock_guard<std::mutex> lock(mu_);
    --running_;
  }
}

}  // namespace inkcell::rpc
