// The execution session: runs trajectories on one open bus, one at a time, with the rules every
// caller shares — a second execution while one runs is refused (FAILED_PRECONDITION), an
// operation id goes through the ledger before anything moves (when there is one), progress is
// reported through a callback on a thread of the session's, Stop() or the caller's control stops
// the motion (quick stop, valve off), and the feedback of a recorded operation is kept beside its
// record. The bus stays in OP between runs (SessionOptions::keep_bus_up): the first run brings
// it up, a completed run leaves the drives enabled holding its last sample, and only a fault or
// a bus that left OP makes the next run bring it up again (BusState says which, on_bus_event
// tells the log). No gRPC: the motion daemon and `inkcell execute` both use it.
//
//   ExecutionSession session(*bus, cell, options, ledger.get());   // ledger may be null
//   ethercat::ExecutionControl control;                             // control.stop to stop
//   absl::StatusOr<ExecutionOutcome> out = session.Run(
//       {.operation_id = "op-17", .trajectory_id = "T-3fa2", .move_to_start = true}, traj,
//       &control, [](const ExecutionProgress& p) { std::printf("%.1f s\n", p.t_s); });
//   // from another thread: session.Stop("operator pressed stop");
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "services/motion/core/cell.h"
#include "services/motion/core/trajectory.h"
#include "services/motion/ethercat/executor.h"
#include "services/motion/ethercat/held_bus.h"
#include "services/motion/ethercat/master.h"
#include "services/motion/execution/execution_bus.h"
#include "services/motion/execution/operation_ledger.h"

namespace inkcell::motion_exec {

struct SessionOptions {
  double cycle_ms = 1.0;           ///< bus cycle, ms; must equal the trajectory's step
  double progress_period_s = 0.2;  ///< progress callbacks at most this often, s
  /// SCHED_FIFO priority of the bus cycle thread (0 = normal scheduling; needs root). Not used on
  /// virtual time (the in-process simulator), where the cycle thread never sleeps.
  int rt_priority = 0;
  TolerancePolicy tolerance;
  /// Keep the bus in OP between executions (ethercat/held_bus.h): brought up by the first run,
  /// then held — on a wall-clock bus by a hold thread cycling it with the drives enabled at the
  /// last run's end; on virtual time no time passes between runs, so nothing needs to cycle —
  /// and brought up again only after a fault or when it left OP. False: every run brings the
  /// bus up and leaves it in INIT.
  bool keep_bus_up = true;
  /// Told (from the thread that noticed) when the bus left OP between runs and when a run
  /// brought it up again, with why: for the program's log. May be empty.
  std::function<void(const std::string&)> on_bus_event = {};
  double start_tolerance_rad = 0.002;        ///< |first sample − actual| allowed per axis, rad
  double following_error_window_rad = 0.03;  ///< per axis, rad (0x6065 and the master's check)
  /// INVALID_ARGUMENT naming the field: cycle_ms outside 0.125–100, progress_period_s outside
  /// 0.01–10, rt_priority outside 0–99, the tolerance policy's and the executor's checks.
  absl::Status Validate() const;
  /// The executor's options for one run (the bus's clock is set by the session).
  ethercat::ExecutorOptions ExecutorOptions() const;
};

struct ExecutionRequest {
  std::string operation_id = {};  ///< required when the session has a ledger and this is no dry run
  std::string trajectory_id = {};  ///< recorded in the ledger
  bool dry_run = false;            ///< validate and bring the bus to OP, never enable the drives
  bool move_to_start = false;      ///< first a slow move from the actual position to the start
};

/// What a running execution reports (from the session's progress thread).
struct ExecutionProgress {
  int phase = 0;  ///< 0 bring-up, 1 enabling, 2 running, 3 stopping (ExecutionControl::phase)
  std::int64_t samples_sent = 0;
  std::int64_t cycles = 0;
  double t_s = 0;         ///< samples sent × cycle, s
  double duration_s = 0;  ///< the trajectory's length, s
};
using ProgressFn = std::function<void(const ExecutionProgress&)>;

struct ExecutionOutcome {
  ethercat::ExecutionResult result;
  /// The recorded feedback (ledger, not a dry run); empty when not written.
  std::string feedback_csv_path = {};
  /// Why it stopped before its end, with the Stop() reason in front when that stopped it;
  /// empty when it completed.
  std::string stop_reason = {};
};

/// What the last execution left the bus in.
struct BusState {
  bool operational = false;
  std::uint16_t expected_wkc = 0;
  bool estop_pressed = false;
  std::string last_error = {};
  /// Held in OP between runs, the drives enabled at the last run's end (keep_bus_up).
  bool holding = false;
  std::int64_t bring_ups = 0;  ///< bring-ups (scan to OP) since the session started
  /// Why the bus was last brought up again or dropped out of OP, e.g. "hold: e-stop"; "" never.
  std::string last_drop = {};
};

class ExecutionSession {
 public:
  /// `bus`, `cell` and `ledger` (may be null: nothing recorded) outlive the session. `options`
  /// must be valid (Validate).
  ExecutionSession(ExecutionBus& bus, const motion::Cell& cell, SessionOptions options,
                   OperationLedger* ledger);
  /// Stops a running execution and waits for it: drives must not be left enabled.
  ~ExecutionSession();
  ExecutionSession(const ExecutionSession&) = delete;
  ExecutionSession& operator=(const ExecutionSession&) = delete;

  /// Runs `traj`. FAILED_PRECONDITION while another execution runs ("another execution is
  /// running; wait or Stop it"), except that a run already asked to stop (Stop(), or its
  /// caller's control: a client gone away) is waited for up to kStoppingRunWait first (a job
  /// service restarted after a crash sends the next ball while the last one still quick-stops);
  /// with a ledger: INVALID_ARGUMENT for a bad operation id and
  /// ALREADY_EXISTS for one already used; the executor's refusals (nothing moved; recorded as
  /// "refused"). OK with result.completed = false for a run that started and stopped.
  /// `control` (may be null) lets the caller stop its own run; `on_progress` may be empty.
  absl::StatusOr<ExecutionOutcome> Run(const ExecutionRequest& request,
                                       const motion::Trajectory& traj,
                                       ethercat::ExecutionControl* control,
                                       const ProgressFn& on_progress);

  /// Stops the running execution, if any (`reason` goes in front of its stop reason). Returns
  /// whether one was running.
  bool Stop(absl::string_view reason);
  /// How long Run waits for a run that is stopping (a quick stop takes well under a second).
  static constexpr std::chrono::seconds kStoppingRunWait{5};
  bool busy() const;
  BusState state() const;

 private:
  absl::StatusOr<ExecutionOutcome> RunLocked(const ExecutionRequest& request,
                                             const motion::Trajectory& traj,
                                             ethercat::ExecutionControl& control,
                                             const ProgressFn& on_progress);

  // The hold thread (wall-clock bus only): cycles held_ until StopHold().
  void StartHold();
  void StopHold();
  void Event(const std::string& text);

  ExecutionBus& bus_;
  const motion::Cell& cell_;
  const SessionOptions options_;
  OperationLedger* const ledger_;

  // The bus between runs; used by one thread at a time: Run, or the hold thread between runs.
  std::unique_ptr<ethercat::Master> master_;
  ethercat::HeldBus held_;
  std::thread hold_thread_;
  std::atomic<bool> hold_stop_{false};

  mutable std::mutex mu_;
  std::condition_variable idle_cv_;
  bool busy_ = false;
  ethercat::ExecutionControl* control_ = nullptr;  // the running execution's, under mu_
  std::string stop_reason_;
  BusState state_;
};

}  // namespace inkcell::motion_exec
