#include "common/rpc/worker_pool.h"

#include <exception>
#include <optional>

#include "absl/strings/str_cat.h"
#include "common/client_text.h"
#include "common/rpc/log.h"

namespace inkcell::rpc {

using SteadyClock = std::chrono::steady_clock;

struct WorkerPool::State {
  struct Task {
    std::function<void()> fn;
    std::function<void(const absl::Status&)> on_exception;
  };

  std::function<SteadyClock::time_point()> clock;
  mutable std::mutex mu;
  std::condition_variable cv;       // work arrived, or stopping
  std::condition_variable exit_cv;  // a worker left
  std::deque<Task> queue;
  std::size_t running = 0;
  std::size_t exited = 0;
  std::size_t exceptions = 0;
  bool stopping = false;
  // When each worker's current task started; nullopt while it is idle.
  std::vector<std::optional<SteadyClock::time_point>> started;

  SteadyClock::time_point Now() const { return clock ? clock() : SteadyClock::now(); }

  // Runs one task; nothing it throws leaves this function.
  void RunTask(Task& task) {
    std::string what;
    try {
      task.fn();
      return;
    } catch (const std::exception& e) {
      what = e.what();
    } catch (...) {
      what = "an exception that is not a std::exception";
    }
    {
      std::lock_guard<std::mutex> lock(mu);
      ++exceptions;
    }
    Log(LogLevel::kError, "worker task threw; its call ends with INTERNAL",
        {.code = "INTERNAL", .detail = ClientText(what)});
    if (!task.on_exception) return;
    try {
      task.on_exception(absl::InternalError(
          "internal error: the server failed while handling this call (details in its log)"));
    } catch (...) {
      Log(LogLevel::kError, "worker task's exception handler threw too");
    }
  }

  void Worker(std::size_t index) {
    for (;;) {
      Task task;
      {
        std::unique_lock<std::mutex> lock(mu);
        cv.wait(lock, [this] { return stopping || !queue.empty(); });
        if (queue.empty()) break;  // stopping and drained
        task = std::move(queue.front());
        queue.pop_front();
        ++running;
        started[index] = Now();
      }
      RunTask(task);
      task = Task();  // the captures go now, outside the lock
      std::lock_guard<std::mutex> lock(mu);
      --running;
      started[index].reset();
    }
    std::lock_guard<std::mutex> lock(mu);
    ++exited;
    exit_cv.notify_all();
  }
};

absl::Status WorkerPoolOptions::Validate() const {
  if (threads < 1 || threads > 256) {
    return absl::InvalidArgumentError(absl::StrCat("threads: ", threads, "; must be 1..256"));
  }
  if (queue_capacity < 0 || queue_capacity > 100000) {
    return absl::InvalidArgumentError(
        absl::StrCat("queue_capacity: ", queue_capacity, "; must be 0..100000"));
  }
  if (!(stuck_after_s >= 0.01 && stuck_after_s <= 86400)) {
    return absl::InvalidArgumentError(
        absl::StrCat("stuck_after_s: ", stuck_after_s, "; must be 0.01..86400"));
  }
  if (!(shutdown_wait_s >= 0 && shutdown_wait_s <= 600)) {
    return absl::InvalidArgumentError(
        absl::StrCat("shutdown_wait_s: ", shutdown_wait_s, "; must be 0..600"));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<WorkerPool>> WorkerPool::Create(const WorkerPoolOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  return std::unique_ptr<WorkerPool>(new WorkerPool(options));
}

WorkerPool::WorkerPool(const WorkerPoolOptions& options)
    : options_(options), state_(std::make_shared<State>()) {
  state_->clock = options.clock;
  state_->started.resize(static_cast<std::size_t>(options.threads));
  for (int i = 0; i < options.threads; ++i) {
    // Detached from the start: a worker holds the state it needs, so a stuck one can be left
    // behind at shutdown; Shutdown waits for them through `exited`.
    std::thread([state = state_, i] { state->Worker(static_cast<std::size_t>(i)); }).detach();
  }
}

WorkerPool::~WorkerPool() { Shutdown(); }

absl::Status WorkerPool::Submit(std::function<void()> task,
                                std::function<void(const absl::Status&)> on_exception) {
  State& st = *state_;
  {
    std::lock_guard<std::mutex> lock(st.mu);
    if (st.stopping) return absl::UnavailableError("worker pool: shutting down");
    const std::size_t threads = static_cast<std::size_t>(options_.threads);
    const std::size_t idle = threads - st.running;
    // Tasks already queued will take the idle workers first.
    const std::size_t slots = idle + static_cast<std::size_t>(options_.queue_capacity);
    if (slots <= st.queue.size()) {
      return absl::ResourceExhaustedError(
          absl::StrCat("server busy: ", st.running, " task(s) running and ", st.queue.size(),
                       " queued (capacity ", options_.threads, " threads + ",
                       options_.queue_capacity, " queued); retry later"));
    }
    st.queue.push_back({std::move(task), std::move(on_exception)});
  }
  st.cv.notify_one();
  return absl::OkStatus();
}

std::size_t WorkerPool::Shutdown() { return Shutdown(options_.shutdown_wait_s); }

std::size_t WorkerPool::Shutdown(double wait_s) {
  State& st = *state_;
  std::unique_lock<std::mutex> lock(st.mu);
  if (st.stopping) return 0;
  st.stopping = true;
  st.cv.notify_all();
  const std::size_t threads = static_cast<std::size_t>(options_.threads);
  const auto wait = std::chrono::duration_cast<SteadyClock::duration>(
      std::chrono::duration<double>(std::max(0.0, wait_s)));
  st.exit_cv.wait_for(lock, wait, [&] { return st.exited == threads; });
  const std::size_t abandoned = threads - st.exited;
  if (abandoned > 0) {
    // Nobody will run them; their captures go now, outside the lock.
    std::deque<State::Task> dropped_tasks;
    dropped_tasks.swap(st.queue);
    const std::size_t dropped = dropped_tasks.size();
    lock.unlock();
    Log(LogLevel::kError, "worker pool: abandoning stuck workers at shutdown",
        {.detail = absl::StrCat(abandoned, " worker(s) still busy after ", wait_s, " s; ", dropped,
                                " queued task(s) dropped")});
  }
  return abandoned;
}

std::size_t WorkerPool::queued() const {
  std::lock_guard<std::mutex> lock(state_->mu);
  return state_->queue.size();
}

std::size_t WorkerPool::running() const {
  std::lock_guard<std::mutex> lock(state_->mu);
  return state_->running;
}

std::size_t WorkerPool::exceptions() const {
  std::lock_guard<std::mutex> lock(state_->mu);
  return state_->exceptions;
}

bool WorkerPool::stuck() const {
  const State& st = *state_;
  const SteadyClock::time_point now = st.Now();
  const auto bound = std::chrono::duration_cast<SteadyClock::duration>(
      std::chrono::duration<double>(options_.stuck_after_s));
  std::lock_guard<std::mutex> lock(st.mu);
  for (const auto& started : st.started) {
    if (!started.has_value() || now - *started <= bound) return false;  // a worker can move on
  }
  return true;
}

}  // namespace inkcell::rpc
