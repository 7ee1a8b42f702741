// Runs jobs in the background: a FIFO of job ids and a worker that advances each through the
// cell with the Orchestrator. One worker per cell by default: one robot inks one ball at a time.
// On Start() the jobs a previous run left unfinished are recovered from the store (EXECUTING
// ones become IN_DOUBT and are not resumed) and queued again.
//
//   JobRunner runner(store, stages, {});
//   INKCELL_RETURN_IF_ERROR(runner.Start());
//   runner.Submit(job.id);          // after CreateJob
//   runner.Stop();                  // cancels the stage calls in flight, then returns
#pragma once

#include <atomic>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <string>
#include <thread>
#include <unordered_set>
#include <vector>

#include "absl/status/status.h"
#include "services/job/core/orchestrator.h"

namespace inkcell::job {

struct JobRunnerOptions {
  OrchestratorOptions orchestrator;
  int workers = 1;  ///< 1–16
  absl::Status Validate() const;
};

class JobRunner {
 public:
  /// `store` and `stages` must outlive the runner.
  JobRunner(JobStore& store, StageRunner& stages, JobRunnerOptions options);
  ~JobRunner();  ///< Stop()s

  /// Recovers unfinished jobs from the store, queues them and starts the workers.
  /// FAILED_PRECONDITION when already started; the store's errors otherwise.
  absl::Status Start();
  /// Queues a job (a job already queued or running is not queued twice).
  void Submit(const std::string& job_id);
  /// Stops promptly whatever is in flight: stage calls are cancelled (StageRunner::CancelCalls),
  /// retry waits end, and each worker records the job it had (an idempotent stage cut short
  /// leaves it where it was, an execution cut short makes it IN_DOUBT) and exits. Queued jobs
  /// stay in the store for the next start. Bounded by one store write per worker.
  void Stop();
  /// Blocks until the queue is empty and no worker is busy (tests, the demo).
  void WaitIdle();
  /// Jobs advanced to a resting state so far (terminal or IN_DOUBT).
  std::int64_t finished() const { return finished_.load(); }
  /// The first store error a worker met (the job is left where it was), OK otherwise.
  absl::Status last_error() const;

 private:
  void Work();

  JobStore& store_;
  StageRunner& stages_;
  JobRunnerOptions options_;
  mutable std::mutex mu_;
  std::condition_variable cv_, idle_cv_;
  std::deque<std::string> queue_;
  std::unordered_set<std::string> pending_;  // queued or running
  int busy_ = 0;
  bool started_ = false;
  std::atomic<bool> stop_{false};
  std::atomic<std::int64_t> finished_{0};
  absl::Status last_error_;
  std::vector<std::thread> threads_;
};

}  // namespace inkcell::job
