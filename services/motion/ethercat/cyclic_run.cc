#include "services/motion/ethercat/cyclic_run.h"

#include <algorithm>
#include <cmath>
#include <cstddef>

#include "services/motion/ethercat/cia402.h"
#include "services/motion/ethercat/counts.h"

namespace inkcell::ethercat {

CyclicRun::CyclicRun(EthercatBus& bus, const BusConfig& cfg, CellImage& image,
                     const motion::Trajectory& traj, std::int64_t move_samples,
                     const ExecutorOptions& o, ExecutionControl* control, ExecutionResult& result)
    : bus_(bus),
      cfg_(cfg),
      image_(image),
      traj_(traj),
      move_samples_(move_samples),
      o_(o),
      control_(control),
      r_(result),
      clock_(o.clock != nullptr ? *o.clock : DefaultMonotonicClock()) {
  cycle_ns_ = static_cast<std::int64_t>(cfg.cycle_ns);
  const std::size_t rows = traj.samples.size() + static_cast<std::size_t>(o.settle_max_cycles) +
                           static_cast<std::size_t>(o.quick_stop_budget_cycles + o.disable_cycles) +
                           16;
  r_.feedback.reserve(rows);
  r_.wake_ns.reserve(rows + static_cast<std::size_t>(o.enable_timeout_cycles));
  // Touch every page now: a first touch inside the cycle loop is a page fault, and on a busy
  // machine a page fault can wait for the process's memory lock for milliseconds.
  r_.feedback.resize(rows);
  r_.feedback.clear();
  r_.wake_ns.resize(r_.wake_ns.capacity());
  r_.wake_ns.clear();
  fe_window_counts_.fill(0);
  for (int j = 0; j < kAxes; ++j) {
    fe_window_counts_[j] = cfg.Drive(j).following_error_window_counts;
  }
  fe_timeout_cycles_ = std::max<std::int64_t>(
      1, static_cast<std::int64_t>(std::ceil(o.following_error_timeout_ms * 1e-3 / o.cycle_s)));
  for (int j = 0; j < kAxes; ++j) {
    const DriveInputs in = image_.Drive(j);
    actual_[j] = in.position_counts;
    prev_actual_[j] = in.position_counts;
    hold_[j] = in.position_counts;
  }
}

void CyclicRun::Run() {
  phase_ = o_.dry_run ? Phase::kDisable : Phase::kEnable;
  std::int64_t enable_cycles = 0, sample = 0, settle = 0, stop_cycles = 0, bad_in_a_row = 0;
  // A dry run holds the drives disabled in OP for 100 cycles.
  std::int64_t disable = o_.dry_run ? -100 : 0;
  const auto late_ns = static_cast<std::int64_t>(o_.late_threshold_cycles * cycle_ns_);
  const auto overrun_ns = static_cast<std::int64_t>(o_.overrun_stop_cycles * cycle_ns_);
  std::int64_t next = clock_.NowNs();
  if (control_) control_->phase = o_.dry_run ? 3 : 1;
  while (phase_ != Phase::kDone) {
    next += cycle_ns_;
    clock_.SleepUntilNs(next);
    const std::int64_t wake = clock_.NowNs();
    if (r_.wake_ns.size() < r_.wake_ns.capacity()) r_.wake_ns.push_back(wake);  // no realloc
    const std::int64_t lateness = wake - next;
    if (lateness > late_ns) ++r_.late_cycles;
    r_.max_lateness_us = std::max(r_.max_lateness_us, static_cast<double>(lateness) / 1000.0);
    if (lateness > cycle_ns_) next = wake;  // do not burst to catch up
    if (Armed() && lateness > overrun_ns) Stop(StopReason::kCycleOverrun, -1, lateness);
    if (Armed() && control_ && control_->stop.load(std::memory_order_relaxed)) {
      Stop(StopReason::kClientStop, -1, 0);
    }
    LatchHold();

    // ---- outputs for this cycle
    const Phase out_phase = phase_;
    RowPhase row_phase = RowPhase::kRun;
    std::int32_t row_sample = -1;
    bool valve = false;
    switch (out_phase) {
      case Phase::kEnable:
        for (int j = 0; j < kAxes; ++j) {
          const DriveState s = DecodeStatusword(image_.Drive(j).statusword);
          cw_[j] = ControlwordToEnable(s, cw_[j]);
          target_[j] = actual_[j];  // target = actual before and while enabling
        }
        break;
      case Phase::kRun: {
        const motion::TrajectorySample& ts = traj_.samples[static_cast<std::size_t>(sample)];
        for (int j = 0; j < kAxes; ++j) {
          cw_[j] = cia402::kCwEnableOperation;
          target_[j] = ToCounts(ts.q[j], o_.counts_per_rad[j]);
        }
        valve = ts.valve;
        row_phase = sample < move_samples_ ? RowPhase::kMove : RowPhase::kRun;
        row_sample = static_cast<std::int32_t>(sample);
        ++sample;
        ++r_.samples_sent;
        break;
      }
      case Phase::kSettle:
        row_phase = RowPhase::kSettle;  // targets hold the last sample, valve off
        break;
      case Phase::kStop:
        for (int j = 0; j < kAxes; ++j) {
          cw_[j] = cia402::kCwQuickStop;
          target_[j] = hold_[j];
        }
        row_phase = RowPhase::kStop;
        break;
      case Phase::kDisable:
      case Phase::kDone:
        for (int j = 0; j < kAxes; ++j) {
          cw_[j] = cia402::kCwDisableVoltage;
          if (o_.dry_run) target_[j] = actual_[j];
          if (hold_latched_) target_[j] = hold_[j];
        }
        row_phase = RowPhase::kDisable;
        break;
    }
    for (int j = 0; j < kAxes; ++j) image_.SetDrive(j, cw_[j], target_[j]);
    image_.SetValve(valve);

    // ---- exchange and the safety checks
    absl::StatusOr<CycleResult> cr = bus_.Exchange(image_.outputs(), image_.inputs());
    ++r_.cycles;
    std::uint16_t wkc = 0;
    bool good = false;
    const bool received = cr.ok();
    if (!received) {
      if (absl::IsDeadlineExceeded(cr.status())) {
        ++r_.lost_frames;
        if (++bad_in_a_row > o_.wkc_error_tolerance && Armed()) {
          Stop(StopReason::kLostFrame, -1, 0);
        }
      } else {
        if (r_.reason == StopReason::kNone) {
          r_.reason = StopReason::kLinkError;
          link_error_ = cr.status();
          r_.stop_row = static_cast<std::int64_t>(r_.feedback.size());
        }
        phase_ = Phase::kDone;  // nothing can be sent any more
      }
    } else {
      wkc = cr->wkc;
      good = wkc == bus_.ExpectedWkc();
      if (!good) ++r_.wkc_errors;
      bad_in_a_row = good ? 0 : bad_in_a_row + 1;
      const bool al_ok =
          !cr->al_status_read || cr->al_status == static_cast<std::uint16_t>(AlState::kOp);
      if (Armed() && !al_ok) Stop(StopReason::kSlaveLeftOp, -1, cr->al_status);
      if (Armed() && bad_in_a_row > o_.wkc_error_tolerance) {
        Stop(StopReason::kWkcError, -1, wkc);
      }
      const bool tracking = phase_ == Phase::kRun || phase_ == Phase::kSettle;
      for (int j = 0; j < kAxes; ++j) {
        const DriveInputs in = image_.Drive(j);
        prev_actual_[j] = actual_[j];
        actual_[j] = in.position_counts;
        if (!tracking) continue;
        const std::int64_t fe = std::abs(static_cast<std::int64_t>(in.following_error_counts));
        if (fe > r_.max_following_error_counts[j]) {
          r_.max_following_error_counts[j] = fe;
          r_.max_following_error_rad[j] = static_cast<double>(fe) / o_.counts_per_rad[j];
        }
        fe_over_[j] = fe > fe_window_counts_[j] ? fe_over_[j] + 1 : 0;
        const DriveState s = DecodeStatusword(in.statusword);
        // A following error first: the drive's fault reaction to it comes with bit 13 set.
        if ((in.statusword & cia402::kSwFollowingError) || fe_over_[j] >= fe_timeout_cycles_) {
          Stop(StopReason::kFollowingError, j, in.following_error_counts);
        } else if ((in.statusword & cia402::kSwFault) || s != DriveState::kOperationEnabled) {
          Stop(StopReason::kDriveFault, j, in.statusword);
        }
      }
      if (Armed() && image_.Estop()) Stop(StopReason::kEstop, -1, 0);
    }
    LatchHold();

    // ---- record every cycle from the first setpoint on
    if (out_phase != Phase::kEnable && !o_.dry_run && r_.feedback.size() < r_.feedback.capacity()) {
      FeedbackRow& row = r_.feedback.emplace_back();
      row.t = static_cast<double>(r_.feedback.size() - 1) * o_.cycle_s;
      for (int j = 0; j < kAxes; ++j) {
        row.q[j] = actual_[j] / o_.counts_per_rad[j];
        row.target[j] = target_[j] / o_.counts_per_rad[j];
      }
      row.valve = valve && good;
      row.wkc = wkc;
      row.phase = row_phase;
      row.sample = row_sample;
      if (valve) r_.valve_on_s += o_.cycle_s;
    }
    if (control_) {
      control_->cycle.store(r_.cycles, std::memory_order_relaxed);
      control_->sample.store(sample, std::memory_order_relaxed);
    }

    // ---- phase transitions
    switch (phase_) {
      case Phase::kEnable: {
        bool all = good;
        for (int j = 0; j < kAxes; ++j) {
          all &= DecodeStatusword(image_.Drive(j).statusword) == DriveState::kOperationEnabled;
        }
        if (all) {
          phase_ = Phase::kRun;
          if (control_) control_->phase = 2;
        } else if (++enable_cycles > o_.enable_timeout_cycles) {
          enable_failed_ = true;
          Stop(StopReason::kDriveFault, -1, 0);
          LatchHold();
        }
        break;
      }
      case Phase::kRun:
        if (sample >= static_cast<std::int64_t>(traj_.samples.size())) phase_ = Phase::kSettle;
        break;
      case Phase::kSettle: {
        bool done = true;
        for (int j = 0; j < kAxes; ++j) {
          done &=
              std::abs(target_[j] - actual_[j]) <= o_.settle_tolerance_rad * o_.counts_per_rad[j];
        }
        // Holding (a HeldBus): the drives stay enabled at the last sample after the run.
        if (done || ++settle > o_.settle_max_cycles) {
          phase_ = o_.hold_at_end ? Phase::kDone : Phase::kDisable;
        }
        break;
      }
      case Phase::kStop: {
        if (control_) control_->phase = 3;
        ++stop_cycles;
        // Still: every drive out of Operation enabled and not moving (inputs stay valid from a
        // slave that fell back to SAFE-OP; its outputs are then off anyway).
        bool still = received && out_phase == Phase::kStop;
        for (int j = 0; j < kAxes && still; ++j) {
          const DriveState s = DecodeStatusword(image_.Drive(j).statusword);
          still = s != DriveState::kOperationEnabled &&
                  std::abs(static_cast<std::int64_t>(actual_[j]) - prev_actual_[j]) <=
                      o_.stationary_counts;
        }
        if (still) {
          r_.stopped_row = static_cast<std::int64_t>(r_.feedback.size()) - 1;
          r_.stop_confirmed = r_.stopped_row - r_.stop_row <= o_.quick_stop_budget_cycles;
          phase_ = Phase::kDisable;
        } else if (stop_cycles > o_.quick_stop_budget_cycles) {
          phase_ = Phase::kDisable;  // not confirmed: reported in the reason text
        }
        break;
      }
      case Phase::kDisable:
        if (++disable >= o_.disable_cycles) phase_ = Phase::kDone;
        break;
      case Phase::kDone:
        break;
    }
  }
  if (control_) control_->phase = 4;
}

void CyclicRun::Stop(StopReason reason, int axis, std::int64_t value) {
  if (!Armed()) return;
  Trigger(reason, axis, value);
  phase_ = Phase::kStop;
  latch_pending_ = true;
}

void CyclicRun::LatchHold() {
  if (!latch_pending_) return;
  hold_ = actual_;  // the last actual position: no new setpoint after a stop
  hold_latched_ = true;
  latch_pending_ = false;
}

void CyclicRun::Trigger(StopReason reason, int axis, std::int64_t value) {
  if (r_.reason != StopReason::kNone) return;
  r_.reason = reason;
  reason_axis_ = axis;
  reason_value_ = value;
  r_.stop_row = static_cast<std::int64_t>(r_.feedback.size());
}

StopEvent CyclicRun::stop_event() const {
  StopEvent e;
  e.reason = r_.reason;
  e.axis = reason_axis_;
  e.value = reason_value_;
  e.enable_failed = enable_failed_;
  e.link_error = link_error_;
  return e;
}

}  // namespace inkcell::ethercat
