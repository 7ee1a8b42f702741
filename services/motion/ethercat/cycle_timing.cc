#include "services/motion/ethercat/cycle_timing.h"

#include <algorithm>
#include <cmath>
#include <cstddef>

namespace inkcell::ethercat {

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

}  // namespace inkcell::ethercat
