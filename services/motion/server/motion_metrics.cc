#include "services/motion/server/motion_metrics.h"

#include <cstdlib>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"

namespace inkcell::motion_server {

absl::StatusOr<std::unique_ptr<MotionMetrics>> MotionMetrics::Create(
    metrics::Registry& registry, std::function<motion_exec::BusState()> bus_state) {
  std::unique_ptr<MotionMetrics> m(new MotionMetrics());
  struct CounterSpec {
    metrics::Family<metrics::Counter>** out;
    const char* name;
    const char* help;
    std::vector<std::string> labels;
  };
  const CounterSpec counters[] = {
      {&m->executions_,
       "inkcell_motion_executions_total",
       "Executions that ran, by result (completed, stopped, dry_run_ok, dry_run_failed).",
       {"result"}},
      {&m->cycles_, "inkcell_motion_cycles_total", "EtherCAT cyclic exchanges in OP.", {}},
      {&m->late_,
       "inkcell_motion_late_cycles_total",
       "Cycles whose wake-up came more than half a cycle after its slot.",
       {}},
      {&m->wkc_,
       "inkcell_motion_wkc_errors_total",
       "Cycles whose working counter was not the expected one.",
       {}},
      {&m->lost_, "inkcell_motion_lost_frames_total", "EtherCAT frames that never came back.", {}},
  };
  for (const CounterSpec& c : counters) {
    auto f = registry.AddCounter(c.name, c.help, c.labels);
    if (!f.ok()) return f.status();
    *c.out = *f;
  }
  auto jitter = registry.AddHistogram(
      "inkcell_motion_cycle_jitter_seconds",
      "|period - cycle| of every bus cycle of the executions, seconds.", {},
      {1e-6, 5e-6, 1e-5, 2.5e-5, 5e-5, 1e-4, 2.5e-4, 5e-4, 1e-3, 2.5e-3, 1e-2});
  if (!jitter.ok()) return jitter.status();
  m->jitter_ = *jitter;
  auto following = registry.AddHistogram(
      "inkcell_motion_following_error_radians",
      "Largest following error of each execution per axis, radians.", {"axis"},
      {1e-5, 5e-5, 1e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 3e-2, 5e-2});
  if (!following.ok()) return following.status();
  m->following_ = *following;
  auto last = registry.AddGauge("inkcell_motion_last_following_error_radians",
                                "Largest following error of the last execution per axis, radians.",
                                {"axis"});
  if (!last.ok()) return last.status();
  m->last_following_ = *last;
  if (absl::Status s = registry.AddGaugeCallback(
          "inkcell_motion_bus_operational", "1 while the bus is in OP.", {},
          [bus_state] {
            return std::vector<metrics::GaugeSample>{{{}, bus_state().operational ? 1.0 : 0.0}};
          });
      !s.ok()) {
    return s;
  }
  if (absl::Status s = registry.AddGaugeCallback(
          "inkcell_motion_estop_pressed", "1 while the emergency stop is pressed.", {},
          [bus_state] {
            return std::vector<metrics::GaugeSample>{{{}, bus_state().estop_pressed ? 1.0 : 0.0}};
          });
      !s.ok()) {
    return s;
  }
  return m;
}

void MotionMetrics::Record(const ethercat::ExecutionResult& r, std::int64_t cycle_ns) {
  const char* result = r.dry_run ? (r.completed ? "dry_run_ok" : "dry_run_failed")
                                 : (r.completed ? "completed" : "stopped");
  executions_->With({result}).Inc();
  cycles_->With({}).Inc(static_cast<double>(r.cycles));
  late_->With({}).Inc(static_cast<double>(r.late_cycles));
  wkc_->With({}).Inc(static_cast<double>(r.wkc_errors));
  lost_->With({}).Inc(static_cast<double>(r.lost_frames));
  metrics::Histogram& jitter = jitter_->With({});
  for (std::size_t i = 1; i < r.wake_ns.size(); ++i) {
    const std::int64_t period = r.wake_ns[i] - r.wake_ns[i - 1];
    jitter.Observe(static_cast<double>(std::llabs(period - cycle_ns)) * 1e-9);
  }
  if (r.dry_run) return;  // the drives were never enabled
  for (std::size_t axis = 0; axis < r.max_following_error_rad.size(); ++axis) {
    const std::string name = absl::StrCat("q", axis + 1);
    following_->With({name}).Observe(r.max_following_error_rad[axis]);
    last_following_->With({name}).Set(r.max_following_error_rad[axis]);
  }
}

}  // namespace inkcell::motion_server
