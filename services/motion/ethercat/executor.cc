#include "services/motion/ethercat/executor.h"

#include <sched.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/file_util.h"
#include "common/status_macros.h"
#include "services/motion/ethercat/cia402.h"
#include "services/motion/ethercat/sdo_client.h"

namespace inkcell::ethercat {

namespace {

constexpr double kI32Max = 2147483647.0;

std::int32_t ToCounts(double rad, double counts_per_rad) {
  const double c = std::round(rad * counts_per_rad);
  return static_cast<std::int32_t>(std::clamp(c, -kI32Max, kI32Max));
}

enum class Phase { kEnable, kRun, kSettle, kStop, kDisable, kDone };

}  // namespace

const char* StopReasonName(StopReason r) {
  switch (r) {
    case StopReason::kNone:
      return "completed";
    case StopReason::kClientStop:
      return "client stop";
    case StopReason::kEstop:
      return "e-stop";
    case StopReason::kDriveFault:
      return "drive fault";
    case StopReason::kFollowingError:
      return "following error";
    case StopReason::kWkcError:
      return "working counter error";
    case StopReason::kLostFrame:
      return "lost frame";
    case StopReason::kSlaveLeftOp:
      return "slave left OP";
    case StopReason::kCycleOverrun:
      return "cycle overrun";
    case StopReason::kLinkError:
      return "link error";
  }
  return "unknown";
}

const char* RowPhaseName(RowPhase p) {
  switch (p) {
    case RowPhase::kMove:
      return "move";
    case RowPhase::kRun:
      return "run";
    case RowPhase::kSettle:
      return "settle";
    case RowPhase::kStop:
      return "stop";
    case RowPhase::kDisable:
      return "disable";
  }
  return "unknown";
}

absl::Status ExecutorOptions::Validate() const {
  auto bad = [](absl::string_view field, double v, absl::string_view why) {
    return absl::InvalidArgumentError(absl::StrCat("executor.", field, ": ", v, " ", why));
  };
  if (!(cycle_s >= 1e-4 && cycle_s <= 0.1))
    return bad("cycle_s", cycle_s, "is outside [1e-4, 0.1] s");
  if (!(start_tolerance_rad > 0 && start_tolerance_rad < 1)) {
    return bad("start_tolerance_rad", start_tolerance_rad, "is outside (0, 1) rad");
  }
  for (int i = 0; i < kAxes; ++i) {
    if (!(counts_per_rad[i] > 0 && std::isfinite(counts_per_rad[i]))) {
      return bad(absl::StrCat("counts_per_rad[", i, "]"), counts_per_rad[i], "must be positive");
    }
    const double w = following_error_window_rad * counts_per_rad[i];
    if (!(w >= 1 && w < 4294967295.0)) {
      return bad("following_error_window_rad", following_error_window_rad,
                 absl::StrCat("gives ", w, " counts on q", i + 1,
                              ", outside [1, 0xFFFFFFFF) (0xFFFFFFFF disables the check)"));
    }
  }
  if (following_error_timeout_ms < 1 || following_error_timeout_ms > 65535) {
    return bad("following_error_timeout_ms", following_error_timeout_ms, "is outside [1, 65535]");
  }
  if (quick_stop_budget_cycles < 1 || quick_stop_budget_cycles > 1000) {
    return bad("quick_stop_budget_cycles", quick_stop_budget_cycles, "is outside [1, 1000]");
  }
  if (wkc_error_tolerance < 0 || wkc_error_tolerance > 100) {
    return bad("wkc_error_tolerance", wkc_error_tolerance, "is outside [0, 100]");
  }
  if (!(late_threshold_cycles > 0) || !(overrun_stop_cycles > late_threshold_cycles)) {
    return bad("overrun_stop_cycles", overrun_stop_cycles,
               "must exceed late_threshold_cycles, which must be positive");
  }
  if (!(reply_timeout_cycles > 0 && reply_timeout_cycles < overrun_stop_cycles)) {
    return bad("reply_timeout_cycles", reply_timeout_cycles,
               absl::StrCat("is outside (0, overrun_stop_cycles = ", overrun_stop_cycles, ")"));
  }
  if (enable_timeout_cycles < 1) return bad("enable_timeout_cycles", enable_timeout_cycles, "< 1");
  if (settle_max_cycles < 0) return bad("settle_max_cycles", settle_max_cycles, "< 0");
  if (!(settle_tolerance_rad > 0)) return bad("settle_tolerance_rad", settle_tolerance_rad, "<= 0");
  if (stationary_counts < 0) return bad("stationary_counts", stationary_counts, "< 0");
  if (disable_cycles < 1) return bad("disable_cycles", disable_cycles, "< 1");
  if (!(move_limit_fraction > 0 && move_limit_fraction <= 1)) {
    return bad("move_limit_fraction", move_limit_fraction, "is outside (0, 1]");
  }
  if (io_slaves < 1 || io_slaves > 8) return bad("io_slaves", io_slaves, "is outside [1, 8]");
  if (rt_priority < 0 || rt_priority > 99)
    return bad("rt_priority", rt_priority, "is outside [0, 99]");
  return absl::OkStatus();
}

absl::Status ValidateTrajectory(const motion::Trajectory& traj, const motion::AxisLimits& limits,
                                const ExecutorOptions& options) {
  const auto& s = traj.samples;
  if (s.size() < 2) {
    return absl::InvalidArgumentError(
        absl::StrCat("trajectory: ", s.size(), " samples, at least 2 are needed"));
  }
  if (std::abs(traj.cycle_s - options.cycle_s) > 1e-6) {
    return absl::InvalidArgumentError(
        absl::StrFormat("trajectory: step %.6f s differs from the bus cycle %.6f s", traj.cycle_s,
                        options.cycle_s));
  }
  const double dt = options.cycle_s;
  // Slack for the 9-decimal rounding of traj.csv.
  const double vel_slack = 2e-9 / dt, acc_slack = 4e-9 / (dt * dt);
  for (std::size_t k = 0; k < s.size(); ++k) {
    if (std::abs(s[k].t - k * dt) > 1e-6) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "trajectory: sample %d at t = %.6f s, expected %.6f s (one sample per bus cycle)", k,
          s[k].t, k * dt));
    }
    for (int j = 0; j < kAxes; ++j) {
      const double q = s[k].q[j];
      if (!std::isfinite(q) || q < limits.pos_min[j] || q > limits.pos_max[j]) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "trajectory: q%d = %.6f rad at sample %d (t = %.3f s) is outside the position "
            "limits [%.6f, %.6f] rad",
            j + 1, q, k, s[k].t, limits.pos_min[j], limits.pos_max[j]));
      }
      if (std::abs(q * options.counts_per_rad[j]) > kI32Max) {
        return absl::InvalidArgumentError(
            absl::StrFormat("trajectory: q%d = %.6f rad at sample %d is beyond the drive's "
                            "32-bit position range",
                            j + 1, q, k));
      }
      if (k >= 1) {
        const double v = std::abs(q - s[k - 1].q[j]) / dt;
        if (v > limits.vel[j] + vel_slack) {
          return absl::InvalidArgumentError(absl::StrFormat(
              "trajectory: q%d velocity %.4f rad/s between samples %d and %d (t = %.3f s) "
              "exceeds the limit %.4f rad/s",
              j + 1, v, k - 1, k, s[k].t, limits.vel[j]));
        }
      }
      if (k >= 2) {
        const double a = std::abs(q - 2 * s[k - 1].q[j] + s[k - 2].q[j]) / (dt * dt);
        if (a > limits.acc[j] + acc_slack) {
          return absl::InvalidArgumentError(absl::StrFormat(
              "trajectory: q%d acceleration %.3f rad/s² at sample %d (t = %.3f s) exceeds the "
              "limit %.3f rad/s²",
              j + 1, a, k - 1, s[k - 1].t, limits.acc[j]));
        }
      }
    }
  }
  return absl::OkStatus();
}

motion::Trajectory MoveBetween(const std::array<double, kAxes>& from,
                               const std::array<double, kAxes>& to,
                               const motion::AxisLimits& limits, const ExecutorOptions& options) {
  // Quintic 10u³ − 15u⁴ + 6u⁵: peak velocity 1.875 d/T, peak acceleration 5.7735 d/T².
  double T = 0.05;
  for (int j = 0; j < kAxes; ++j) {
    const double d = std::abs(to[j] - from[j]);
    const double f = options.move_limit_fraction;
    T = std::max({T, 1.875 * d / (f * limits.vel[j]), std::sqrt(5.7735 * d / (f * limits.acc[j]))});
  }
  const auto n = static_cast<std::size_t>(std::ceil(T / options.cycle_s)) + 1;
  motion::Trajectory m;
  m.cycle_s = options.cycle_s;
  m.samples.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const double u = static_cast<double>(k) / static_cast<double>(n - 1);
    const double h = u * u * u * (10 - 15 * u + 6 * u * u);
    m.samples[k].t = k * options.cycle_s;
    for (int j = 0; j < kAxes; ++j) m.samples[k].q[j] = from[j] + (to[j] - from[j]) * h;
  }
  m.samples.back().q = to;
  return m;
}

CycleTiming ComputeCycleTiming(const std::vector<std::int64_t>& wake_ns, std::int64_t cycle_ns) {
  CycleTiming t;
  if (wake_ns.size() < 2) return t;
  std::vector<double> dev;
  dev.reserve(wake_ns.size() - 1);
  for (std::size_t i = 1; i < wake_ns.size(); ++i) {
    const std::int64_t p = wake_ns[i] - wake_ns[i - 1];
    dev.push_back(std::abs(static_cast<double>(p - cycle_ns)) / 1000.0);
    if (p > cycle_ns + cycle_ns / 2) ++t.late_cycles;
  }
  t.periods = static_cast<std::int64_t>(dev.size());
  std::sort(dev.begin(), dev.end());
  auto pct = [&](double q) {
    return dev[std::min(dev.size() - 1, static_cast<std::size_t>(q * (dev.size() - 1) + 0.5))];
  };
  t.p50_us = pct(0.50);
  t.p99_us = pct(0.99);
  t.max_us = dev.back();
  return t;
}

namespace {

BusConfig MakeBusConfig(const motion::Cell& cell, const ExecutorOptions& o) {
  BusConfig cfg;
  cfg.drives = kAxes;
  cfg.io_slaves = o.io_slaves;
  cfg.cycle_ns = static_cast<std::uint32_t>(std::llround(o.cycle_s * 1e9));
  cfg.clock = o.clock;
  for (int j = 0; j < kAxes; ++j) {
    DriveSettings d;
    d.axis_name = absl::StrCat("q", j + 1);
    d.following_error_window_counts = static_cast<std::uint32_t>(
        std::llround(o.following_error_window_rad * o.counts_per_rad[j]));
    d.following_error_timeout_ms = static_cast<std::uint16_t>(o.following_error_timeout_ms);
    d.quick_stop_option = o.quick_stop_option;
    // Software limits 1 % beyond the cell's limits: the trajectory check is the primary one.
    const double margin = 0.01 * (cell.limits.pos_max[j] - cell.limits.pos_min[j]);
    d.min_position_counts = ToCounts(cell.limits.pos_min[j] - margin, o.counts_per_rad[j]);
    d.max_position_counts = ToCounts(cell.limits.pos_max[j] + margin, o.counts_per_rad[j]);
    cfg.drive_settings.push_back(d);
  }
  return cfg;
}

// Everything the cyclic loop touches, allocated before it starts.
class CyclicRun {
 public:
  CyclicRun(EthercatBus& bus, const BusConfig& cfg, CellImage& image,
            const motion::Trajectory& traj, std::int64_t move_samples, const ExecutorOptions& o,
            ExecutionControl* control, ExecutionResult& result)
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
    const std::size_t rows =
        traj.samples.size() + static_cast<std::size_t>(o.settle_max_cycles) +
        static_cast<std::size_t>(o.quick_stop_budget_cycles + o.disable_cycles) + 16;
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

  void Run() {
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
          r_.max_following_error_counts[j] = std::max(r_.max_following_error_counts[j], fe);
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
      if (out_phase != Phase::kEnable && !o_.dry_run &&
          r_.feedback.size() < r_.feedback.capacity()) {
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
          if (done || ++settle > o_.settle_max_cycles) phase_ = Phase::kDisable;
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

  bool Armed() const {
    return phase_ == Phase::kEnable || phase_ == Phase::kRun || phase_ == Phase::kSettle;
  }
  // Enters the stop phase (first reason wins); the hold position is latched by LatchHold().
  void Stop(StopReason reason, int axis, std::int64_t value) {
    if (!Armed()) return;
    Trigger(reason, axis, value);
    phase_ = Phase::kStop;
    latch_pending_ = true;
  }
  void LatchHold() {
    if (!latch_pending_) return;
    hold_ = actual_;  // the last actual position: no new setpoint after a stop
    hold_latched_ = true;
    latch_pending_ = false;
  }

  // Records the first reason only; `axis` is the 0-based drive or −1, `value` the evidence.
  void Trigger(StopReason reason, int axis, std::int64_t value) {
    if (r_.reason != StopReason::kNone) return;
    r_.reason = reason;
    reason_axis_ = axis;
    reason_value_ = value;
    r_.stop_row = static_cast<std::int64_t>(r_.feedback.size());
  }

  int reason_axis() const { return reason_axis_; }
  std::int64_t reason_value() const { return reason_value_; }
  bool enable_failed() const { return enable_failed_; }
  const absl::Status& link_error() const { return link_error_; }

 private:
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

// Reads the actual positions in SAFE-OP (inputs are valid, outputs are not applied).
absl::Status ReadActualInSafeOp(EthercatBus& bus, const BusConfig& cfg, CellImage& image,
                                std::array<std::int32_t, kAxes>& actual) {
  const std::uint16_t want = static_cast<std::uint16_t>(cfg.drives + cfg.io_slaves);
  int good = 0;
  Clock& clock = cfg.clock != nullptr ? *cfg.clock : DefaultMonotonicClock();
  std::int64_t next = clock.NowNs();
  for (int i = 0; i < 50 && good < 3; ++i) {
    next += cfg.cycle_ns;
    clock.SleepUntilNs(next);
    std::fill(image.outputs().begin(), image.outputs().end(), 0);
    absl::StatusOr<CycleResult> r = bus.Exchange(image.outputs(), image.inputs());
    if (!r.ok()) {
      if (absl::IsDeadlineExceeded(r.status())) continue;
      return r.status();
    }
    if (r->wkc == want) ++good;
  }
  if (good < 3) {
    return absl::UnavailableError(absl::StrCat(
        "could not read the actual positions in SAFE-OP: no exchange with working counter ", want,
        " (inputs of every slave)"));
  }
  for (int j = 0; j < kAxes; ++j) actual[j] = image.Drive(j).position_counts;
  return absl::OkStatus();
}

}  // namespace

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
  CellImage image(cfg, up.layout);

  // Start check against the actual positions, before any setpoint is applied.
  std::array<std::int32_t, kAxes> actual{};
  INKCELL_RETURN_IF_ERROR(ReadActualInSafeOp(bus, cfg, image, actual));
  std::array<double, kAxes> actual_rad{};
  for (int j = 0; j < kAxes; ++j) actual_rad[j] = actual[j] / options.counts_per_rad[j];
  // The turntable turns without end: the same motion one or more full turns away is the same
  // motion. With move-to-start, run it at the turn nearest to where the table stands, instead
  // of unwinding the table first (the previous ball may have left it many turns away).
  const motion::Trajectory* src = &traj;
  motion::Trajectory wrapped;
  if (options.move_to_start && options.wrap_turntable) {
    constexpr int kTable = kAxes - 1;
    constexpr double kTurn = 6.283185307179586;
    const double k = std::round((actual_rad[kTable] - traj.samples.front().q[kTable]) / kTurn);
    if (k != 0) {
      wrapped = traj;
      for (motion::TrajectorySample& smp : wrapped.samples) smp.q[kTable] += k * kTurn;
      if (ValidateTrajectory(wrapped, cell.limits, options).ok()) src = &wrapped;
    }
  }
  double worst = 0;
  int worst_axis = 0;
  for (int j = 0; j < kAxes; ++j) {
    const double e = std::abs(src->samples.front().q[j] - actual_rad[j]);
    if (e > worst) {
      worst = e;
      worst_axis = j;
    }
  }
  result.start_actual_rad = actual_rad;
  result.start_error_rad = worst;
  const motion::Trajectory* run = src;
  motion::Trajectory combined;
  if (worst > options.start_tolerance_rad) {
    if (!options.move_to_start) {
      (void)bus.RequestState(kAllSlaves, AlState::kInit);
      return absl::FailedPreconditionError(absl::StrFormat(
          "trajectory start is %.4f rad from the actual position on q%d (first sample %.4f rad, "
          "actual %.4f rad; tolerance %.4f rad): refused before any motion (use "
          "--move-to-start)",
          worst, worst_axis + 1, src->samples.front().q[worst_axis], actual_rad[worst_axis],
          options.start_tolerance_rad));
    }
    combined = MoveBetween(actual_rad, src->samples.front().q, cell.limits, options);
    result.move_samples = static_cast<std::int64_t>(combined.samples.size());
    for (const motion::TrajectorySample& s : src->samples) {
      combined.samples.push_back(s);
      combined.samples.back().t = (combined.samples.size() - 1) * options.cycle_s;
    }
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
  const int axis = loop.reason_axis();
  switch (result.reason) {
    case StopReason::kNone:
      result.completed = true;
      break;
    case StopReason::kDriveFault: {
      if (loop.enable_failed()) {
        result.reason_text = absl::StrCat("drives did not reach Operation enabled within ",
                                          options.enable_timeout_cycles, " cycles");
        break;
      }
      std::string code;
      if (axis >= 0) {
        absl::StatusOr<std::vector<std::uint8_t>> e = bus.SdoUpload(axis, obj::kErrorCode, 0);
        code = e.ok() && e->size() >= 2
                   ? absl::StrFormat(", error code 0x603F = 0x%04x", GetU16(e->data()))
                   : absl::StrCat(", error code unreadable: ", e.status().message());
      }
      const auto sw = static_cast<std::uint16_t>(loop.reason_value());
      result.reason_text = absl::StrFormat(
          "drive q%d (%s) left Operation enabled: statusword 0x%04x (%s%s)%s", axis + 1,
          SlaveName(axis, up.slaves[axis].station), sw, DriveStateName(DecodeStatusword(sw)),
          StatuswordFaults(sw).empty() ? "" : absl::StrCat(", ", StatuswordFaults(sw)), code);
      break;
    }
    case StopReason::kFollowingError:
      result.reason_text = absl::StrFormat(
          "following error on q%d (%s): %d counts (%.5f rad), window %u counts for %d ms", axis + 1,
          SlaveName(axis, up.slaves[axis].station), loop.reason_value(),
          loop.reason_value() / options.counts_per_rad[axis],
          cfg.Drive(axis).following_error_window_counts, options.following_error_timeout_ms);
      break;
    case StopReason::kSlaveLeftOp: {
      result.reason_text = absl::StrFormat("a slave left OP (AL status OR 0x%04x)",
                                           static_cast<unsigned>(loop.reason_value()));
      for (int i = 0; i < static_cast<int>(up.slaves.size()); ++i) {
        absl::StatusOr<SlaveState> st = bus.ReadState(i);
        if (st.ok() && (st->state != AlState::kOp || st->error)) {
          result.reason_text =
              absl::StrFormat("%s left OP: now %s%s, AL status code 0x%04x %s",
                              SlaveName(i, up.slaves[i].station), AlStateName(st->state),
                              st->error ? " with error" : "", st->al_code, AlCodeText(st->al_code));
          break;
        }
      }
      break;
    }
    case StopReason::kEstop:
      result.reason_text = "e-stop input pressed (I/O slave input bit 0)";
      break;
    case StopReason::kClientStop:
      result.reason_text = "stop requested by the client";
      break;
    case StopReason::kWkcError:
      result.reason_text =
          absl::StrCat("working counter ", loop.reason_value(), ", expected ", bus.ExpectedWkc());
      break;
    case StopReason::kLostFrame:
      result.reason_text = absl::StrCat("cyclic frame lost or late (no reply within ",
                                        options.reply_timeout_cycles, " cycle); ", bus.StatsText());
      break;
    case StopReason::kCycleOverrun:
      result.reason_text = absl::StrFormat("cycle thread woke %.1f ms late (limit %.1f cycles)",
                                           loop.reason_value() / 1e6, options.overrun_stop_cycles);
      break;
    case StopReason::kLinkError:
      result.reason_text = absl::StrCat("link error: ", loop.link_error().message());
      break;
  }
  if (!result.completed && !result.stop_confirmed && result.reason != StopReason::kNone) {
    absl::StrAppend(&result.reason_text, "; quick stop NOT confirmed within ",
                    options.quick_stop_budget_cycles,
                    " cycles (the slaves' SM watchdog stops the outputs)");
  }
  if (result.dry_run) {
    result.completed = result.reason == StopReason::kNone;
    result.samples_sent = 0;
  }
  if (absl::Status s = bus.RequestState(kAllSlaves, AlState::kInit); !s.ok()) {
    absl::StrAppend(&result.cleanup_error, result.cleanup_error.empty() ? "" : "; ",
                    "returning the bus to INIT: ", s.message());
  }
  return result;
}

// WriteFeedbackCsv is the feedback contract's writer: feedback.cc.

}  // namespace inkcell::ethercat
