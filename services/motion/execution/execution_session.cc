#include "services/motion/execution/execution_session.h"

#include <sched.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <optional>
#include <thread>

#include "absl/strings/str_cat.h"
#include "common/disk_space.h"
#include "services/motion/ethercat/master.h"
#include "services/motion/execution/feedback.h"

namespace inkcell::motion_exec {

namespace ec = ::inkcell::ethercat;

absl::Status SessionOptions::Validate() const {
  if (!(cycle_ms >= 0.125 && cycle_ms <= 100)) {
    return absl::InvalidArgumentError(
        absl::StrCat("cycle_ms: ", cycle_ms, " is outside 0.125–100"));
  }
  if (!(progress_period_s >= 0.01 && progress_period_s <= 10)) {
    return absl::InvalidArgumentError(
        absl::StrCat("progress_period_s: ", progress_period_s, " is outside 0.01–10"));
  }
  if (rt_priority < 0 || rt_priority > 99) {
    return absl::InvalidArgumentError(
        absl::StrCat("rt_priority: ", rt_priority, " is outside 0–99"));
  }
  if (absl::Status s = tolerance.Validate(); !s.ok()) return s;
  return ExecutorOptions().Validate();
}

ec::ExecutorOptions SessionOptions::ExecutorOptions() const {
  ec::ExecutorOptions o;
  o.cycle_s = cycle_ms / 1000.0;
  o.rt_priority = rt_priority;
  o.start_tolerance_rad = start_tolerance_rad;
  o.following_error_window_rad = following_error_window_rad;
  tolerance.ApplyTo(&o);
  return o;
}

ExecutionSession::ExecutionSession(ExecutionBus& bus, const motion::Cell& cell,
                                   SessionOptions options, OperationLedger* ledger)
    : bus_(bus), cell_(cell), options_(std::move(options)), ledger_(ledger) {}

ExecutionSession::~ExecutionSession() {
  {
    std::unique_lock<std::mutex> l(mu_);
    if (control_ != nullptr) control_->stop = true;
    idle_cv_.wait(l, [&] { return !busy_; });
  }
  StopHold();
  if (held_.in_op && master_ != nullptr) {
    // No drive stays enabled after the session: quick stop at the held position, disable, INIT.
    ec::ExecutorOptions o = options_.ExecutorOptions();
    bus_.ApplyTo(&o);
    ec::DropHeld(*master_, held_, o, "");
  }
}

void ExecutionSession::Event(const std::string& text) {
  if (options_.on_bus_event) options_.on_bus_event(text);
}

void ExecutionSession::StartHold() {
  // On virtual time the clock stands still between runs: nothing to cycle.
  if (!options_.keep_bus_up || !held_.in_op || master_ == nullptr || bus_.clock() != nullptr) {
    return;
  }
  hold_stop_ = false;
  hold_thread_ = std::thread([this] {
    ec::ExecutorOptions o = options_.ExecutorOptions();
    bus_.ApplyTo(&o);
    if (o.rt_priority > 0) {
      sched_param p{};
      p.sched_priority = o.rt_priority;
      (void)sched_setscheduler(0, SCHED_FIFO, &p);  // this thread only; the runs report failure
    }
    while (!hold_stop_.load(std::memory_order_relaxed) && held_.in_op) {
      ec::HoldCycle(*master_, held_, o);
    }
    if (held_.in_op) return;
    {
      std::lock_guard<std::mutex> l(mu_);
      state_.operational = false;
      state_.holding = false;
      state_.last_drop = held_.dropped;
      state_.last_error = held_.dropped;
    }
    Event(absl::StrCat("bus dropped out of OP between executions (", held_.dropped,
                       "): drives disabled, slaves in INIT; the next execution brings it up"));
  });
}

void ExecutionSession::StopHold() {
  hold_stop_ = true;
  if (hold_thread_.joinable()) hold_thread_.join();
}

bool ExecutionSession::Stop(absl::string_view reason) {
  std::lock_guard<std::mutex> l(mu_);
  if (control_ == nullptr) return false;
  control_->stop = true;
  stop_reason_ = std::string(reason);
  return true;
}

bool ExecutionSession::busy() const {
  std::lock_guard<std::mutex> l(mu_);
  return busy_;
}

BusState ExecutionSession::state() const {
  std::lock_guard<std::mutex> l(mu_);
  return state_;
}

absl::StatusOr<ExecutionOutcome> ExecutionSession::Run(const ExecutionRequest& request,
                                                       const motion::Trajectory& traj,
                                                       ec::ExecutionControl* control,
                                                       const ProgressFn& on_progress) {
  ec::ExecutionControl own;
  ec::ExecutionControl& c = control != nullptr ? *control : own;
  {
    std::unique_lock<std::mutex> l(mu_);
    if (busy_ && control_ != nullptr && control_->stop.load()) {
      idle_cv_.wait_for(l, kStoppingRunWait, [&] { return !busy_; });
    }
    if (busy_) {
      return absl::FailedPreconditionError("another execution is running; wait or Stop it");
    }
    busy_ = true;
    control_ = &c;
    stop_reason_.clear();
  }
  // Never leave the session busy, also when something below throws.
  struct Release {
    ExecutionSession* s;
    ~Release() {
      std::lock_guard<std::mutex> l(s->mu_);
      s->busy_ = false;
      s->control_ = nullptr;
      s->idle_cv_.notify_all();
    }
  } release{this};
  return RunLocked(request, traj, c, on_progress);
}

absl::StatusOr<ExecutionOutcome> ExecutionSession::RunLocked(const ExecutionRequest& request,
                                                             const motion::Trajectory& traj,
                                                             ec::ExecutionControl& control,
                                                             const ProgressFn& on_progress) {
  const bool record = ledger_ != nullptr && !request.dry_run;
  OperationLedger::Entry entry;
  if (record) {
    absl::StatusOr<OperationLedger::Entry> e =
        ledger_->Begin(request.operation_id, request.trajectory_id);
    if (!e.ok()) return e.status();
    entry = *std::move(e);
  }
  ec::ExecutorOptions o = options_.ExecutorOptions();
  o.dry_run = request.dry_run;
  o.move_to_start = request.move_to_start;
  bus_.ApplyTo(&o);
  // The feedback's space is taken before anything moves: a ball whose record cannot be written
  // is never inked. The rows are the executor's buffer (cyclic_run.cc) plus, for a move to the
  // start, up to kMoveAllowanceS of it; a longer move's rows may still find the disk full.
  std::optional<ReservedFile> feedback_file;
  if (record) {
    constexpr double kMoveAllowanceS = 30;
    const std::uint64_t rows =
        traj.samples.size() + static_cast<std::uint64_t>(o.settle_max_cycles) +
        static_cast<std::uint64_t>(o.quick_stop_budget_cycles + o.disable_cycles) + 16 +
        (request.move_to_start ? static_cast<std::uint64_t>(kMoveAllowanceS / o.cycle_s) : 0);
    const std::filesystem::path fb(entry.feedback_csv_path);
    absl::StatusOr<ReservedFile> f = ReservedFile::Create(
        fb.parent_path().string(), fb.filename().string(), FeedbackCsvBytesBound(rows));
    if (!f.ok()) {
      const absl::Status s(
          f.status().code(),
          absl::StrCat("feedback cannot be recorded, nothing moved: ", f.status().message()));
      (void)ledger_->Finish(entry, "refused", s.message());
      return s;
    }
    feedback_file = *std::move(f);
  }
  StopHold();  // the hold thread hands the bus over (and is started again below)
  if (!options_.keep_bus_up || !held_.in_op || master_ == nullptr) {
    master_ = std::make_unique<ec::Master>(bus_.transport(), bus_.master_options());
  }
  struct RestartHold {
    ExecutionSession* s;
    ~RestartHold() { s->StartHold(); }
  } restart_hold{this};

  const double duration_s = static_cast<double>(traj.samples.size()) * o.cycle_s;
  std::atomic<bool> done{false};
  std::thread progress;
  if (on_progress) {
    progress = std::thread([&] {
      const auto period = std::chrono::duration<double>(options_.progress_period_s);
      auto last = std::chrono::steady_clock::now();
      while (!done.load()) {
        std::this_thread::sleep_for(std::chrono::milliseconds(
            std::min<int>(20, static_cast<int>(options_.progress_period_s * 1000))));
        if (std::chrono::steady_clock::now() - last < period) continue;
        last = std::chrono::steady_clock::now();
        ExecutionProgress p;
        p.phase = control.phase.load();
        p.samples_sent = control.sample.load();
        p.cycles = control.cycle.load();
        p.t_s = static_cast<double>(p.samples_sent) * o.cycle_s;
        p.duration_s = duration_s;
        on_progress(p);
      }
    });
  }
  absl::StatusOr<ec::ExecutionResult> r;
  try {
    r = ec::Execute(*master_, traj, cell_, o, &control, options_.keep_bus_up ? &held_ : nullptr);
  } catch (...) {
    done = true;
    if (progress.joinable()) progress.join();
    throw;
  }
  done = true;
  if (progress.joinable()) progress.join();
  {
    std::lock_guard<std::mutex> l(mu_);
    state_.holding = held_.in_op;
    state_.bring_ups = held_.bring_ups;
    if (r.ok() && !r->bring_up_reason.empty()) state_.last_drop = r->bring_up_reason;
  }
  if (r.ok() && !r->bring_up_reason.empty()) {
    Event(absl::StrCat("bus dropped out of OP (", r->bring_up_reason, "): brought up again"));
  }
  if (!r.ok()) {
    if (record) (void)ledger_->Finish(entry, "refused", r.status().message());
    return r.status();  // nothing moved
  }
  ExecutionOutcome out;
  out.result = *std::move(r);
  const ec::ExecutionResult& res = out.result;
  if (record) {
    const absl::Status written = WriteFeedbackCsv(*feedback_file, res);
    if (written.ok()) out.feedback_csv_path = entry.feedback_csv_path;
    (void)ledger_->Finish(entry, res.completed ? "completed" : "stopped",
                          written.ok()
                              ? res.reason_text
                              : absl::StrCat(res.reason_text, res.reason_text.empty() ? "" : "; ",
                                             "feedback not recorded: ", written.message()),
                          out.feedback_csv_path);
  }
  std::lock_guard<std::mutex> l(mu_);
  if (!res.completed) {
    out.stop_reason = res.reason_text;
    if (res.reason == ec::StopReason::kClientStop && !stop_reason_.empty()) {
      out.stop_reason = absl::StrCat(stop_reason_, " (", res.reason_text, ")");
    }
  }
  state_.operational = res.completed;
  state_.expected_wkc = res.expected_wkc;
  state_.estop_pressed = res.reason == ec::StopReason::kEstop;
  state_.last_error = res.completed ? "" : res.reason_text;
  return out;
}

}  // namespace inkcell::motion_exec
