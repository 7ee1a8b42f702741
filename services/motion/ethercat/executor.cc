#include "services/motion/ethercat/executor.h"

#include <sched.h>

#include <array>
#include <cstdint>
#include <optional>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"
#include "services/motion/ethercat/cell_bus.h"
#include "services/motion/ethercat/cia402.h"
#include "services/motion/ethercat/counts.h"
#include "services/motion/ethercat/cyclic_run.h"
#include "services/motion/ethercat/executor_bus_config.h"
#include "services/motion/ethercat/stop_text.h"
#include "services/motion/ethercat/turntable_wrap.h"

namespace inkcell::ethercat {

namespace {

// Leaves the bus after a refusal: a bus this run brought up goes back to INIT, a held one keeps
// holding (nothing was sent to it).
void LeaveAfterRefusal(EthercatBus& bus, bool reused) {
  if (!reused) (void)bus.RequestState(kAllSlaves, AlState::kInit);
}

}  // namespace

absl::StatusOr<ExecutionResult> Execute(EthercatBus& bus, const motion::Trajectory& traj,
                                        const motion::Cell& cell, const ExecutorOptions& opt,
                                        ExecutionControl* control, HeldBus* held) {
  INKCELL_RETURN_IF_ERROR(opt.Validate());
  INKCELL_RETURN_IF_ERROR(ValidateTrajectory(traj, cell.limits, opt));
  ExecutorOptions options = opt;
  options.hold_at_end = held != nullptr && !opt.dry_run;
  Clock& clock = options.clock != nullptr ? *options.clock : DefaultMonotonicClock();
  const std::int64_t t0 = clock.NowNs();
  ExecutionResult result;
  result.dry_run = options.dry_run;
  if (control) control->phase = 0;

  // A held bus is checked with one hold cycle; one that left OP is brought up again.
  if (held != nullptr && held->in_op) HoldCycle(bus, *held, options);
  if (held != nullptr && !held->in_op && held->bring_ups > 0)
    result.bring_up_reason = held->dropped;
  const bool reused = held != nullptr && held->in_op;
  std::optional<BringUpResult> own_up;
  std::optional<CellImage> own_image;
  BusConfig cfg = reused ? held->cfg : MakeBusConfig(cell, options);
  if (!reused) {
    INKCELL_ASSIGN_OR_RETURN(own_up, BringUpToSafeOp(bus, cfg));
    own_image.emplace(cfg, *own_up);
    result.brought_up = true;
    if (held != nullptr) ++held->bring_ups;
  }
  const BringUpResult& up = reused ? held->up : *own_up;
  CellImage& image = reused ? *held->image : *own_image;
  result.device_names = up.device_names;
  result.expected_wkc = up.layout.expected_wkc;
  bus.SetCycleTimeout(
      absl::Nanoseconds(static_cast<std::int64_t>(options.reply_timeout_cycles * cfg.cycle_ns)));

  // Start check against the actual positions, before any setpoint is applied (a held bus: the
  // last hold cycle's).
  std::array<std::int32_t, kAxes> actual{};
  if (reused) {
    for (int j = 0; j < kAxes; ++j) actual[j] = image.Drive(j).position_counts;
  } else {
    INKCELL_RETURN_IF_ERROR(ReadActualInSafeOp(bus, cfg, image, actual));
  }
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
      LeaveAfterRefusal(bus, reused);
      return StartRefusal(start, *src, actual_rad, options);
    }
    combined = PrependMove(MoveBetween(actual_rad, src->samples.front().q, cell.limits, options),
                           *src, options.cycle_s);
    result.move_samples = static_cast<std::int64_t>(combined.samples.size() - src->samples.size());
    if (absl::Status s = ValidateTrajectory(combined, cell.limits, options); !s.ok()) {
      LeaveAfterRefusal(bus, reused);
      return absl::InvalidArgumentError(absl::StrCat("move to start + trajectory: ", s.message()));
    }
    run = &combined;
  }
  if (reused && options.dry_run) {
    // Validated and in OP already: the drives keep holding, nothing else to show.
    result.completed = true;
    result.holding = true;
    result.bus_time_s = static_cast<double>(clock.NowNs() - t0) * 1e-9;
    if (control) control->phase = 4;
    return result;
  }

  // OP with the drives disabled and target = actual.
  if (!reused) {
    INKCELL_RETURN_IF_ERROR(EnterOp(bus, cfg, image, [&](CellImage& im) {
      for (int j = 0; j < kAxes; ++j) {
        im.SetDrive(j, cia402::kCwDisableVoltage, im.Drive(j).position_counts);
      }
      im.SetValve(false);
    }));
    result.bring_up_s = static_cast<double>(clock.NowNs() - t0) * 1e-9;
  }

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
  if (result.completed && options.hold_at_end) {
    // Keep cycling from here (held_bus.h): the drives hold the last sample.
    if (!reused) {
      held->cfg = cfg;
      held->up = *std::move(own_up);
      held->image = std::make_unique<CellImage>(*std::move(own_image));
    }
    const motion::TrajectorySample& last = run->samples.back();
    for (int j = 0; j < kAxes; ++j) {
      held->hold_counts[j] = ToCounts(last.q[j], options.counts_per_rad[j]);
    }
    held->in_op = true;
    held->next_cycle_ns = clock.NowNs() + static_cast<std::int64_t>(cfg.cycle_ns);
    result.holding = true;
  } else {
    if (held != nullptr) {
      held->in_op = false;
      held->dropped = result.completed
                          ? std::string("a dry run left the bus in INIT")
                          : absl::StrCat("the execution stopped: ", result.reason_text);
    }
    if (absl::Status s = bus.RequestState(kAllSlaves, AlState::kInit); !s.ok()) {
      absl::StrAppend(&result.cleanup_error, result.cleanup_error.empty() ? "" : "; ",
                      "returning the bus to INIT: ", s.message());
    }
  }
  result.bus_time_s = static_cast<double>(clock.NowNs() - t0) * 1e-9;
  return result;
}

}  // namespace inkcell::ethercat
