// inkcell.v1.MotionService over gRPC: PlanTrajectory (plan → joint trajectory, motion core),
// Execute (the trajectory on the drives over EtherCAT, server-streaming progress), Stop and
// GetBusStatus. No algorithm lives here.
//
// Execution rules kept here:
// - One execution at a time (FAILED_PRECONDITION while one runs); at most
//   max_execute_streams Execute streams open (RESOURCE_EXHAUSTED beyond).
// - PlanTrajectory: ink_speed_mm_s 0 (the default) or 1–1000 mm/s, NaN/inf refused
//   (INVALID_ARGUMENT); a trajectory longer than max_trajectory_samples bus cycles is
//   RESOURCE_EXHAUSTED before it is sampled.
// - Every execution has an operation id, recorded durably in DATA/ops before anything moves;
//   an id that was already used is refused (ALREADY_EXISTS, with what happened to it), so a
//   retried request can never ink a ball twice. Dry runs are not recorded.
// - A cancelled call, Stop, or a dropped client stops the motion (quick stop, valve off).
// - The bus (a raw socket on a network interface, or the slave simulator in-process on virtual
//   time) lives as long as the service, so the axes keep their positions from one execution to
//   the next.
//
// Data layout under options.data_dir: trajectories/<trajectory_id>/{traj.csv,report.json},
// ops/<sha256(operation_id)>.json, executions/<sha256(operation_id)>/feedback.csv.
//
//   auto motion = inkcell::motion_server::MakeMotionService(options, &(*server)->pool());
//   (*server)->AddService(*std::move(motion), kMotionServiceName, MotionServiceRoles());
#pragma once

#include <cstddef>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "common/rpc/auth.h"
#include "common/rpc/worker_pool.h"
#include "grpcpp/impl/service_type.h"

namespace inkcell::motion_server {

inline constexpr char kMotionServiceName[] = "inkcell.v1.MotionService";

struct MotionServiceOptions {
  std::string data_dir = "inkcell-data";  ///< trajectories, operation records, feedback
  std::string plan_data;  ///< the planning service's data dir (plans/<plan_id>/plan.json)
  std::string cell_path;  ///< cell JSON; empty = the built-in cell
  /// Network interface of the EtherCAT bus (wall clock); empty = the slave simulator in this
  /// process, on virtual time (an execution takes as long as the CPU needs, not the motion's).
  std::string interface;
  std::string sim_faults;  ///< in-process simulator faults, ';'-separated (tests, demos)
  /// In-process simulator only: hold its virtual time to the wall clock's pace, so an execution
  /// lasts as long as its motion (tests that stop a running execution from outside).
  bool sim_paced = false;
  double cycle_ms = 1.0;           ///< bus cycle
  double progress_period_s = 0.2;  ///< progress messages at most this often
  /// SCHED_FIFO priority of the bus cycle thread (0 = normal scheduling; needs root). Not used
  /// with the in-process simulator (virtual time: the cycle thread never sleeps).
  int rt_priority = 0;
  /// How long a cycle waits for its reply, in cycles (a lost reply stops the motion).
  double reply_timeout_cycles = 0.9;
  /// Consecutive cycles with a lost reply or a wrong working counter that are tolerated before
  /// the motion stops (the drives hold their last setpoint meanwhile).
  int wkc_error_tolerance = 0;
  /// The master stops when its cycle thread wakes this many cycles late (its own watchdog).
  /// 0 = the executor's 50 (on virtual time no cycle is ever late).
  double overrun_stop_cycles = 0;
  /// Execute streams open at once (each has a thread of its own while it lasts); more are
  /// RESOURCE_EXHAUSTED at once. Only one executes at a time; the others are refused
  /// (FAILED_PRECONDITION) after reading their trajectory.
  int max_execute_streams = 4;
  /// Longest trajectory PlanTrajectory makes and Execute reads, in bus cycles (2 M = 2000 s at
  /// 1 ms); beyond it RESOURCE_EXHAUSTED, checked before the memory is allocated.
  std::size_t max_trajectory_samples = 2'000'000;
  absl::Status Validate() const;
};

/// Stage services are for the job service and engineering use: operator and admin; execution
/// is operator/admin only as well.
rpc::MethodRoles MotionServiceRoles();

/// Prepares the data directory, opens the bus (or starts the in-process simulator) and makes
/// the service. NOT_FOUND / PERMISSION_DENIED for the interface; the cell's errors.
absl::StatusOr<std::unique_ptr<grpc::Service>> MakeMotionService(
    const MotionServiceOptions& options, rpc::WorkerPool* pool);

}  // namespace inkcell::motion_server
