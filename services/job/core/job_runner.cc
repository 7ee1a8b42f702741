#include "services/job/core/job_runner.h"

#include <chrono>

#include "absl/strings/str_cat.h"

namespace inkcell::job {

absl::Status JobRunnerOptions::Validate() const {
  if (workers < 1 || workers > 16) {
    return absl::InvalidArgumentError(absl::StrCat("workers: ", workers, " is outside 1–16"));
  }
  return orchestrator.Validate();
}

JobRunner::JobRunner(JobStore& store, StageRunner& stages, JobRunnerOptions options)
    : store_(store), stages_(stages), options_(options) {}

JobRunner::~JobRunner() { Stop(); }

absl::Status JobRunner::Start() {
  absl::Status valid = options_.Validate();
  if (!valid.ok()) return valid;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (started_) return absl::FailedPreconditionError("job runner: already started");
  }
  absl::StatusOr<std::vector<Job>> resume = store_.RecoverOnStart();
  if (!resume.ok()) return resume.status();
  std::lock_guard<std::mutex> lock(mu_);
  started_ = true;
  stop_ = false;
  stages_.ResumeCalls();
  for (const Job& j : *resume) QueueLocked(j.id);
  for (int i = 0; i < options_.workers; ++i) threads_.emplace_back([this] { Work(); });
  cv_.notify_all();
  return absl::OkStatus();
}

void JobRunner::Submit(const std::string& job_id) {
  std::lock_guard<std::mutex> lock(mu_);
  QueueLocked(job_id);
  cv_.notify_one();
}

void JobRunner::QueueLocked(const std::string& job_id) {
  if (!pending_.insert(job_id).second) return;
  queue_.push_back(job_id);
  const std::uint64_t ticket = next_ticket_++;
  open_turns_.emplace(ticket, job_id);
  ticket_of_[job_id] = ticket;
}

bool JobRunner::Await(const std::string& job_id, const std::atomic<bool>* stop,
                      absl::Duration* robot_idle) {
  std::unique_lock<std::mutex> lock(mu_);
  // Woken by every Release and by Stop; the poll bounds a stop flag set by someone else.
  while (true) {
    if ((stop != nullptr && stop->load()) || stop_.load()) return false;
    auto it = ticket_of_.find(job_id);
    if (it == ticket_of_.end() || open_turns_.begin()->first == it->second) break;
    turn_cv_.wait_for(lock, std::chrono::milliseconds(100));
  }
  *robot_idle = last_execution_end_ ? absl::Now() - *last_execution_end_ : -absl::Seconds(1);
  return true;
}

void JobRunner::Release(const std::string& job_id, bool executed) {
  std::lock_guard<std::mutex> lock(mu_);
  if (executed) last_execution_end_ = absl::Now();
  auto it = ticket_of_.find(job_id);
  if (it == ticket_of_.end()) return;
  open_turns_.erase(it->second);
  ticket_of_.erase(it);
  turn_cv_.notify_all();
}

void JobRunner::Stop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (!started_) return;
    stop_ = true;
    cv_.notify_all();
    turn_cv_.notify_all();
  }
  // A stage call in flight (a hung peer, a camera that never delivers) must not hold the stop
  // up until its deadline: cancel it. The orchestrator sees stop and leaves the job resumable.
  stages_.CancelCalls();
  for (std::thread& t : threads_) t.join();
  std::lock_guard<std::mutex> lock(mu_);
  threads_.clear();
  started_ = false;
  idle_cv_.notify_all();
}

void JobRunner::WaitIdle() {
  std::unique_lock<std::mutex> lock(mu_);
  idle_cv_.wait(lock, [&] { return (queue_.empty() && busy_ == 0) || !started_; });
}

absl::Status JobRunner::last_error() const {
  std::lock_guard<std::mutex> lock(mu_);
  return last_error_;
}

void JobRunner::Work() {
  Orchestrator orch(store_, stages_, options_.orchestrator, this);
  while (true) {
    std::string id;
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [&] { return stop_.load() || !queue_.empty(); });
      if (stop_) return;
      id = queue_.front();
      queue_.pop_front();
      ++busy_;
    }
    absl::StatusOr<Job> j = orch.Advance(id, &stop_);
    // Ended, in doubt or left by stop: either way it does not hold the robot's turn any more
    // (a stopped job gets a new ticket when it is queued again).
    Release(id, /*executed=*/false);
    {
      std::lock_guard<std::mutex> lock(mu_);
      --busy_;
      pending_.erase(id);
      if (!j.ok() && last_error_.ok()) last_error_ = j.status();
      if (j.ok() && (IsTerminal(j->state) || j->state == JobState::kInDoubt)) ++finished_;
      if (queue_.empty() && busy_ == 0) idle_cv_.notify_all();
    }
  }
}

}  // namespace inkcell::job
