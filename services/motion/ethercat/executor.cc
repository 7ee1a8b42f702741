#include "services/motion/ethercat/executor.h"

#include <sched.h>

#include <array>
#include <cstdint>
#include <optional>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"
#include "services/motion/ethercat/cell_bus.h"
#include "services/motion/ethercat/cia402.h"
#include "services/motion/ethercat/cyclic_run.h"
#include "services/motion/ethercat/executor_bus_config.h"
#include "services/motion/ethercat/stop_text.h"
#include "services/motion/ethercat/turntable_wrap.h"

namespace inkcell::ethercat {

absl::StatusOr<ExecutionResult> Execute(EthercatBus& bus, const motion::Trajectory& traj,
                                        const motion::Cell& cell, const ExecutorOptions& options,
                                        ExecutionControl* control) {
  INKCELL_RETURN_IF_ERROR(options.Validate());
  INKCELL_RETURN_IF_ERROR(ValidateTrajectory(traj, cell.limits, options));
  const BusConfig cfg = MakeBusConfig(cell, options);
  ExecutionResult result;
  result.dry_run = options.dry_run;
  if (control) control->phase = 0;
  INKCELL_ASSIGN_OR_RETURN(BringUpResult up, BringUpToSafeOp(bus, cfg));
  result.device_names = up.device_names;
  result.expected_wkc = up.layout.expected_wkc;
  bus.SetCycleTimeout(
      absl::Nanoseconds(static_cast<std::int64_t>(options.reply_timeout_cycles * cfg.cycle_ns)));
  CellImage image(cfg, up);

  // Start check against the actual positions, before any setpoint is applied.
  std::array<std::int32_t, kAxes> actual{};
  INKCELL_RETURN_IF_ERROR(ReadActualInSafeOp(bus, cfg, image, actual));
  std::array<double, kAxes> actual_rad{};
  for (int j = 0; j < kAxes; ++j) actual_rad[j] = actual[j] / options.counts_per_rad[j];
  std::optional<motion::Trajectory> wrapped;
  if (options.move_to_start && options.wrap_turntable) {
    wrapped = WrapTurntable(traj, actual_rad[motion::kTurntableAxis], cell.limits, options);
  }
  const motion::Trajectory* src = wrapped ? &*wrapped : &traj;
  const StartOffset start = MeasureStartOffset(*src, actual_rad);
  result.start_actual_rad = actual_rad;
  result.start_error_rad = start.error_rad;
  const motion::Trajectory* run = src;
  motion::Trajectory combined;
  if (start.error_rad > options.start_tolerance_rad) {
    if (!options.move_to_start) {
      (void)bus.RequestState(kAllSlaves, AlState::kInit);
      return StartRefusal(start, *src, actual_rad, options);
    }
    combined = PrependMove(MoveBetween(actual_rad, src->samples.front().q, cell.limits, options),
                           *src, options.cycle_s);
    result.move_samples = static_cast<std::int64_t>(combined.samples.size() - src->samples.size());
    if (absl::Status s = ValidateTrajectory(combined, cell.limits, options); !s.ok()) {
      (void)bus.RequestState(kAllSlaves, AlState::kInit);
      return absl::InvalidArgumentError(absl::StrCat("move to start + trajectory: ", s.message()));
    }
    run = &combined;
  }

  // OP with the drives disabled and target = actual.
  INKCELL_RETURN_IF_ERROR(EnterOp(bus, cfg, image, [&](CellImage& im) {
    for (int j = 0; j < kAxes; ++j) {
      im.SetDrive(j, cia402::kCwDisableVoltage, im.Drive(j).position_counts);
    }
    im.SetValve(false);
  }));

  if (options.rt_priority > 0) {
    sched_param p{};
    p.sched_priority = options.rt_priority;
    if (sched_setscheduler(0, SCHED_FIFO, &p) != 0) {
      result.cleanup_error = "SCHED_FIFO not available (not root?); running at normal priority";
    }
  }
  CyclicRun loop(bus, cfg, image, *run, result.move_samples, options, control, result);
  loop.Run();
  if (options.rt_priority > 0) {
    sched_param p{};
    (void)sched_setscheduler(0, SCHED_OTHER, &p);
  }

  // Diagnostics (outside the loop) and the reason text.
  result.completed = result.reason == StopReason::kNone;
  result.reason_text =
      StopText(bus, loop.stop_event(), result.stop_confirmed, up.slaves, cfg, options);
  if (result.dry_run) result.samples_sent = 0;
  if (absl::Status s = bus.RequestState(kAllSlaves, AlState::kInit); !s.ok()) {
    absl::StrAppend(&result.cleanup_error, result.cleanup_error.empty() ? "" : "; ",
                    "returning the bus to INIT: ", s.message());
  }
  return result;
}

}  // namespace inkcell::ethercat
