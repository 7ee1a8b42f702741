#include "services/job/core/notifying_job_store.h"

namespace inkcell::job {

std::uint64_t NotifyingJobStore::generation() const {
  std::lock_guard<std::mutex> lock(mu_);
  return generation_;
}

std::uint64_t NotifyingJobStore::WaitForChange(std::uint64_t seen, absl::Duration timeout,
                                               const std::atomic<bool>* cancelled) const {
  std::unique_lock<std::mutex> lock(mu_);
  cv_.wait_for(lock, absl::ToChronoNanoseconds(timeout), [&] {
    return generation_ != seen || closed_ || (cancelled != nullptr && cancelled->load());
  });
  ++waits_returned_;
  return generation_;
}

void NotifyingJobStore::Interrupt() {
  // Taking the lock orders the caller's flag store before the waiters' predicate checks.
  std::lock_guard<std::mutex> lock(mu_);
  cv_.notify_all();
}

void NotifyingJobStore::WakeAll() {
  std::lock_guard<std::mutex> lock(mu_);
  closed_ = true;
  cv_.notify_all();
}

void NotifyingJobStore::Bump() {
  std::lock_guard<std::mutex> lock(mu_);
  ++generation_;
  cv_.notify_all();
}

absl::StatusOr<CreateResult> NotifyingJobStore::CreateJob(const NewJob& job) {
  absl::StatusOr<CreateResult> r = inner().CreateJob(job);
  if (r.ok() && r->created) Bump();
  return r;
}

absl::StatusOr<Job> NotifyingJobStore::Transition(const TransitionRequest& request) {
  absl::StatusOr<Job> r = inner().Transition(request);
  if (r.ok()) Bump();
  return r;
}

absl::StatusOr<std::vector<Job>> NotifyingJobStore::RecoverOnStart() {
  absl::StatusOr<std::vector<Job>> r = inner().RecoverOnStart();
  if (r.ok()) Bump();
  return r;
}

}  // namespace inkcell::job
