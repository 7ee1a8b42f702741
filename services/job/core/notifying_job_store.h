// A JobStore that tells waiters when something changed: it forwards every call to the real store
// and, after each successful write (create, transition, recovery), bumps a change counter and
// wakes everyone in WaitForChange. The job service's WatchJob streams wait on it instead of
// polling the database.
//
//   NotifyingJobStore store(std::move(sqlite_store));
//   std::uint64_t seen = store.generation();
//   store.WaitForChange(seen, absl::Seconds(1));   // returns the new generation
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>

#include "absl/time/time.h"
#include "services/job/core/forwarding_job_store.h"

namespace inkcell::job {

class NotifyingJobStore final : public ForwardingJobStore {
 public:
  explicit NotifyingJobStore(std::unique_ptr<JobStore> inner)
      : ForwardingJobStore(std::move(inner)) {}

  /// The change counter (starts at 0).
  std::uint64_t generation() const;
  /// Blocks until generation() != seen, `*cancelled` is true (checked whenever Interrupt()
  /// wakes the waiters), the store is closed (WakeAll), or `timeout` passes; returns
  /// generation(). A waiter whose own flag is false keeps waiting when another one is
  /// interrupted: interrupting one watch never wakes the others for good.
  std::uint64_t WaitForChange(std::uint64_t seen, absl::Duration timeout,
                              const std::atomic<bool>* cancelled = nullptr) const;
  /// Makes every waiter re-check its `cancelled` flag (set that flag first). Changes nothing.
  void Interrupt();
  /// Shutdown: every wait returns now, and every later one at once.
  void WakeAll();
  /// How many WaitForChange calls have returned (a test hook: a watch that spins shows here).
  std::uint64_t waits_returned() const { return waits_returned_.load(); }

  absl::StatusOr<CreateResult> CreateJob(const NewJob& job) override;
  absl::StatusOr<Job> Transition(const TransitionRequest& request) override;
  absl::StatusOr<std::vector<Job>> RecoverOnStart() override;

 private:
  void Bump();

  mutable std::mutex mu_;
  mutable std::condition_variable cv_;
  std::uint64_t generation_ = 0;
  bool closed_ = false;
  mutable std::atomic<std::uint64_t> waits_returned_{0};
};

}  // namespace inkcell::job
