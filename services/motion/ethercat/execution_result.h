// What one run of the cyclic executor returns: why it stopped (StopReason), the record of every
// cycle (FeedbackRow, rad and s) and the counters of the run (ExecutionResult). Plain types and
// their names; written by the executor (executor.h), stored by the execution layer's feedback
// contract (services/motion/execution/feedback.h), so both include this header and neither the
// other.
//
//   ExecutionResult r = ...;                        // from Execute()
//   if (!r.completed) std::cerr << StopReasonName(r.reason) << ": " << r.reason_text;
//   for (const FeedbackRow& row : r.feedback) std::cout << RowPhaseName(row.phase) << "\n";
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "services/motion/core/axes.h"

namespace inkcell::ethercat {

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
  double t = 0;                                ///< s since the first recorded cycle
  std::array<double, motion::kAxes> q{};       ///< actual positions fed back by the drives, rad
  std::array<double, motion::kAxes> target{};  ///< targets sent this cycle, rad
  bool valve = false;                          ///< valve output sent (and confirmed by the WKC)
  std::uint16_t wkc = 0;                       ///< the cycle's working counter (0 = reply lost)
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
  std::array<double, motion::kAxes> max_following_error_rad{};
  std::array<std::int64_t, motion::kAxes> max_following_error_counts{};
  double valve_on_s = 0;
  std::array<double, motion::kAxes> start_actual_rad{};  ///< actual positions before enabling
  double start_error_rad = 0;  ///< max |first sample − actual| over axes
  std::uint16_t expected_wkc = 0;
  std::vector<std::string> device_names;  ///< 0x1008 of each drive
  std::vector<FeedbackRow> feedback;
  /// Wake-up times of the cycle thread, ns on ExecutorOptions::clock, one per cycle.
  std::vector<std::int64_t> wake_ns;
  std::string cleanup_error;  ///< set when returning the bus to INIT failed
  /// Time of the whole Execute on the options' clock (bring-up, move to start, trajectory,
  /// settle, stop), s.
  double bus_time_s = 0;
  /// This run brought the bus up (scan to OP), and how long that took on the options' clock;
  /// false and 0 when it found the bus held in OP (held_bus.h).
  bool brought_up = false;
  double bring_up_s = 0;
  /// Why a held bus had to be brought up again (it left OP: HeldBus::dropped); "" otherwise.
  std::string bring_up_reason;
  /// The run ended with the bus held in OP, the drives enabled at its last sample.
  bool holding = false;
};

}  // namespace inkcell::ethercat
