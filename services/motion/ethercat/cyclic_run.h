// The executor's cyclic loop (executor.h), after the bus is in OP with the drives disabled: one
// exchange per bus cycle with absolute-time sleeps on the options' clock. Phases: enable (every
// drive to Operation enabled, target = actual), run (one trajectory sample per cycle, the valve
// as the sample says), settle (hold the last sample until every |target − actual| is within
// settle_tolerance_rad), stop (quick stop, hold the last actual position, valve off) and
// disable. Every cycle checks the lateness, a stop request, the reply, the working counter,
// the AL status, each drive's statusword and following error and the e-stop; the first failure
// is the stop's reason. Every buffer the loop writes (feedback rows, wake-up times) is sized and
// touched before the first cycle: no allocation or first-touch page fault inside the loop.
//
//   CyclicRun loop(bus, cfg, image, traj, move_samples, opt, &control, result);
//   loop.Run();                                   // fills result's counters and feedback
//   std::string text = StopText(bus, loop.stop_event(), result.stop_confirmed, ...);
#pragma once

#include <array>
#include <cstdint>

#include "absl/status/status.h"
#include "services/motion/core/trajectory.h"
#include "services/motion/ethercat/bus.h"
#include "services/motion/ethercat/cell_bus.h"
#include "services/motion/ethercat/clock.h"
#include "services/motion/ethercat/execution_control.h"
#include "services/motion/ethercat/execution_result.h"
#include "services/motion/ethercat/executor_options.h"
#include "services/motion/ethercat/stop_text.h"

namespace inkcell::ethercat {

/// Everything the cyclic loop touches, allocated before it starts. The references must outlive
/// the object; `control` may be null.
class CyclicRun {
 public:
  /// `traj` is the validated trajectory to run, its first `move_samples` the move to start.
  CyclicRun(EthercatBus& bus, const BusConfig& cfg, CellImage& image,
            const motion::Trajectory& traj, std::int64_t move_samples, const ExecutorOptions& o,
            ExecutionControl* control, ExecutionResult& result);

  /// Runs from enabling (or, dry run, from holding the drives disabled for 100 cycles) to the
  /// end of disabling; fills the result's counters, stop rows and feedback.
  void Run();

  /// Why the loop stopped (reason kNone: it ran to the end), for StopText.
  StopEvent stop_event() const;

 private:
  enum class Phase { kEnable, kRun, kSettle, kStop, kDisable, kDone };

  bool Armed() const {
    return phase_ == Phase::kEnable || phase_ == Phase::kRun || phase_ == Phase::kSettle;
  }
  // Enters the stop phase (first reason wins); the hold position is latched by LatchHold().
  void Stop(StopReason reason, int axis, std::int64_t value);
  void LatchHold();
  // Records the first reason only; `axis` is the 0-based drive or −1, `value` the evidence.
  void Trigger(StopReason reason, int axis, std::int64_t value);

  EthercatBus& bus_;
  const BusConfig& cfg_;
  CellImage& image_;
  const motion::Trajectory& traj_;
  std::int64_t move_samples_;
  const ExecutorOptions& o_;
  ExecutionControl* control_;
  ExecutionResult& r_;
  Clock& clock_;
  std::int64_t cycle_ns_ = 0;
  std::array<std::uint16_t, kAxes> cw_{};
  std::array<std::int32_t, kAxes> target_{}, actual_{}, prev_actual_{}, hold_{};
  std::array<std::int64_t, kAxes> fe_over_{};
  std::array<std::uint32_t, kAxes> fe_window_counts_{};
  std::int64_t fe_timeout_cycles_ = 1;
  Phase phase_ = Phase::kEnable;
  bool latch_pending_ = false, hold_latched_ = false;
  int reason_axis_ = -1;
  std::int64_t reason_value_ = 0;
  bool enable_failed_ = false;
  absl::Status link_error_;
};

}  // namespace inkcell::ethercat
