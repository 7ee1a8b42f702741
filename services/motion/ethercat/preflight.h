// The executor's checks before anything moves (executor.h): the trajectory against the cell's
// limits and the bus cycle, the drives' actual positions read in SAFE-OP (inputs valid, outputs
// not applied), and the trajectory's start against them. A refusal here sends no setpoint.
// Units: rad, rad/s, rad/s², s; positions also checked against the drives' I32 count range.
//
//   INKCELL_RETURN_IF_ERROR(ValidateTrajectory(traj, cell.limits, opt));
//   INKCELL_RETURN_IF_ERROR(ReadActualInSafeOp(bus, cfg, image, actual_counts));
//   StartOffset off = MeasureStartOffset(traj, actual_rad);   // worst axis, |first − actual|
//   if (off.error_rad > opt.start_tolerance_rad) return StartRefusal(off, traj, actual_rad, opt);
#pragma once

#include <array>
#include <cstdint>

#include "absl/status/status.h"
#include "services/motion/core/cell.h"
#include "services/motion/core/trajectory.h"
#include "services/motion/ethercat/bus.h"
#include "services/motion/ethercat/cell_bus.h"
#include "services/motion/ethercat/executor_options.h"

namespace inkcell::ethercat {

/// Checks a trajectory before execution: at least 2 samples, step equal to options.cycle_s
/// (±1 µs), every position within the cell's limits (and the drives' I32 count range), every
/// velocity and acceleration (finite differences) within the cell's limits. INVALID_ARGUMENT
/// naming the axis, the sample, the value and the limit.
absl::Status ValidateTrajectory(const motion::Trajectory& traj, const motion::AxisLimits& limits,
                                const ExecutorOptions& options);

/// Reads the drives' actual positions (counts) in SAFE-OP: up to 50 cycles on cfg.clock until 3
/// exchanges had the working counter of every slave's inputs. UNAVAILABLE when they did not;
/// link errors as the bus returns them (a lost reply is retried).
absl::Status ReadActualInSafeOp(EthercatBus& bus, const BusConfig& cfg, CellImage& image,
                                std::array<std::int32_t, kAxes>& actual);

/// How far a trajectory's first sample is from the actual positions.
struct StartOffset {
  double error_rad = 0;  ///< max over axes of |first sample − actual|, rad
  int axis = 0;          ///< the 0-based axis of that maximum (the first one on a tie)
};
/// The offset of `traj`'s first sample (at least one sample) from `actual_rad`.
StartOffset MeasureStartOffset(const motion::Trajectory& traj,
                               const std::array<double, kAxes>& actual_rad);

/// FAILED_PRECONDITION for a start `offset` beyond options.start_tolerance_rad without
/// move-to-start, naming the axis, the first sample, the actual position and the tolerance.
absl::Status StartRefusal(const StartOffset& offset, const motion::Trajectory& traj,
                          const std::array<double, kAxes>& actual_rad,
                          const ExecutorOptions& options);

}  // namespace inkcell::ethercat
