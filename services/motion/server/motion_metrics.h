// The motion service's metrics (Prometheus, common/metrics), from each execution's result and
// the bus state the session keeps:
//   inkcell_motion_executions_total{result}        completed, stopped, dry_run_ok, dry_run_failed
//   inkcell_motion_cycles_total                    cyclic exchanges in OP
//   inkcell_motion_late_cycles_total               cycles whose wake-up came > half a cycle late
//   inkcell_motion_wkc_errors_total                cycles whose working counter was wrong
//   inkcell_motion_lost_frames_total               frames that never came back
//   inkcell_motion_cycle_jitter_seconds            histogram of |period − cycle| of every cycle
//   inkcell_motion_following_error_radians{axis}   histogram of each execution's largest
//                                                  following error per axis (q1..q7)
//   inkcell_motion_last_following_error_radians{axis}  the last execution's, per axis
//   inkcell_motion_bus_operational, inkcell_motion_estop_pressed   1/0, read at scrape time
//
//   auto m = MotionMetrics::Create(registry, [&] { return session->state(); });
//   m->Record(result, cycle_ns);                   // after each execution
#pragma once

#include <cstdint>
#include <functional>
#include <memory>

#include "absl/status/statusor.h"
#include "common/metrics/registry.h"
#include "services/motion/ethercat/execution_result.h"
#include "services/motion/execution/execution_session.h"

namespace inkcell::motion_server {

class MotionMetrics {
 public:
  /// Registers the families on `registry` (which outlives this object); `bus_state` is read at
  /// every scrape. ALREADY_EXISTS when registered already.
  static absl::StatusOr<std::unique_ptr<MotionMetrics>> Create(
      metrics::Registry& registry, std::function<motion_exec::BusState()> bus_state);

  /// Counts one execution (or dry run) that ran; `cycle_ns` is the nominal bus cycle.
  void Record(const ethercat::ExecutionResult& result, std::int64_t cycle_ns);

 private:
  MotionMetrics() = default;
  metrics::Family<metrics::Counter>*executions_ = nullptr, *cycles_ = nullptr, *late_ = nullptr,
  *wkc_ = nullptr, *lost_ = nullptr;
  metrics::Family<metrics::Histogram>*jitter_ = nullptr, *following_ = nullptr;
  metrics::Family<metrics::Gauge>* last_following_ = nullptr;
};

}  // namespace inkcell::motion_server
