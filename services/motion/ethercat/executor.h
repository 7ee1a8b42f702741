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
//   INKCELL_RETURN_IF_ERROR(WriteFeedbackCsv("feedback.csv", *r));
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "services/motion/core/cell.h"
#include "services/motion/core/trajectory.h"
#include "services/motion/ethercat/bus.h"
#include "services/motion/ethercat/cell_bus.h"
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
  /// With move_to_start: run the trajectory shifted by whole turns of the turntable (q7) to the
  /// turn nearest its actual angle (the same motion of the ball), when that stays within limits.
  bool wrap_turntable = true;
  double move_limit_fraction = 0.25;  ///< move-to-start speed, fraction of vel/acc limits
  int io_slaves = 1;                  ///< I/O slaves after the 7 drives
  int rt_priority = 0;                ///< SCHED_FIFO priority of the calling thread (0 = unchanged)
  /// The cycle's time base (sleeps, lateness, the bring-up's timeouts); nullptr =
  /// CLOCK_MONOTONIC. With the in-process simulator: its VirtualClock (the bus and the master
  /// must run on the same clock).
  Clock* clock = nullptr;

  /// OK or INVALID_ARGUMENT naming the field and its value.
  absl::Status Validate() const;
};

/// Why a run stopped before its end.
enum class StopReason : std::uint8_t {
  kNone,            ///< ran to the end
  kClientStop,      ///< ExecutionControl::stop
  kEstop,           ///< e-stop input of the I/O slave
  kDriveFault,      ///< statusword fault or a drive leaving Operation enabled
  kFollowingError,  ///< statusword bit 13 or |0x60F4| over the window for the timeout
  kWkcError,        ///< working counter differs from the expected value
  kLostFrame,       ///< no reply within the cycle
  kSlaveLeftOp,     ///< a slave's AL state is no longer OP
  kCycleOverrun,    ///< the cycle thread woke up too late
  kLinkError,       ///< the transport failed
};
/// "client stop", "e-stop", "drive fault", ...
const char* StopReasonName(StopReason r);

/// What a feedback row belongs to.
enum class RowPhase : std::uint8_t { kMove, kRun, kSettle, kStop, kDisable };
/// "move", "run", "settle", "stop", "disable".
const char* RowPhaseName(RowPhase p);

/// One recorded cycle.
struct FeedbackRow {
  double t = 0;                        ///< s since the first recorded cycle
  std::array<double, kAxes> q{};       ///< actual positions fed back by the drives, rad
  std::array<double, kAxes> target{};  ///< targets sent this cycle, rad
  bool valve = false;                  ///< valve output sent (and confirmed by the WKC)
  std::uint16_t wkc = 0;               ///< the cycle's working counter (0 = reply lost)
  RowPhase phase = RowPhase::kRun;
  std::int32_t sample = -1;  ///< index into the trajectory given to Execute (−1 otherwise)
};

/// The result of one run (or dry run).
struct ExecutionResult {
  bool completed = false;  ///< the trajectory ran to its end (or the dry run passed)
  bool dry_run = false;
  StopReason reason = StopReason::kNone;
  std::string reason_text;        ///< what happened, naming the slave/axis ("" when completed)
  std::int64_t cycles = 0;        ///< cyclic exchanges in OP (enable through disable)
  std::int64_t samples_sent = 0;  ///< setpoints of the trajectory sent (move + path)
  std::int64_t move_samples = 0;  ///< samples of the prepended move-to-start
  std::int64_t stop_row = -1;     ///< feedback row at which the stop was triggered
  std::int64_t stopped_row = -1;  ///< first row with every axis still and the valve off
  bool stop_confirmed = false;    ///< stopped within quick_stop_budget_cycles
  std::int64_t wkc_errors = 0;
  std::int64_t lost_frames = 0;
  std::int64_t late_cycles = 0;
  double max_lateness_us = 0;
  std::array<double, kAxes> max_following_error_rad{};
  std::array<std::int64_t, kAxes> max_following_error_counts{};
  double valve_on_s = 0;
  std::array<double, kAxes> start_actual_rad{};  ///< actual positions before enabling
  double start_error_rad = 0;                    ///< max |first sample − actual| over axes
  std::uint16_t expected_wkc = 0;
  std::vector<std::string> device_names;  ///< 0x1008 of each drive
  std::vector<FeedbackRow> feedback;
  /// Wake-up times of the cycle thread, ns on ExecutorOptions::clock, one per cycle.
  std::vector<std::int64_t> wake_ns;
  std::string cleanup_error;  ///< set when returning the bus to INIT failed
};

/// Shared with other threads while Execute runs.
struct ExecutionControl {
  std::atomic<bool> stop{false};        ///< request a controlled stop
  std::atomic<std::int64_t> cycle{0};   ///< cycles done
  std::atomic<std::int64_t> sample{0};  ///< samples sent
  std::atomic<int> phase{0};            ///< 0 bring-up, 1 enabling, 2 running, 3 stopping, 4 done
};

/// Checks a trajectory before execution: at least 2 samples, step equal to options.cycle_s
/// (±1 µs), every position within the cell's limits (and the drives' I32 count range), every
/// velocity and acceleration (finite differences) within the cell's limits. INVALID_ARGUMENT
/// naming the axis, the sample, the value and the limit.
absl::Status ValidateTrajectory(const motion::Trajectory& traj, const motion::AxisLimits& limits,
                                const ExecutorOptions& options);

/// A slow joint-space move (quintic, at rest at both ends) from `from` to `to` within
/// options.move_limit_fraction of the velocity and acceleration limits, sampled at the cycle,
/// valve off. At least 2 samples; the last equals `to`.
motion::Trajectory MoveBetween(const std::array<double, kAxes>& from,
                               const std::array<double, kAxes>& to,
                               const motion::AxisLimits& limits, const ExecutorOptions& options);

/// Runs `traj` (see the file comment). Refusals: INVALID_ARGUMENT (limits, cycle) before the bus
/// is touched, FAILED_PRECONDITION when the start is farther than the tolerance from the
/// actual position (without move_to_start) — in both cases no setpoint is sent. Bring-up errors
/// as BringUpToSafeOp. A run that started and stopped returns OK with completed = false and
/// the reason. `control` may be null.
absl::StatusOr<ExecutionResult> Execute(EthercatBus& bus, const motion::Trajectory& traj,
                                        const motion::Cell& cell, const ExecutorOptions& options,
                                        ExecutionControl* control = nullptr);

/// Writes the feedback record (feedback.h, the contract, with its reader): a schema line, the
/// header `t,q1..q7,valve,target_q1..target_q7,wkc,status` (s, rad, 0/1, counts, phase name).
absl::Status WriteFeedbackCsv(const std::string& path, const ExecutionResult& result);

/// Cycle-period statistics of the wake-up times.
struct CycleTiming {
  std::int64_t periods = 0;
  double p50_us = 0, p99_us = 0, max_us = 0;  ///< |period − cycle|, µs
  std::int64_t late_cycles = 0;               ///< wake-ups more than half a cycle after their slot
};
CycleTiming ComputeCycleTiming(const std::vector<std::int64_t>& wake_ns, std::int64_t cycle_ns);

}  // namespace inkcell::ethercat
