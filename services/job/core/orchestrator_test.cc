#include "services/job/core/orchestrator.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <thread>

#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "services/job/core/job_runner.h"
#include "services/job/core/notifying_job_store.h"

namespace inkcell::job {
namespace {

namespace fs = std::filesystem;

// A stage runner that answers from a script per stage and records every call.
class ScriptedRunner : public StageRunner {
 public:
  std::map<Stage, std::deque<absl::StatusOr<StepResult>>> script;
  std::vector<std::pair<Stage, std::string>> calls;
  std::function<void(Stage, const Job&)> during;  // runs inside Run (e.g. an operator cancels)
  mutable std::mutex mu;

  absl::StatusOr<StepResult> Run(Stage stage, const Job& job, const std::string& op) override {
    std::lock_guard<std::mutex> lock(mu);  // JobRunner's workers call it at once
    calls.emplace_back(stage, op);
    if (during) during(stage, job);
    auto& q = script[stage];
    if (q.empty()) {
      StepResult ok;
      ok.metrics_json = absl::StrCat(R"({")", StageName(stage), R"(_ok":true})");
      ok.pass = true;
      return ok;
    }
    absl::StatusOr<StepResult> r = q.front();
    q.pop_front();
    return r;
  }
  int Count(Stage s) const {
    std::lock_guard<std::mutex> lock(mu);
    int n = 0;
    for (const auto& c : calls) n += c.first == s;
    return n;
  }
};

class OrchestratorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("inkcell_orch_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    store_ = *OpenSqliteJobStore((dir_ / "cell.db").string(), {});
    NewJob nj;
    nj.request_id = "r1";
    nj.ball_id = "B-1";
    job_id_ = store_->CreateJob(nj)->job.id;
  }
  void TearDown() override {
    store_.reset();
    fs::remove_all(dir_);
  }
  static OrchestratorOptions Fast() {
    OrchestratorOptions o;
    o.first_backoff = absl::Milliseconds(1);
    return o;
  }
  Job Advance(const OrchestratorOptions& o = Fast()) {
    Orchestrator orch(*store_, runner_, o);
    auto j = orch.Advance(job_id_);
    EXPECT_TRUE(j.ok()) << j.status();
    return j.ok() ? *j : Job{};
  }
  std::vector<JobState> States() {
    std::vector<JobState> out;
    absl::StatusOr<std::vector<JobEvent>> events = store_->Events(job_id_, 0);
    EXPECT_TRUE(events.ok()) << events.status();
    if (events.ok()) {
      for (const JobEvent& e : *events) out.push_back(e.to);
    }
    return out;
  }

  fs::path dir_;
  std::unique_ptr<JobStore> store_;
  std::string job_id_;
  ScriptedRunner runner_;
};

// The robot's time for the ball is split into inking (the plan's, without the park moves) and
// overhead: on the simulator's virtual time the execution on the bus clock alone; on a
// wall-clock bus the execution's wall time (measured here, so only the sum is checked).
TEST_F(OrchestratorTest, RobotTimeIsInkingPlusOverhead) {
  for (const bool virtual_time : {true, false}) {
    SCOPED_TRACE(virtual_time ? "virtual time" : "wall clock");
    NewJob nj;
    nj.request_id = virtual_time ? "r-virtual" : "r-wall";
    nj.ball_id = "B-2";
    job_id_ = store_->CreateJob(nj)->job.id;
    StepResult plan;
    plan.metrics_json =
        R"({"planned_cycle_time_s":25.5,"park_in_s":0.75,"park_out_s":0.5,"inking_s":24.25})";
    runner_.script[Stage::kPlan].push_back(plan);
    StepResult exec;
    exec.metrics_json =
        nlohmann::json{{"execution_bus_s", 27.0}, {"bus_virtual_time", virtual_time}}.dump();
    runner_.script[Stage::kExecute].push_back(exec);
    const Job j = Advance();
    EXPECT_EQ(j.state, JobState::kPassed);
    const nlohmann::json m = nlohmann::json::parse(j.metrics_json);
    ASSERT_TRUE(m.contains("robot_time_s") && m.contains("overhead_s")) << j.metrics_json;
    if (virtual_time) {
      EXPECT_DOUBLE_EQ(m["robot_time_s"].get<double>(), 27.0);
      EXPECT_DOUBLE_EQ(m["overhead_s"].get<double>(), 27.0 - 24.25);
    } else {
      EXPECT_DOUBLE_EQ(m["robot_time_s"].get<double>(), m["execution_s"].get<double>());
      EXPECT_NEAR(m["overhead_s"].get<double>() + 24.25, m["robot_time_s"].get<double>(), 1e-9);
    }
  }
}

TEST_F(OrchestratorTest, HappyPathEndsPassedWithEveryStepRecorded) {
  StepResult insp;
  insp.metrics_json = R"({"coverage":0.991})";
  insp.pass = true;
  insp.artifacts.push_back({"inspection", R"({"coverage":0.991})"});
  runner_.script[Stage::kInspect].push_back(insp);
  Job j = Advance();
  EXPECT_EQ(j.state, JobState::kPassed);
  EXPECT_EQ(States(),
            (std::vector<JobState>{JobState::kRegistered, JobState::kScanned, JobState::kPlanned,
                                   JobState::kExecuting, JobState::kExecuted, JobState::kInspected,
                                   JobState::kPassed}));
  EXPECT_NE(j.metrics_json.find("\"coverage\":0.991"), std::string::npos) << j.metrics_json;
  EXPECT_NE(j.metrics_json.find("\"scan_ok\":true"), std::string::npos) << j.metrics_json;
  EXPECT_NE(j.metrics_json.find("\"pass\":true"), std::string::npos) << j.metrics_json;
  EXPECT_TRUE(store_->GetArtifact(job_id_, "inspection").ok());
  ASSERT_EQ(runner_.calls.size(), 4u);
  // The execution's operation id names the job and its EXECUTING version.
  EXPECT_EQ(runner_.calls[2].second, absl::StrCat(job_id_, "/execute/4"));
}

TEST_F(OrchestratorTest, TransientScanFailuresAreRetried) {
  runner_.script[Stage::kScan] = {absl::UnavailableError("scan service restarting"),
                                  absl::DeadlineExceededError("slow")};
  EXPECT_EQ(Advance().state, JobState::kPassed);
  EXPECT_EQ(runner_.Count(Stage::kScan), 3);
}

TEST_F(OrchestratorTest, PersistentScanFailureFailsTheJobWithTheReason) {
  runner_.script[Stage::kScan] = {absl::UnavailableError("a"), absl::UnavailableError("b"),
                                  absl::UnavailableError("scan service down")};
  OrchestratorOptions o = Fast();
  o.unavailable_wait = absl::ZeroDuration();  // max_attempts only
  Job j = Advance(o);
  EXPECT_EQ(j.state, JobState::kFailed);
  EXPECT_NE(j.reason.find("scan service down"), std::string::npos) << j.reason;
  EXPECT_EQ(runner_.Count(Stage::kScan), 3);
  EXPECT_EQ(runner_.Count(Stage::kPlan), 0);
}

// A stage service restarted (killed, started again on its address within a second or two)
// answers UNAVAILABLE meanwhile: the ball waits for it instead of failing after max_attempts.
TEST_F(OrchestratorTest, AStageThatIsRestartingIsWaitedForPastMaxAttempts) {
  for (int i = 0; i < 6; ++i) {
    runner_.script[Stage::kPlan].push_back(absl::UnavailableError("connection refused"));
  }
  Job j = Advance();  // waits up to 10 s; these six take 1+2+...+32 ms
  EXPECT_EQ(j.state, JobState::kPassed) << j.reason;
  EXPECT_EQ(runner_.Count(Stage::kPlan), 7);
  EXPECT_EQ(runner_.calls[7].second, absl::StrCat(job_id_, "/plan/7"));
}

// The inspection stage waits like the others: a soak ball FAILED "inspect failed: UNAVAILABLE
// ... Connection refused" 1.6 s after its execution, at a kill of the inspection service, when
// inspection had max_attempts only.
TEST_F(OrchestratorTest, AnInspectionServiceThatIsRestartingIsWaitedForPastMaxAttempts) {
  for (int i = 0; i < 6; ++i) {
    runner_.script[Stage::kInspect].push_back(absl::UnavailableError("connection refused"));
  }
  Job j = Advance();
  EXPECT_EQ(j.state, JobState::kPassed) << j.reason;
  EXPECT_EQ(runner_.Count(Stage::kInspect), 7);
  EXPECT_EQ(runner_.Count(Stage::kExecute), 1);  // the ball is not inked again
}

TEST_F(OrchestratorTest, AStageThatStaysUnavailableFailsTheJobAfterTheWait) {
  for (int i = 0; i < 10000; ++i) {
    runner_.script[Stage::kInspect].push_back(absl::UnavailableError("inspection service down"));
  }
  OrchestratorOptions o = Fast();
  o.unavailable_wait = absl::Milliseconds(30);
  o.max_backoff = absl::Milliseconds(4);
  Job j = Advance(o);
  EXPECT_EQ(j.state, JobState::kFailed);
  EXPECT_NE(j.reason.find("inspection service down"), std::string::npos) << j.reason;
  EXPECT_GE(runner_.Count(Stage::kInspect), 3);  // at least max_attempts, then until the wait
  EXPECT_LT(runner_.Count(Stage::kInspect), 10000);
}

// Only UNAVAILABLE is waited for: a stage that is slow (DEADLINE_EXCEEDED) gets max_attempts.
TEST_F(OrchestratorTest, ADeadlineExceededStageGetsMaxAttemptsOnly) {
  for (int i = 0; i < 5; ++i) {
    runner_.script[Stage::kScan].push_back(absl::DeadlineExceededError("slow"));
  }
  Job j = Advance();
  EXPECT_EQ(j.state, JobState::kFailed);
  EXPECT_EQ(runner_.Count(Stage::kScan), 3);
}

TEST_F(OrchestratorTest, BadInputIsNotRetried) {
  runner_.script[Stage::kScan] = {absl::InvalidArgumentError("units: unspecified")};
  Job j = Advance();
  EXPECT_EQ(j.state, JobState::kFailed);
  EXPECT_EQ(runner_.Count(Stage::kScan), 1);
  EXPECT_NE(j.reason.find("INVALID_ARGUMENT"), std::string::npos) << j.reason;
}

TEST_F(OrchestratorTest, IncompletePlanFailsAtPlanningOnceAndNeverExecutes) {
  // What the planning service answers when the plan's self-check fails.
  runner_.script[Stage::kPlan] = {absl::FailedPreconditionError(
      "planning service: plan is incomplete: plan covers 81.0 % of the detected groove network "
      "(minimum 99.0 %); it must not be inked")};
  Job j = Advance();
  EXPECT_EQ(j.state, JobState::kFailed);
  EXPECT_EQ(States(),
            (std::vector<JobState>{JobState::kRegistered, JobState::kScanned, JobState::kFailed}));
  EXPECT_EQ(runner_.Count(Stage::kPlan), 1);  // not transient: no retry
  EXPECT_EQ(runner_.Count(Stage::kExecute), 0);
  EXPECT_EQ(runner_.Count(Stage::kInspect), 0);
  EXPECT_EQ(j.reason.rfind("plan failed: FAILED_PRECONDITION: ", 0), 0u) << j.reason;
  EXPECT_NE(j.reason.find("plan is incomplete: plan covers 81.0 %"), std::string::npos) << j.reason;
}

TEST_F(OrchestratorTest, AmbiguousExecutionIsInDoubtAndNeverRetried) {
  runner_.script[Stage::kExecute] = {absl::UnavailableError("connection reset")};
  Job j = Advance();
  EXPECT_EQ(j.state, JobState::kInDoubt);
  EXPECT_EQ(runner_.Count(Stage::kExecute), 1);
  EXPECT_EQ(runner_.Count(Stage::kInspect), 0);
  EXPECT_NE(j.reason.find("operator"), std::string::npos);
  // Advancing again does nothing: it waits for an operator.
  EXPECT_EQ(Advance().state, JobState::kInDoubt);
  EXPECT_EQ(runner_.Count(Stage::kExecute), 1);
}

TEST_F(OrchestratorTest, RefusedOrStoppedExecutionFailsOnce) {
  runner_.script[Stage::kExecute] = {
      absl::FailedPreconditionError("start 0.4 rad from the drives' position")};
  Job j = Advance();
  EXPECT_EQ(j.state, JobState::kFailed);
  EXPECT_EQ(runner_.Count(Stage::kExecute), 1);
  EXPECT_NE(j.reason.find("0.4 rad"), std::string::npos);
}

TEST_F(OrchestratorTest, NoRoomForTheFeedbackFailsAtExecutionOnceAndNeverInspects) {
  runner_.script[Stage::kExecute] = {absl::ResourceExhaustedError(
      "feedback cannot be recorded, nothing moved: /data/executions/ab: cannot reserve 8 bytes")};
  Job j = Advance();
  EXPECT_EQ(j.state, JobState::kFailed);
  EXPECT_EQ(runner_.Count(Stage::kExecute), 1);
  EXPECT_EQ(runner_.Count(Stage::kInspect), 0);
  EXPECT_EQ(j.reason.rfind("execute failed: RESOURCE_EXHAUSTED: feedback cannot be recorded", 0),
            0u)
      << j.reason;
}

TEST_F(OrchestratorTest, SafeStopDuringExecutionFails) {
  runner_.script[Stage::kExecute] = {absl::AbortedError("stopped: e-stop input")};
  EXPECT_EQ(Advance().state, JobState::kFailed);
}

TEST_F(OrchestratorTest, FailedInspectionRejects) {
  StepResult bad;
  bad.metrics_json = R"({"coverage":0.80})";
  bad.pass = false;
  runner_.script[Stage::kInspect] = {bad};
  Job j = Advance();
  EXPECT_EQ(j.state, JobState::kRejected);
  EXPECT_NE(j.metrics_json.find("\"pass\":false"), std::string::npos);
}

TEST_F(OrchestratorTest, CancelWhileAStageRunsWins) {
  runner_.during = [&](Stage s, const Job& job) {
    if (s != Stage::kPlan) return;
    TransitionRequest t;
    t.job_id = job.id;
    t.expected_version = job.version;
    t.from = job.state;
    t.to = JobState::kCancelled;
    t.reason = "operator cancelled";
    ASSERT_TRUE(store_->Transition(t).ok());
  };
  Job j = Advance();
  EXPECT_EQ(j.state, JobState::kCancelled);
  EXPECT_EQ(runner_.Count(Stage::kExecute), 0);  // a cancelled ball is never inked
}

TEST_F(OrchestratorTest, ResumedInspectedJobTakesItsStoredVerdict) {
  Job j = *store_->GetJob(job_id_);
  for (JobState to : {JobState::kScanned, JobState::kPlanned, JobState::kExecuting,
                      JobState::kExecuted, JobState::kInspected}) {
    TransitionRequest t;
    t.job_id = j.id;
    t.expected_version = j.version;
    t.from = j.state;
    t.to = to;
    if (to == JobState::kInspected) t.metrics_json = R"({"pass":false})";
    j = *store_->Transition(t);
  }
  EXPECT_EQ(Advance().state, JobState::kRejected);
  EXPECT_TRUE(runner_.calls.empty());
}

TEST_F(OrchestratorTest, ExecutingJobIsLeftAlone) {
  Job j = *store_->GetJob(job_id_);
  for (JobState to : {JobState::kScanned, JobState::kPlanned, JobState::kExecuting}) {
    TransitionRequest t;
    t.job_id = j.id;
    t.expected_version = j.version;
    t.from = j.state;
    t.to = to;
    j = *store_->Transition(t);
  }
  EXPECT_EQ(Advance().state, JobState::kExecuting);
  EXPECT_TRUE(runner_.calls.empty());
}

TEST_F(OrchestratorTest, RunnerFinishesQueuedJobsAndRecoversOnStart) {
  // A job a crashed run left EXECUTING, and one left PLANNED.
  auto walk = [&](const std::string& n, JobState until) {
    NewJob nj;
    nj.request_id = "req-" + n;
    nj.ball_id = "B-" + n;
    Job j = store_->CreateJob(nj)->job;
    while (j.state != until) {
      TransitionRequest t;
      t.job_id = j.id;
      t.expected_version = j.version;
      t.from = j.state;
      t.to = *NextStageState(j.state);
      j = *store_->Transition(t);
    }
    return j.id;
  };
  const std::string crashed = walk("crashed", JobState::kExecuting);
  const std::string planned = walk("planned", JobState::kPlanned);
  NotifyingJobStore notifying(std::move(store_));
  const std::uint64_t gen0 = notifying.generation();
  JobRunnerOptions o;
  o.orchestrator.first_backoff = absl::Milliseconds(1);
  JobRunner runner(notifying, runner_, o);
  ASSERT_TRUE(runner.Start().ok());
  EXPECT_EQ(runner.Start().code(), absl::StatusCode::kFailedPrecondition);
  std::vector<std::string> fresh;
  for (int i = 0; i < 5; ++i) {
    NewJob nj;
    nj.request_id = "new-" + std::to_string(i);
    nj.ball_id = "N-" + std::to_string(i);
    fresh.push_back(notifying.CreateJob(nj)->job.id);
    runner.Submit(fresh.back());
    runner.Submit(fresh.back());  // a duplicate submit is ignored
  }
  runner.Submit(job_id_);  // the fixture's REGISTERED job
  runner.WaitIdle();
  EXPECT_TRUE(runner.last_error().ok()) << runner.last_error();
  EXPECT_EQ(notifying.GetJob(crashed)->state, JobState::kInDoubt);
  EXPECT_EQ(notifying.GetJob(planned)->state, JobState::kPassed);
  for (const std::string& id : fresh) EXPECT_EQ(notifying.GetJob(id)->state, JobState::kPassed);
  // Executed once per job that got there: 5 new + the planned one + the fixture's; never the
  // crashed one.
  EXPECT_EQ(runner_.Count(Stage::kExecute), 7);
  EXPECT_GT(notifying.generation(), gen0);
  runner.Stop();
}

TEST(OrchestratorOptionsTest, Validate) {
  OrchestratorOptions o;
  EXPECT_TRUE(o.Validate().ok());
  o.max_attempts = 0;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  o = {};
  o.unavailable_wait = absl::Minutes(11);
  EXPECT_NE(o.Validate().message().find("unavailable_wait"), absl::string_view::npos);
  o = {};
  o.max_backoff = -absl::Seconds(1);
  EXPECT_NE(o.Validate().message().find("max_backoff"), absl::string_view::npos);
}

}  // namespace
}  // namespace inkcell::job

namespace inkcell::job {
namespace {

TEST_F(OrchestratorTest, StopDuringRetriesLeavesTheJobResumableAndStartsNoNewAttempt) {
  std::atomic<bool> stop{false};
  runner_.script[Stage::kScan] = {absl::UnavailableError("scanner busy"),
                                  absl::UnavailableError("scanner busy"),
                                  absl::UnavailableError("scanner busy")};
  runner_.during = [&](Stage, const Job&) { stop = true; };  // SIGTERM while the call runs
  OrchestratorOptions o;
  o.first_backoff = absl::Seconds(10);  // the wait the stop must cut short
  Orchestrator orch(*store_, runner_, o);
  absl::StatusOr<Job> j = orch.Advance(job_id_, &stop);
  ASSERT_TRUE(j.ok()) << j.status();
  EXPECT_EQ(j->state, JobState::kRegistered);  // not FAILED: resumed at the next start
  EXPECT_EQ(runner_.Count(Stage::kScan), 1);   // no new attempt after the stop
  EXPECT_EQ(States(), std::vector<JobState>{JobState::kRegistered});
}

// A stage that blocks until its calls are cancelled (or 20 s pass: the failure case).
class BlockingRunner final : public StageRunner {
 public:
  absl::StatusOr<StepResult> Run(Stage, const Job&, const std::string&) override {
    std::unique_lock<std::mutex> lock(mu);
    ++calls;
    cv.notify_all();
    if (!cv.wait_for(lock, std::chrono::seconds(20), [&] { return cancelled; })) {
      return absl::DeadlineExceededError("stage deadline");
    }
    ++cancelled_calls;
    return absl::CancelledError("cancelled");
  }
  void CancelCalls() override {
    std::lock_guard<std::mutex> lock(mu);
    cancelled = true;
    cv.notify_all();
  }
  void ResumeCalls() override {
    std::lock_guard<std::mutex> lock(mu);
    cancelled = false;
  }
  std::mutex mu;
  std::condition_variable cv;
  bool cancelled = false;
  int calls = 0, cancelled_calls = 0;
};

TEST_F(OrchestratorTest, RunnerStopCancelsTheStageCallInFlightAndKeepsTheJob) {
  BlockingRunner stages;
  JobRunnerOptions ro;
  ro.orchestrator.first_backoff = absl::Seconds(10);
  JobRunner runner(*store_, stages, ro);
  ASSERT_TRUE(runner.Start().ok());  // recovers the REGISTERED job and starts scanning it
  {
    std::unique_lock<std::mutex> lock(stages.mu);
    ASSERT_TRUE(
        stages.cv.wait_for(lock, std::chrono::seconds(30), [&] { return stages.calls > 0; }));
  }
  runner.Stop();
  std::lock_guard<std::mutex> lock(stages.mu);
  EXPECT_EQ(stages.cancelled_calls, 1);  // ended by the stop, not by its deadline
  EXPECT_EQ(stages.calls, 1);            // and not tried again
  EXPECT_EQ(store_->GetJob(job_id_)->state, JobState::kRegistered);
}

}  // namespace
}  // namespace inkcell::job

namespace inkcell::job {
namespace {

// Stages that record, per ball, when each ran and how many executions overlapped; `hold` lets a
// test keep one job's stage waiting until a condition on the others holds.
class PipelineStages final : public StageRunner {
 public:
  absl::StatusOr<StepResult> Run(Stage stage, const Job& job, const std::string&) override {
    std::unique_lock<std::mutex> lock(mu);
    if (stage == Stage::kExecute) {
      ++executing;
      max_executing = std::max(max_executing, executing);
      executed.push_back(job.ball_id);
    }
    cv.notify_all();
    if (hold) {
      // Bounded: a rule that never comes true fails the test's assertions, not its timeout.
      cv.wait_for(lock, std::chrono::seconds(10), [&] { return !hold(stage, job); });
    }
    if (stage == Stage::kExecute) --executing;
    done[job.ball_id].push_back(stage);
    cv.notify_all();
    auto failure = fail.find({job.ball_id, stage});
    if (failure != fail.end()) return failure->second;
    StepResult ok;
    ok.pass = true;
    return ok;
  }
  bool Done(const std::string& ball, Stage stage) const {
    auto it = done.find(ball);
    return it != done.end() &&
           std::find(it->second.begin(), it->second.end(), stage) != it->second.end();
  }
  std::mutex mu;
  std::condition_variable cv;
  std::function<bool(Stage, const Job&)> hold;  // under mu: true = keep waiting
  std::map<std::pair<std::string, Stage>, absl::Status> fail;
  int executing = 0, max_executing = 0;
  std::vector<std::string> executed;  // balls in the order their execution began
  std::map<std::string, std::vector<Stage>> done;
};

class PipelineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("inkcell_pipe_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    store_ = std::make_unique<NotifyingJobStore>(*OpenSqliteJobStore((dir_ / "c.db").string(), {}));
  }
  void TearDown() override {
    store_.reset();
    fs::remove_all(dir_);
  }
  std::string Create(const std::string& ball) {
    NewJob nj;
    nj.request_id = "req-" + ball;
    nj.ball_id = ball;
    return store_->CreateJob(nj)->job.id;
  }
  std::unique_ptr<NotifyingJobStore> store_;
  fs::path dir_;
};

// Three workers: ball 3 is planned while ball 1 is being inked (ball 1's inking waits until it
// is), yet the robot inks one ball at a time and in queue order, though ball 2 was planned
// before ball 1 was even scanned.
TEST_F(PipelineTest, TheNextBallIsPlannedDuringAnInkingButNeverOvertakes) {
  PipelineStages stages;
  stages.hold = [&](Stage stage, const Job& job) {
    // Ball 1's scan waits until ball 2 is planned: without turns, ball 2 would execute first.
    if (job.ball_id == "B1" && stage == Stage::kScan) return !stages.Done("B2", Stage::kPlan);
    // Ball 1's inking waits until ball 3, started by the third worker, is planned.
    if (job.ball_id == "B1" && stage == Stage::kExecute) return !stages.Done("B3", Stage::kPlan);
    return false;
  };
  JobRunnerOptions o;
  o.workers = 3;
  JobRunner runner(*store_, stages, o);
  ASSERT_TRUE(runner.Start().ok());
  std::vector<std::string> ids;
  for (const char* b : {"B1", "B2", "B3", "B4"}) {
    ids.push_back(Create(b));
    runner.Submit(ids.back());
  }
  runner.WaitIdle();
  for (std::size_t i = 0; i < ids.size(); ++i) {
    const Job j = *store_->GetJob(ids[i]);
    EXPECT_EQ(j.state, JobState::kPassed);
    // Each execution's wall time, and the robot's idle time before it from the second on.
    const nlohmann::json m = nlohmann::json::parse(j.metrics_json);
    EXPECT_GE(m.value("execution_s", -1.0), 0.0) << j.metrics_json;
    EXPECT_EQ(m.contains("robot_idle_s"), i > 0) << j.metrics_json;
    if (i > 0) {
      EXPECT_GE(m.value("robot_idle_s", -1.0), 0.0);
    }
  }
  std::lock_guard<std::mutex> lock(stages.mu);
  EXPECT_EQ(stages.executed, (std::vector<std::string>{"B1", "B2", "B3", "B4"}));
  EXPECT_EQ(stages.max_executing, 1);
  runner.Stop();
}

// The ball ahead fails at planning or is cancelled while it waits for the robot: the balls
// behind it are not held up, and a cancelled ball is never inked.
TEST_F(PipelineTest, ABallThatLeavesBeforeItsInkingGivesItsTurnUp) {
  PipelineStages stages;
  stages.fail[{"B1", Stage::kPlan}] = absl::InvalidArgumentError("plan incomplete");
  std::atomic<bool> b3_cancelled{false};
  stages.hold = [&](Stage stage, const Job& job) {
    // Ball 2 is being inked until ball 3, planned and waiting for its turn, has been cancelled.
    return job.ball_id == "B2" && stage == Stage::kExecute && !b3_cancelled.load();
  };
  JobRunnerOptions o;
  o.workers = 3;
  JobRunner runner(*store_, stages, o);
  ASSERT_TRUE(runner.Start().ok());
  const std::string b1 = Create("B1"), b2 = Create("B2"), b3 = Create("B3"), b4 = Create("B4");
  for (const std::string& id : {b1, b2, b3, b4}) runner.Submit(id);
  {
    std::unique_lock<std::mutex> lock(stages.mu);
    ASSERT_TRUE(stages.cv.wait_for(lock, std::chrono::seconds(10), [&] {
      return stages.executing == 1 && stages.Done("B3", Stage::kPlan);
    }));
  }
  // The stage has returned; the runner writes PLANNED just after, so wait for the store to say it.
  absl::StatusOr<Job> planned = store_->GetJob(b3);
  for (const absl::Time until = absl::Now() + absl::Seconds(10);
       planned.ok() && planned->state != JobState::kPlanned && absl::Now() < until;
       planned = store_->GetJob(b3)) {
    store_->WaitForChange(store_->generation(), absl::Milliseconds(50));
  }
  ASSERT_TRUE(planned.ok());
  ASSERT_EQ(planned->state, JobState::kPlanned);
  TransitionRequest cancel;
  cancel.job_id = b3;
  cancel.expected_version = planned->version;
  cancel.from = JobState::kPlanned;
  cancel.to = JobState::kCancelled;
  cancel.reason = "operator";
  ASSERT_TRUE(store_->Transition(cancel).ok());
  {
    std::lock_guard<std::mutex> lock(stages.mu);
    b3_cancelled = true;
    stages.cv.notify_all();
  }
  runner.WaitIdle();
  EXPECT_EQ(store_->GetJob(b1)->state, JobState::kFailed);
  EXPECT_EQ(store_->GetJob(b2)->state, JobState::kPassed);
  EXPECT_EQ(store_->GetJob(b3)->state, JobState::kCancelled);
  EXPECT_EQ(store_->GetJob(b4)->state, JobState::kPassed);
  std::lock_guard<std::mutex> lock(stages.mu);
  EXPECT_EQ(stages.executed, (std::vector<std::string>{"B2", "B4"}));
  runner.Stop();
}

// Stop while a ball waits for the robot: it stays PLANNED (inked after the next start), and the
// stop is not held up by the turn.
TEST_F(PipelineTest, StopWhileWaitingForTheRobotLeavesTheBallPlanned) {
  PipelineStages stages;
  std::atomic<bool> release{false};
  stages.hold = [&](Stage stage, const Job& job) {
    return job.ball_id == "B1" && stage == Stage::kScan && !release.load();
  };
  JobRunnerOptions o;
  o.workers = 2;
  JobRunner runner(*store_, stages, o);
  ASSERT_TRUE(runner.Start().ok());
  const std::string b1 = Create("B1"), b2 = Create("B2");
  runner.Submit(b1);
  runner.Submit(b2);
  {
    std::unique_lock<std::mutex> lock(stages.mu);
    ASSERT_TRUE(stages.cv.wait_for(lock, std::chrono::seconds(10),
                                   [&] { return stages.Done("B2", Stage::kPlan); }));
  }
  std::thread unblock([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    release = true;
    stages.cv.notify_all();
  });
  runner.Stop();
  unblock.join();
  EXPECT_EQ(store_->GetJob(b2)->state, JobState::kPlanned);
  std::lock_guard<std::mutex> lock(stages.mu);
  EXPECT_TRUE(stages.executed.empty()) << stages.executed.front();
}

}  // namespace
}  // namespace inkcell::job
