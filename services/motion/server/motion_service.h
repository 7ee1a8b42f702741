// inkcell.v1.MotionService over gRPC: PlanTrajectory (plan → joint trajectory), Execute (the
// trajectory on the drives over EtherCAT, server-streaming progress), Stop, GetBusStatus and
// GetTrajectoryPlot (a stored trajectory's picture, trajectory_plot.h, rendered on request).
// The reactor only: the rules live in the execution layer (services/motion/execution/) that
// `inkcell execute` uses too — the trajectory store, the operation ledger (never run an
// operation id twice, ALREADY_EXISTS), the execution session (one at a time,
// FAILED_PRECONDITION; Stop) and the bus opened from --bus (raw:IFNAME or sim) with one
// tolerance policy. What stays here is gRPC's: proto ⇄ types, Status ⇄ grpc::Status, at most
// max_execute_streams Execute streams open (RESOURCE_EXHAUSTED beyond), a cancelled call or a
// dropped client stopping its motion, one log line per call.
//
// Data layout under options.data_dir: trajectories/<trajectory_id>/{traj.csv,report.json},
// ops/<sha256(operation_id)>.json, executions/<sha256(operation_id)>/feedback.csv.
//
//   MotionServiceOptions options;
//   options.bus.spec = "sim";                   // required: "raw:eth1" or "sim"
//   auto motion = inkcell::motion_server::MakeMotionService(options, &(*server)->pool());
//   (*server)->AddService(*std::move(motion), kMotionServiceName, MotionServiceRoles());
#pragma once

#include <cstddef>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "common/metrics/registry.h"
#include "common/rpc/auth.h"
#include "common/rpc/worker_pool.h"
#include "grpcpp/impl/service_type.h"
#include "services/motion/execution/execution_bus.h"
#include "services/motion/server/plan_source.h"

namespace inkcell::motion_server {

inline constexpr char kMotionServiceName[] = "inkcell.v1.MotionService";
/// Largest PNG GetTrajectoryPlot answers with (below gRPC's default 4 MiB message limit).
inline constexpr std::size_t kMaxTrajectoryPlotBytes = 3 << 20;

struct MotionServiceOptions {
  std::string data_dir = "inkcell-data";  ///< trajectories, operation records, feedback
  std::string plan_data;  ///< the planning service's data dir (plans/<plan_id>/plan.json)
  /// Where plans come from; null: the planning service's store at plan_data (StoredPlanSource).
  std::shared_ptr<const PlanSource> plans;
  std::string cell_path;  ///< cell JSON; empty = the built-in cell
  /// The bus (required: spec "raw:IFNAME" or "sim"), its simulator faults and pacing.
  motion_exec::BusOptions bus;
  double cycle_ms = 1.0;           ///< bus cycle
  double progress_period_s = 0.2;  ///< progress messages at most this often
  /// SCHED_FIFO priority of the bus cycle thread (0 = normal scheduling; needs root). Not used
  /// with the in-process simulator (virtual time: the cycle thread never sleeps).
  int rt_priority = 0;
  motion_exec::TolerancePolicy tolerance;  ///< reply timeout, overrun stop, WKC tolerance
  /// Keep the bus in OP between executions (motion_exec::SessionOptions::keep_bus_up).
  bool keep_bus_up = true;
  /// Execute streams open at once (each has a thread of its own while it lasts); more are
  /// RESOURCE_EXHAUSTED at once. Only one executes at a time; the others are refused
  /// (FAILED_PRECONDITION) after reading their trajectory.
  int max_execute_streams = 4;
  /// Longest trajectory PlanTrajectory makes and Execute reads, in bus cycles (2 M = 2000 s at
  /// 1 ms); beyond it RESOURCE_EXHAUSTED, checked before the memory is allocated.
  std::size_t max_trajectory_samples = 2'000'000;
  /// Where the execution metrics go (motion_metrics.h); null = none. Outlives the service.
  metrics::Registry* metrics = nullptr;
  absl::Status Validate() const;
};

/// Stage services are for the job service and engineering use: operator and admin; execution
/// is operator/admin only as well.
rpc::MethodRoles MotionServiceRoles();

/// Prepares the data directory, opens the bus (or starts the in-process simulator) and makes
/// the service. INVALID_ARGUMENT for bad options (an empty or unknown bus among them);
/// NOT_FOUND / PERMISSION_DENIED for the interface or the data directory; the cell's errors.
/// Also sets the process's allocator to give large freed blocks back
/// (ReturnLargeFreedBlocksToSystem, common/allocator_tuning.h): every execution frees a ball's
/// working set on a thread of its own.
absl::StatusOr<std::unique_ptr<grpc::Service>> MakeMotionService(
    const MotionServiceOptions& options, rpc::WorkerPool* pool);

}  // namespace inkcell::motion_server
