// The time source of the real-time path: the cyclic executor, the cell bus bring-up and the
// master's frame exchange read "now" and sleep to absolute deadlines through this interface only.
// On a wire (real drives, or the simulator over a veth pair) that is CLOCK_MONOTONIC; with the
// slave simulator inside the process it is a VirtualClock, so a simulated execution runs as fast
// as the CPU allows and its feedback does not depend on how busy the machine is.
//
//   auto bus = ecat_sim::InProcessBus::Start(sim_options);  // owns a VirtualClock
//   ethercat::ExecutorOptions o;
//   o.clock = &(*bus)->clock();                    // nullptr = CLOCK_MONOTONIC (a wire)
//
//   ethercat::VirtualClock clock;                  // starts at 1 s
//   const std::int64_t next = clock.NowNs() + 1'000'000;  // one 1 ms bus cycle on, ns
//   clock.SleepUntilNs(next);                      // returns at once; NowNs() == next
#pragma once

#include <atomic>
#include <cstdint>

namespace inkcell::ethercat {

/// A monotonic time base in nanoseconds. Implementations are thread-safe.
class Clock {
 public:
  virtual ~Clock() = default;
  /// Now, ns. Never decreases.
  virtual std::int64_t NowNs() = 0;
  /// Returns once NowNs() >= `deadline_ns` (at once when it already is).
  virtual void SleepUntilNs(std::int64_t deadline_ns) = 0;
  /// SleepUntilNs(NowNs() + `duration_ns`).
  void SleepForNs(std::int64_t duration_ns) { SleepUntilNs(NowNs() + duration_ns); }
};

/// CLOCK_MONOTONIC; sleeps with clock_nanosleep(TIMER_ABSTIME), resumed after signals. Stateless.
class MonotonicClock final : public Clock {
 public:
  std::int64_t NowNs() override;
  void SleepUntilNs(std::int64_t deadline_ns) override;
};

/// The process's monotonic clock: what a null `Clock*` in an options struct means.
Clock& DefaultMonotonicClock();

/// Simulated time: it stands still until someone sleeps, and SleepUntilNs(t) moves it to t (if
/// later) and returns without waiting. So time advances exactly as the sleeping thread asks — a
/// bus cycle thread sleeping to its next slot never wakes late — and a thread that computes
/// between sleeps takes no simulated time. Meant for one thread driving the time (the cycle
/// thread, or the master during bring-up); any thread may read it or sleep on it, concurrent
/// sleeps leave it at the latest deadline.
///
/// Paced (`pace` > 0): a sleep also waits on CLOCK_MONOTONIC until the simulated time is no
/// more than `pace` times the wall time elapsed since construction (pace 1 = real time). The
/// simulation still never sees a late cycle (after a host stall the sleeps return at once until
/// it has caught up), but a simulated motion lasts as long as the real one, for a client that
/// must reach it while it runs.
class VirtualClock final : public Clock {
 public:
  /// `start_ns`: the first NowNs(), ns (not 0, so that "0 = never" stays distinguishable);
  /// `pace`: simulated seconds per wall second at most, 0 = as fast as the CPU allows.
  explicit VirtualClock(std::int64_t start_ns = 1'000'000'000, double pace = 0);
  std::int64_t NowNs() override { return now_ns_.load(std::memory_order_acquire); }
  void SleepUntilNs(std::int64_t deadline_ns) override;
  /// Moves time forward by `duration_ns` (≥ 0; negative is ignored), ns. Never waits.
  void AdvanceNs(std::int64_t duration_ns);

 private:
  std::atomic<std::int64_t> now_ns_;
  const std::int64_t start_ns_;
  const double pace_;
  const std::int64_t wall_start_ns_;  // CLOCK_MONOTONIC at construction (paced only)
};

}  // namespace inkcell::ethercat
