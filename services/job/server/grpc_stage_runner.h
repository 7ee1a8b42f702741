// The job service's StageRunner over gRPC: each stage is a call to its service, with a deadline,
// and what comes back is kept with the job (metrics + the response as a JSON artifact).
//
//   scan     ScanService.ProcessScan(file = job.scan_path)              → "scan", "recipe"
//   plan     PlanningService.PlanPath + MotionService.PlanTrajectory     → "plan", "trajectory"
//   execute  MotionService.Execute (server stream, operation id = job's)  → "execution"
//   inspect  Camera.Capture + InspectionService.Inspect                  → "inspection"
//
// The job's recipe (built-in or stored) is resolved at the scan and kept with the job; its
// values reach each stage as job_recipe.h describes. CancelCalls() ends every call in flight
// (and the camera's wait) at once, for a shutdown within its bound.
//
// Status codes pass through unchanged (the Orchestrator decides what is retried); an Execute
// stream that ends without its final message is UNAVAILABLE (ambiguous: maybe inked). Execute is
// sent only once the motion service's channel is connected (StageDeadlines::motion_connect_wait);
// when it does not connect in time, FAILED_PRECONDITION says nothing was sent.
//
//   GrpcStageRunner runner(store, peers, {}, camera);
//   Orchestrator orch(store, runner, {});
#pragma once

#include <atomic>
#include <memory>
#include <string>

#include "absl/time/time.h"
#include "grpcpp/channel.h"
#include "services/job/core/job_recipe.h"
#include "services/job/core/orchestrator.h"
#include "services/job/server/camera.h"

namespace inkcell::job {

struct StagePeers {
  std::shared_ptr<grpc::Channel> scan, planning, motion, inspection;
};

/// Per-call deadlines, and the few stage parameters the job service sets.
struct StageDeadlines {
  absl::Duration scan = absl::Seconds(60);
  absl::Duration plan = absl::Seconds(120);  ///< path planning + trajectory
  /// Execute gets the trajectory's duration plus this.
  absl::Duration execute_margin = absl::Seconds(60);
  absl::Duration inspect = absl::Seconds(60);
  /// Execute first waits up to this long for the motion service's channel to be connected (a
  /// motion service restarting refuses connections meanwhile): a request is sent only on a
  /// connected channel, so the wait can never ink a ball twice. Not connected by then:
  /// FAILED_PRECONDITION, nothing sent. A call that fails once started stays ambiguous.
  absl::Duration motion_connect_wait = absl::Seconds(10);
  double ink_speed_mm_s = 0;  ///< passed to PlanTrajectory; 0 = the job recipe's
  /// When set, a job's scan_path is confined beneath it again before the scan (rows written
  /// before the rule); the job service checks it at CreateJob (scan_path.h).
  std::string scan_root;
};

class GrpcStageRunner final : public StageRunner {
 public:
  /// `store` and `camera` must outlive the runner.
  GrpcStageRunner(JobStore& store, StagePeers peers, StageDeadlines deadlines, Camera& camera);
  ~GrpcStageRunner() override;

  absl::StatusOr<StepResult> Run(Stage stage, const Job& job,
                                 const std::string& operation_id) override;
  void CancelCalls() override;
  void ResumeCalls() override;

 private:
  struct Stubs;
  struct Calls;
  class CallScope;
  absl::StatusOr<JobRecipe> RecipeOf(const Job& job);
  absl::StatusOr<StepResult> Scan(const Job& job);
  absl::StatusOr<StepResult> Plan(const Job& job);
  absl::StatusOr<StepResult> Execute(const Job& job, const std::string& operation_id);
  absl::StatusOr<StepResult> Inspect(const Job& job);

  JobStore& store_;
  std::unique_ptr<Stubs> stubs_;
  std::unique_ptr<Calls> calls_;
  std::atomic<bool> cancelled_{false};  // for the camera's wait
  StageDeadlines deadlines_;
  Camera& camera_;
};

}  // namespace inkcell::job
