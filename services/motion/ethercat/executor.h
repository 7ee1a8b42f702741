// The cyclic executor: runs a joint trajectory (traj.csv) on the cell's drives over an
// EthercatBus. Before anything moves it checks the trajectory against the cell's limits and
// the bus cycle and the start against the drives' actual positions (refusals send no
// setpoint); it brings the bus up (cell_bus.h), enables every drive with target = actual, then
// streams one setpoint per cycle with absolute-time sleeps, drives the ink valve and records
// the feedback into a preallocated buffer. Every cycle it checks the working counter, lost or
// late replies, the slaves' AL state, the drives' statuswords and following errors, the e-stop
// input and a stop request; any of them quick-stops all axes and turns the valve off within a
// bounded number of cycles, then disables the drives. Dry-run validates and brings the bus to
// OP without enabling a drive.
//
//   ExecutorOptions opt;                          // 1 ms, 2^20 counts/rev
//   ExecutionControl control;                     // control.stop = true from another thread
//   absl::StatusOr<ExecutionResult> r = Execute(bus, traj, cell, opt, &control);
//   if (r.ok() && !r->completed) std::cerr << r->reason_text;
//   // the record: motion_exec::WriteFeedbackCsv (services/motion/execution/feedback.h)
//
// The pieces, one concept each: executor_options.h (the options), preflight.h (trajectory, actual
// positions and start checks), turntable_wrap.h, start_move.h (move to start),
// executor_bus_config.h, cyclic_run.h (the loop), stop_text.h (the reason text),
// execution_result.h and execution_control.h (what a run returns and shares), cycle_timing.h.
#pragma once

#include "absl/status/statusor.h"
#include "services/motion/core/cell.h"
#include "services/motion/core/trajectory.h"
#include "services/motion/ethercat/bus.h"
#include "services/motion/ethercat/cycle_timing.h"
#include "services/motion/ethercat/execution_control.h"
#include "services/motion/ethercat/execution_result.h"
#include "services/motion/ethercat/executor_options.h"
#include "services/motion/ethercat/held_bus.h"
#include "services/motion/ethercat/preflight.h"
#include "services/motion/ethercat/start_move.h"

namespace inkcell::ethercat {

/// Runs `traj` (see the file comment). Refusals: INVALID_ARGUMENT (limits, cycle) before the bus
/// is touched, FAILED_PRECONDITION when the start is farther than the tolerance from the
/// actual position (without move_to_start) — in both cases no setpoint is sent. Bring-up errors
/// as BringUpToSafeOp. A run that started and stopped returns OK with completed = false and
/// the reason. `control` may be null.
///
/// With `held` (held_bus.h; may be null): a bus held in OP is checked with one hold cycle and
/// used as it is — no scan, no drift compensation, no state changes, the drives already enabled
/// — and one that is not (the first run, or it dropped out: result.bring_up_reason) is brought
/// up. A completed run then ends in OP with the drives holding its last sample (held->in_op,
/// result.holding) and the caller keeps it cycling (HoldCycle) until the next run; a stopped one
/// disables the drives and returns the bus to INIT as without `held`. A refusal leaves a held
/// bus holding. A dry run on a held bus validates and checks the start only.
absl::StatusOr<ExecutionResult> Execute(EthercatBus& bus, const motion::Trajectory& traj,
                                        const motion::Cell& cell, const ExecutorOptions& options,
                                        ExecutionControl* control = nullptr,
                                        HeldBus* held = nullptr);

}  // namespace inkcell::ethercat
