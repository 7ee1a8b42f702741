#include "services/job/core/orchestrator.h"

#include <algorithm>
#include <optional>
#include <string>
#include <thread>

#include "absl/strings/str_cat.h"
#include "common/client_text.h"
#include "common/ids.h"
#include "nlohmann/json.hpp"

namespace inkcell::job {

const char* StageName(Stage s) {
  switch (s) {
    case Stage::kScan:
      return "scan";
    case Stage::kPlan:
      return "plan";
    case Stage::kExecute:
      return "execute";
    case Stage::kInspect:
      return "inspect";
  }
  return "unknown";
}

absl::Status OrchestratorOptions::Validate() const {
  if (max_attempts < 1 || max_attempts > 20) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_attempts: ", max_attempts, " is outside 1–20"));
  }
  if (first_backoff < absl::ZeroDuration() || first_backoff > absl::Seconds(60)) {
    return absl::InvalidArgumentError(
        absl::StrCat("first_backoff: ", absl::FormatDuration(first_backoff), " is outside 0–60 s"));
  }
  if (unavailable_wait < absl::ZeroDuration() || unavailable_wait > absl::Minutes(10)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "unavailable_wait: ", absl::FormatDuration(unavailable_wait), " is outside 0–10 min"));
  }
  if (max_backoff < absl::ZeroDuration() || max_backoff > absl::Seconds(60)) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_backoff: ", absl::FormatDuration(max_backoff), " is outside 0–60 s"));
  }
  return absl::OkStatus();
}

Orchestrator::Orchestrator(JobStore& store, StageRunner& runner, OrchestratorOptions options)
    : Orchestrator(store, runner, options, nullptr) {}

Orchestrator::Orchestrator(JobStore& store, StageRunner& runner, OrchestratorOptions options,
                           ExecutionTurns* turns)
    : store_(store), runner_(runner), options_(options), turns_(turns) {}

namespace {

bool Transient(const absl::Status& s) {
  return s.code() == absl::StatusCode::kUnavailable ||
         s.code() == absl::StatusCode::kDeadlineExceeded ||
         s.code() == absl::StatusCode::kResourceExhausted;
}

// Execution errors that mean "nothing moved": the motion service refused before enabling.
// RESOURCE_EXHAUSTED is only ever a refusal (the feedback's space is reserved before anything
// moves, a full queue refuses the call, a too-large message never reaches the service).
bool RefusedBeforeMotion(const absl::Status& s) {
  return s.code() == absl::StatusCode::kInvalidArgument ||
         s.code() == absl::StatusCode::kResourceExhausted ||
         s.code() == absl::StatusCode::kFailedPrecondition ||
         s.code() == absl::StatusCode::kNotFound || s.code() == absl::StatusCode::kAlreadyExists ||
         s.code() == absl::StatusCode::kPermissionDenied ||
         s.code() == absl::StatusCode::kUnauthenticated;
}

// A stage's error as a job reason: one line, bounded (a peer's message may quote what it was
// sent; it must not flood the store or a client's metadata).
constexpr std::size_t kMaxStageMessage = 1000;

std::string Describe(Stage stage, const absl::Status& s) {
  return absl::StrCat(StageName(stage), " failed: ", absl::StatusCodeToString(s.code()), ": ",
                      ClientText(s.message(), kMaxStageMessage));
}

// The ball's time at the robot (`robot_time_s`) and the share of it that is not inking
// (`overhead_s`), added to the execution's metrics `m` from the plan's (`planned_json`: inking_s,
// or planned_cycle_time_s from a runner that reports no park moves). On a wall-clock bus the
// robot's time is the execution's wall time and the idle before it; on virtual time the
// execution on the bus clock alone, since wall-clock idle is not comparable to virtual seconds.
void AddRobotTimeSplit(const std::string& planned_json, nlohmann::json& m) {
  const nlohmann::json planned = nlohmann::json::parse(planned_json, nullptr, false);
  if (!planned.is_object()) return;
  const auto number = [](const nlohmann::json& j, const char* k) -> std::optional<double> {
    if (!j.contains(k) || !j[k].is_number()) return std::nullopt;
    return j[k].get<double>();
  };
  std::optional<double> inking = number(planned, "inking_s");
  if (!inking.has_value()) inking = number(planned, "planned_cycle_time_s");
  if (!inking.has_value()) return;
  const bool virtual_time = m.value("bus_virtual_time", false);
  const std::optional<double> bus = number(m, "execution_bus_s");
  double robot = 0;
  if (virtual_time && bus.has_value()) {
    robot = *bus;
  } else {
    robot = number(m, "execution_s").value_or(0) + number(m, "robot_idle_s").value_or(0);
  }
  m["robot_time_s"] = robot;
  m["overhead_s"] = robot - *inking;
}

}  // namespace

absl::StatusOr<Job> Orchestrator::Move(const Job& job, JobState to, const std::string& reason,
                                       const StepResult* result) {
  TransitionRequest t;
  t.job_id = job.id;
  t.expected_version = job.version;
  t.from = job.state;
  t.to = to;
  t.reason = reason;
  if (result != nullptr) {
    t.metrics_json = result->metrics_json;
    t.artifacts = result->artifacts;
  }
  absl::StatusOr<Job> moved = store_.Transition(t);
  if (moved.ok()) return moved;
  if (moved.status().code() == absl::StatusCode::kAborted ||
      moved.status().code() == absl::StatusCode::kFailedPrecondition) {
    return store_.GetJob(job.id);  // changed meanwhile (e.g. cancelled): the caller re-reads
  }
  return moved.status();
}

bool Orchestrator::SleepUnlessStopped(absl::Duration d) const {
  const absl::Time until = absl::Now() + d;
  while (!Stopping()) {
    const absl::Duration left = until - absl::Now();
    if (left <= absl::ZeroDuration()) return true;
    std::this_thread::sleep_for(absl::ToChronoNanoseconds(std::min(left, absl::Milliseconds(10))));
  }
  return false;
}

absl::StatusOr<Job> Orchestrator::RunIdempotent(Job job, Stage stage, JobState to) {
  absl::Duration backoff = options_.first_backoff;
  absl::Status last;
  const absl::Time first = absl::Now();
  for (int attempt = 1;; ++attempt) {
    if (Stopping()) return job;  // left where it was: resumed on the next start
    absl::StatusOr<StepResult> r =
        runner_.Run(stage, job, absl::StrCat(job.id, "/", StageName(stage), "/", attempt));
    if (r.ok()) return Move(job, to, absl::StrCat(StageName(stage), " done"), &*r);
    last = r.status();
    // Cut short by stop (the call was cancelled, or failed while stopping): not the job's fault.
    if (Stopping() && (Transient(last) || last.code() == absl::StatusCode::kCancelled)) {
      return job;
    }
    if (!TryAgain(attempt, last, backoff, first)) break;
    if (!SleepUnlessStopped(backoff)) return job;
    backoff = NextBackoff(backoff);
    // The job may have been cancelled while we waited.
    absl::StatusOr<Job> fresh = store_.GetJob(job.id);
    if (!fresh.ok()) return fresh.status();
    if (fresh->version != job.version) return *fresh;
  }
  return Move(job, JobState::kFailed, Describe(stage, last), nullptr);
}

bool Orchestrator::TryAgain(int attempt, const absl::Status& last, absl::Duration backoff,
                            absl::Time first) const {
  if (!Transient(last)) return false;
  // A stage service that is restarting answers UNAVAILABLE: wait for it a bounded time.
  return attempt < options_.max_attempts ||
         (last.code() == absl::StatusCode::kUnavailable &&
          absl::Now() + backoff - first <= options_.unavailable_wait);
}

absl::Duration Orchestrator::NextBackoff(absl::Duration backoff) const {
  return std::max(options_.first_backoff, std::min(backoff * 2, options_.max_backoff));
}

absl::StatusOr<Job> Orchestrator::RunExecute(Job job) {
  if (Stopping()) return job;  // still PLANNED: executed after the next start
  if (turns_ == nullptr) return RunExecuteInTurn(std::move(job), -absl::Seconds(1), nullptr);
  // Waiting for the robot: the balls ahead of this one are inked first.
  const std::string id = job.id;
  absl::Duration idle = absl::InfiniteDuration();
  if (!turns_->Await(id, stop_, &idle)) return job;  // stopping: still PLANNED
  bool called = false;
  absl::StatusOr<Job> done = RunExecuteInTurn(std::move(job), idle, &called);
  turns_->Release(id, called);
  return done;
}

absl::StatusOr<Job> Orchestrator::RunExecuteInTurn(Job job, absl::Duration robot_idle,
                                                   bool* called) {
  // Durable before the robot moves: a crash from here on leaves the job EXECUTING, which the
  // next start turns into IN_DOUBT.
  absl::StatusOr<Job> executing = Move(job, JobState::kExecuting, "execution started", nullptr);
  if (!executing.ok()) return executing.status();
  if (executing->state != JobState::kExecuting) return executing;  // cancelled meanwhile
  const std::string op = absl::StrCat(executing->id, "/execute/", executing->version);
  if (called != nullptr) *called = true;
  const absl::Time started = absl::Now();
  absl::StatusOr<StepResult> r = runner_.Run(Stage::kExecute, *executing, op);
  if (r.ok()) {
    nlohmann::json m = nlohmann::json::parse(r->metrics_json, nullptr, false);
    if (!m.is_object()) m = nlohmann::json::object();
    m["execution_s"] = absl::ToDoubleSeconds(absl::Now() - started);
    if (robot_idle >= absl::ZeroDuration()) m["robot_idle_s"] = absl::ToDoubleSeconds(robot_idle);
    AddRobotTimeSplit(executing->metrics_json, m);
    r->metrics_json = m.dump();
    return Move(*executing, JobState::kExecuted, "execution completed", &*r);
  }
  if (RefusedBeforeMotion(r.status()) || r.status().code() == absl::StatusCode::kAborted) {
    // kAborted: the motion service stopped the run safely (fault, e-stop, stop request).
    return Move(*executing, JobState::kFailed, Describe(Stage::kExecute, r.status()), nullptr);
  }
  return Move(*executing, JobState::kInDoubt,
              absl::StrCat(Describe(Stage::kExecute, r.status()),
                           Stopping() ? " — the job service was stopping and cancelled the call "
                                        "(the motion service quick-stops)"
                                      : "",
                           " — whether the ball was inked is unknown; an operator must decide"),
              nullptr);
}

absl::StatusOr<Job> Orchestrator::RunInspect(Job job) {
  if (job.state == JobState::kInspected) {
    // Resumed between the inspection and the verdict: the verdict is in the stored metrics.
    const nlohmann::json m = nlohmann::json::parse(job.metrics_json, nullptr, false);
    const bool pass = m.is_object() && m.value("pass", false);
    return Move(job, pass ? JobState::kPassed : JobState::kRejected,
                pass ? "coverage and overflow within the recipe"
                     : "coverage or overflow outside the recipe",
                nullptr);
  }
  absl::Duration backoff = options_.first_backoff;
  absl::Status last;
  const absl::Time first = absl::Now();
  for (int attempt = 1;; ++attempt) {
    if (Stopping()) return job;
    absl::StatusOr<StepResult> r =
        runner_.Run(Stage::kInspect, job, absl::StrCat(job.id, "/inspect/", attempt));
    if (r.ok()) {
      nlohmann::json m = nlohmann::json::parse(r->metrics_json, nullptr, false);
      if (!m.is_object()) m = nlohmann::json::object();
      m["pass"] = r->pass;
      r->metrics_json = m.dump();
      absl::StatusOr<Job> inspected = Move(job, JobState::kInspected, "inspected", &*r);
      if (!inspected.ok() || inspected->state != JobState::kInspected) return inspected;
      return Move(*inspected, r->pass ? JobState::kPassed : JobState::kRejected,
                  r->pass ? "coverage and overflow within the recipe"
                          : "coverage or overflow outside the recipe",
                  nullptr);
    }
    last = r.status();
    if (Stopping() && (Transient(last) || last.code() == absl::StatusCode::kCancelled)) {
      return job;
    }
    // The same waiting as the other idempotent stages (a restarting inspection service).
    if (!TryAgain(attempt, last, backoff, first)) break;
    if (!SleepUnlessStopped(backoff)) return job;
    backoff = NextBackoff(backoff);
  }
  return Move(job, JobState::kFailed, Describe(Stage::kInspect, last), nullptr);
}

absl::StatusOr<Job> Orchestrator::Advance(const std::string& job_id,
                                          const std::atomic<bool>* stop) {
  stop_ = stop;
  absl::StatusOr<Job> job = store_.GetJob(job_id);
  while (job.ok() && !IsTerminal(job->state) && job->state != JobState::kInDoubt) {
    if (stop != nullptr && stop->load()) break;
    switch (job->state) {
      case JobState::kRegistered:
        job = RunIdempotent(*std::move(job), Stage::kScan, JobState::kScanned);
        break;
      case JobState::kScanned:
        job = RunIdempotent(*std::move(job), Stage::kPlan, JobState::kPlanned);
        break;
      case JobState::kPlanned:
        job = RunExecute(*std::move(job));
        break;
      case JobState::kExecuted:
        job = RunInspect(*std::move(job));
        break;
      case JobState::kInspected:
        job = RunInspect(*std::move(job));
        break;
      case JobState::kExecuting:
        // Only RecoverOnStart finds jobs here (another process crashed); never re-execute.
        return job;
      default:
        return job;
    }
  }
  return job;
}

}  // namespace inkcell::job
