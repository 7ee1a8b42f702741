// The executor's window to other threads while Execute runs (executor.h): a stop request in,
// progress out (cycles, samples sent, phase). Atomics only; the caller owns it and keeps it alive
// for the run.
//
//   ExecutionControl control;
//   std::thread t([&] { Execute(bus, traj, cell, opt, &control); });
//   control.stop = true;                       // controlled stop from here
//   while (control.phase.load() != 4) {}       // 4 = done
#pragma once

#include <atomic>
#include <cstdint>

namespace inkcell::ethercat {

/// Shared with other threads while Execute runs.
struct ExecutionControl {
  std::atomic<bool> stop{false};        ///< request a controlled stop
  std::atomic<std::int64_t> cycle{0};   ///< cycles done
  std::atomic<std::int64_t> sample{0};  ///< samples sent
  std::atomic<int> phase{0};            ///< 0 bring-up, 1 enabling, 2 running, 3 stopping, 4 done
};

}  // namespace inkcell::ethercat
