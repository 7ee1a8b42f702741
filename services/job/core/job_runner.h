// Runs jobs in the background: a FIFO of job ids and workers that advance each through the
// cell with the Orchestrator. Several workers pipeline the cell: while one ball is inked, the
// next ones' scans are processed and planned and the previous one is inspected. The robot still
// inks one ball at a time, in the order the jobs were queued (ExecutionTurns): a ball waiting to
// be inked never overtakes the one ahead of it, and a job that ends before its execution (a
// failed plan, a cancel) gives its turn up at once.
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
#include <cstdint>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include "absl/status/status.h"
#include "absl/time/time.h"
#include "services/job/core/orchestrator.h"

namespace inkcell::job {

struct JobRunnerOptions {
  OrchestratorOptions orchestrator;
  /// Jobs advanced at once (1–16). 1: each ball's scan, plan, execution and inspection before
  /// the next ball's scan. 2 is enough to keep the robot busy when scan + plan + inspection of
  /// one ball take less than its inking.
  int workers = 2;
  absl::Status Validate() const;
};

class JobRunner final : private ExecutionTurns {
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
  // ExecutionTurns: the job with the oldest queue ticket still open executes next.
  bool Await(const std::string& job_id, const std::atomic<bool>* stop,
             absl::Duration* robot_idle) override;
  void Release(const std::string& job_id, bool executed) override;
  void QueueLocked(const std::string& job_id);

  JobStore& store_;
  StageRunner& stages_;
  JobRunnerOptions options_;
  mutable std::mutex mu_;
  std::condition_variable cv_, idle_cv_;
  std::deque<std::string> queue_;
  std::unordered_set<std::string> pending_;  // queued or running
  // Execution order: a ticket per queued job until its execute stage has ended or it left.
  std::uint64_t next_ticket_ = 0;
  std::map<std::uint64_t, std::string> open_turns_;
  std::unordered_map<std::string, std::uint64_t> ticket_of_;
  std::condition_variable turn_cv_;
  std::optional<absl::Time> last_execution_end_;  // of this runner's last execution
  int busy_ = 0;
  bool started_ = false;
  std::atomic<bool> stop_{false};
  std::atomic<std::int64_t> finished_{0};
  absl::Status last_error_;
  std::vector<std::thread> threads_;
};

}  // namespace inkcell::job
