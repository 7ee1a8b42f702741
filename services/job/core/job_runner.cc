#include "services/job/core/job_runner.h"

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
  for (const Job& j : *resume) {
    if (pending_.insert(j.id).second) queue_.push_back(j.id);
  }
  for (int i = 0; i < options_.workers; ++i) threads_.emplace_back([this] { Work(); });
  cv_.notify_all();
  return absl::OkStatus();
}

void JobRunner::Submit(const std::string& job_id) {
  std::lock_guard<std::mutex> lock(mu_);
  if (!pending_.insert(job_id).second) return;
  queue_.push_back(job_id);
  cv_.notify_one();
}

void JobRunner::Stop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (!started_) return;
    stop_ = true;
    cv_.notify_all();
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
  Orchestrator orch(store_, stages_, options_.orchestrator);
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
