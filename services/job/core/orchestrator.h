// Drives one job through the cell's stages (DESIGN.md §1, §8): REGISTERED → scan → SCANNED →
// plan → PLANNED → execute → EXECUTED → inspect → INSPECTED → PASSED | REJECTED, persisting every
// step in the JobStore before the next begins. The EXECUTED step's metrics add the execution's
// wall time (`execution_s`, s) and, with ExecutionTurns, how long the robot stood idle before it
// (`robot_idle_s`, s; absent for the first execution of a run), and from them and the plan's
// `inking_s` (the trajectory without its park moves; `planned_cycle_time_s` when the runner
// reports none) the robot's time for the ball (`robot_time_s`: execution_s + robot_idle_s, or
// `execution_bus_s` alone when the execution reports `bus_virtual_time`) and its `overhead_s`
// (robot_time_s − inking_s: park moves, bring-up, move to the start, settle, idle).
//
// Rules that keep a ball from being inked twice:
// - Scan, plan, trajectory and inspection are idempotent: a transient failure (UNAVAILABLE,
//   DEADLINE_EXCEEDED) is retried with backoff, up to `max_attempts`. UNAVAILABLE (a stage
//   service restarting, no connection) is retried beyond that until `unavailable_wait` after the
//   stage's first attempt, so a stage that comes back within seconds does not fail the ball.
// - Execution is never retried. The job goes EXECUTING (committed) before the motion service is
//   called. A clear refusal before motion (INVALID_ARGUMENT, FAILED_PRECONDITION, ALREADY_EXISTS,
//   RESOURCE_EXHAUSTED: no room for the feedback, or no worker free) makes it FAILED; a stop during
//   motion makes it FAILED with the reason; anything ambiguous (the call broke off, a deadline
//   passed) makes it IN_DOUBT for an operator.
// - A job changed by someone else meanwhile (cancel) is re-read; the orchestrator never
//   overwrites a newer version.
// - Stop (shutdown) is honoured inside a stage too: the retry loop checks it before every
//   attempt and its backoff wait ends when it is set, and the StageRunner's calls in flight are
//   cancelled (StageRunner::CancelCalls). An idempotent stage cut short by stop leaves the job
//   where it was (resumed on the next start); an execution cut short is IN_DOUBT.
//
// The stages themselves are behind StageRunner, implemented over gRPC by the job service and by
// in-process fakes in tests.
//
//   Orchestrator orch(store, runner, {});
//   absl::StatusOr<Job> final_state = orch.Advance(job_id);
#pragma once

#include <atomic>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "services/job/core/job_store.h"

namespace inkcell::job {

enum class Stage { kScan, kPlan, kExecute, kInspect };
const char* StageName(Stage s);

/// What a stage produced: metrics merged into the job (JSON object) and artifacts to keep.
struct StepResult {
  std::string metrics_json = "{}";
  std::vector<Artifact> artifacts;
  /// Inspect only: the verdict against the recipe.
  bool pass = false;
};

/// Runs one stage for a job. Implementations read what they need (the scan path, earlier
/// artifacts) from the job and the store. Status codes carry meaning (see Orchestrator).
class StageRunner {
 public:
  virtual ~StageRunner() = default;
  /// `operation_id` is unique per attempt of the stage on this job ("<job id>/execute/1"); the
  /// motion service refuses an operation id it has already run.
  virtual absl::StatusOr<StepResult> Run(Stage stage, const Job& job,
                                         const std::string& operation_id) = 0;
  /// Shutdown: the calls in flight end promptly (CANCELLED, or what they had by then) and Run
  /// returns CANCELLED at once until ResumeCalls(). Thread-safe.
  virtual void CancelCalls() {}
  virtual void ResumeCalls() {}
};

/// The robot's turn: a cell has one robot, so executions happen one at a time and in the order
/// the balls arrived, while the other stages of other jobs go on. The orchestrator asks for the
/// turn just before a job goes EXECUTING and gives it back when the execute stage has ended,
/// whatever its outcome. JobRunner implements it; without one, the caller guarantees exclusivity.
class ExecutionTurns {
 public:
  virtual ~ExecutionTurns() = default;
  /// Blocks until the job may execute; false when `stop` became true first. `robot_idle` is
  /// set to how long the robot has been idle since the previous execution ended (negative when
  /// this is the first).
  virtual bool Await(const std::string& job_id, const std::atomic<bool>* stop,
                     absl::Duration* robot_idle) = 0;
  /// The job's execute stage has ended (`executed`: the motion service was called), or the job
  /// will never execute.
  virtual void Release(const std::string& job_id, bool executed) = 0;
};

struct OrchestratorOptions {
  int max_attempts = 3;                                    ///< per idempotent stage
  absl::Duration first_backoff = absl::Milliseconds(200);  ///< doubled per retry
  /// An idempotent stage answering UNAVAILABLE is attempted again, after max_attempts too, as
  /// long as the next attempt starts within this time of its first. Zero: max_attempts only.
  /// Never the execution, which is never retried.
  absl::Duration unavailable_wait = absl::Seconds(10);
  /// The backoff stops doubling here (or stays at first_backoff when that is longer).
  absl::Duration max_backoff = absl::Seconds(2);
  /// INVALID_ARGUMENT naming the field: max_attempts outside 1–20, first_backoff outside 0–60 s,
  /// unavailable_wait outside 0–10 min, max_backoff outside 0–60 s.
  absl::Status Validate() const;
};

class Orchestrator {
 public:
  /// `store` and `runner` must outlive the orchestrator.
  Orchestrator(JobStore& store, StageRunner& runner, OrchestratorOptions options);
  /// `turns` (may be null, must outlive the orchestrator) orders the executions of several
  /// orchestrators that share one robot.
  Orchestrator(JobStore& store, StageRunner& runner, OrchestratorOptions options,
               ExecutionTurns* turns);

  /// Advances the job until it is terminal, IN_DOUBT, or `stop` becomes true (between stages,
  /// between attempts, during a backoff wait; a stage call in flight is the StageRunner's to
  /// cut short). Returns the job as it was left. Errors only for store trouble (the job's own
  /// failures are recorded in the job as FAILED with the reason).
  absl::StatusOr<Job> Advance(const std::string& job_id, const std::atomic<bool>* stop = nullptr);

 private:
  absl::StatusOr<Job> RunIdempotent(Job job, Stage stage, JobState to);
  bool Stopping() const { return stop_ != nullptr && stop_->load(); }
  /// Sleeps `d` unless stop is set meanwhile; false when stopped.
  bool SleepUnlessStopped(absl::Duration d) const;
  // Whether a stage call that failed with `last` on `attempt` (the first one at `first`) is made
  // again after `backoff`: transient failures up to max_attempts, UNAVAILABLE up to
  // unavailable_wait.
  bool TryAgain(int attempt, const absl::Status& last, absl::Duration backoff,
                absl::Time first) const;
  absl::Duration NextBackoff(absl::Duration backoff) const;
  absl::StatusOr<Job> RunExecute(Job job);
  /// The execution itself; `robot_idle` < 0: unknown. `*called` (may be null) becomes true once
  /// the motion service is called.
  absl::StatusOr<Job> RunExecuteInTurn(Job job, absl::Duration robot_idle, bool* called);
  absl::StatusOr<Job> RunInspect(Job job);
  /// A CAS transition; on ABORTED (someone else changed the job) returns the fresh job instead.
  absl::StatusOr<Job> Move(const Job& job, JobState to, const std::string& reason,
                           const StepResult* result);

  JobStore& store_;
  StageRunner& runner_;
  OrchestratorOptions options_;
  ExecutionTurns* turns_ = nullptr;
  const std::atomic<bool>* stop_ = nullptr;  // of the current Advance
};

}  // namespace inkcell::job
