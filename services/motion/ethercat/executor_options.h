// The cyclic executor's options (executor.h): the bus cycle, the drives' counts per radian, the
// safety thresholds (following error, quick-stop budget, working counter, lateness) and the
// run's modes (dry run, move to start, turntable wrap). A plain struct with in-class defaults and
// a Validate(). Units: s, rad, counts, cycles of the bus, ms where the drive's object is in ms.
//
//   ExecutorOptions opt;                 // 1 ms cycle, 2^20 counts/rev, 30 mrad window
//   opt.move_to_start = true;
//   INKCELL_RETURN_IF_ERROR(opt.Validate());
#pragma once

#include <array>
#include <cstdint>

#include "absl/status/status.h"
#include "services/motion/core/axes.h"
#include "services/motion/ethercat/clock.h"

namespace inkcell::ethercat {

/// Number of axes the executor drives: the cell's (q1..q6 and the turntable q7).
inline constexpr int kAxes = motion::kAxes;
/// 2^20 counts per revolution, in counts per radian.
inline constexpr double kDefaultCountsPerRad = 1048576.0 / 6.283185307179586;

struct ExecutorOptions {
  double cycle_s = 0.001;              ///< bus cycle, s; must equal the trajectory's step
  double start_tolerance_rad = 0.002;  ///< |first sample − actual| allowed per axis, rad
  std::array<double, kAxes> counts_per_rad = {
      kDefaultCountsPerRad, kDefaultCountsPerRad, kDefaultCountsPerRad, kDefaultCountsPerRad,
      kDefaultCountsPerRad, kDefaultCountsPerRad, kDefaultCountsPerRad};
  double following_error_window_rad = 0.03;  ///< 0x6065 and the master's own check, rad
  int following_error_timeout_ms = 10;       ///< 0x6066 and the master's own check, ms
  std::int16_t quick_stop_option = 2;        ///< 0x605A
  int quick_stop_budget_cycles = 10;         ///< cycles from a stop to all axes still and valve off
  int wkc_error_tolerance = 0;               ///< consecutive bad cycles (WKC, lost reply) tolerated
  double late_threshold_cycles = 0.5;        ///< a wake-up later than this counts as a late cycle
  double overrun_stop_cycles = 50;           ///< a wake-up this late stops (own cycle watchdog)
  /// Reply timeout of a cycle, fraction of the cycle.
  double reply_timeout_cycles = 0.9;
  int enable_timeout_cycles = 1000;      ///< drives must reach Operation enabled within this
  int settle_max_cycles = 300;           ///< after the last sample, wait at most this for the end
  double settle_tolerance_rad = 0.0005;  ///< ... until every |target − actual| is below this
  int stationary_counts = 20;  ///< |Δactual| per cycle at or below which an axis is still
  int disable_cycles = 3;      ///< cycles of "disable voltage" before leaving
  bool dry_run = false;        ///< validate and reach OP, never enable the drives
  bool move_to_start = false;  ///< prepend a slow joint move from the actual position
  /// A completed run ends in OP with the drives enabled at its last sample, not disabled (the
  /// caller keeps the bus cycling: held_bus.h). Execute sets it when given a HeldBus.
  bool hold_at_end = false;
  /// With move_to_start: run the trajectory shifted by whole turns of the turntable (q7) to the
  /// turn nearest its actual angle (the same motion of the ball), when that stays within limits.
  bool wrap_turntable = true;
  double move_limit_fraction = 0.25;  ///< move-to-start speed, fraction of vel/acc/jerk limits
  int io_slaves = 1;                  ///< I/O slaves after the 7 drives
  int rt_priority = 0;                ///< SCHED_FIFO priority of the calling thread (0 = unchanged)
  /// The cycle's time base (sleeps, lateness, the bring-up's timeouts); nullptr =
  /// CLOCK_MONOTONIC. With the in-process simulator: its VirtualClock (the bus and the master
  /// must run on the same clock).
  Clock* clock = nullptr;

  /// OK or INVALID_ARGUMENT naming the field and its value.
  absl::Status Validate() const;
};

}  // namespace inkcell::ethercat
