// Statistics of the cycle thread's timing (ExecutionResult::wake_ns): the period between
// consecutive wake-ups against the nominal cycle, as |period − cycle| in µs (median, 99th
// percentile: the sorted value at index ⌊q·(n − 1) + 0.5⌋; maximum), and the periods longer
// than 1.5 cycles (a wake-up more than half a cycle after its slot). Pure; wake-up times and the
// cycle in ns.
//
//   CycleTiming t = ComputeCycleTiming(result.wake_ns, 1'000'000);   // 1 ms cycle
//   std::printf("p99 %.1f us, %lld late\n", t.p99_us, static_cast<long long>(t.late_cycles));
#pragma once

#include <cstdint>
#include <vector>

namespace inkcell::ethercat {

/// Cycle-period statistics of the wake-up times.
struct CycleTiming {
  std::int64_t periods = 0;
  double p50_us = 0, p99_us = 0, max_us = 0;  ///< |period − cycle|, µs
  std::int64_t late_cycles = 0;               ///< wake-ups more than half a cycle after their slot
};
/// All zero for fewer than 2 wake-ups.
CycleTiming ComputeCycleTiming(const std::vector<std::int64_t>& wake_ns, std::int64_t cycle_ns);

}  // namespace inkcell::ethercat
