// The job service's StageRunner over gRPC: each stage is a call to its service, with a deadline,
// and what comes back is kept with the job (metrics + the response as a JSON artifact).
//
//   scan     ScanService.ProcessScan(file = job.scan_path)              → artifact "scan"
//   plan     PlanningService.PlanPath + MotionService.PlanTrajectory     → "plan", "trajectory"
//   execute  MotionService.Execute (server stream, operation id = job's)  → "execution"
//   inspect  Camera.Capture + InspectionService.Inspect                  → "inspection"
//
// Status codes pass through unchanged (the Orchestrator decides what is retried); an Execute
// stream that ends without its final message is UNAVAILABLE (ambiguous: maybe inked).
//
//   GrpcStageRunner runner(store, peers, {}, camera);
//   Orchestrator orch(store, runner, {});
#pragma once

#include <memory>
#include <string>

#include "absl/time/time.h"
#include "grpcpp/channel.h"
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
  double ink_speed_mm_s = 0;  ///< passed to PlanTrajectory; 0 = the recipe's
};

class GrpcStageRunner final : public StageRunner {
 public:
  /// `store` and `camera` must outlive the runner.
  GrpcStageRunner(JobStore& store, StagePeers peers, StageDeadlines deadlines, Camera& camera);
  ~GrpcStageRunner() override;

  absl::StatusOr<StepResult> Run(Stage stage, const Job& job,
                                 const std::string& operation_id) override;

 private:
  struct Stubs;
  absl::StatusOr<StepResult> Scan(const Job& job);
  absl::StatusOr<StepResult> Plan(const Job& job);
  absl::StatusOr<StepResult> Execute(const Job& job, const std::string& operation_id);
  absl::StatusOr<StepResult> Inspect(const Job& job);

  JobStore& store_;
  std::unique_ptr<Stubs> stubs_;
  StageDeadlines deadlines_;
  Camera& camera_;
};

}  // namespace inkcell::job
