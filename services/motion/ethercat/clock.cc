#include "services/motion/ethercat/clock.h"

#include <time.h>

#include <cerrno>

namespace inkcell::ethercat {

std::int64_t MonotonicClock::NowNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

void MonotonicClock::SleepUntilNs(std::int64_t deadline_ns) {
  if (deadline_ns <= 0) return;
  timespec ts{};
  ts.tv_sec = deadline_ns / 1'000'000'000;
  ts.tv_nsec = deadline_ns % 1'000'000'000;
  // clock_nanosleep returns the error number (EINTR after a signal handler ran), not -1.
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

Clock& DefaultMonotonicClock() {
  static MonotonicClock clock;  // stateless: sharing it shares nothing
  return clock;
}

VirtualClock::VirtualClock(std::int64_t start_ns, double pace)
    : now_ns_(start_ns),
      start_ns_(start_ns),
      pace_(pace > 0 ? pace : 0),
      wall_start_ns_(pace > 0 ? MonotonicClock().NowNs() : 0) {}

void VirtualClock::SleepUntilNs(std::int64_t deadline_ns) {
  std::int64_t now = now_ns_.load(std::memory_order_acquire);
  while (now < deadline_ns &&
         !now_ns_.compare_exchange_weak(now, deadline_ns, std::memory_order_acq_rel)) {
  }
  if (pace_ > 0 && deadline_ns > start_ns_) {
    MonotonicClock wall;
    wall.SleepUntilNs(wall_start_ns_ + static_cast<std::int64_t>(
                                           static_cast<double>(deadline_ns - start_ns_) / pace_));
  }
}

void VirtualClock::AdvanceNs(std::int64_t duration_ns) {
  if (duration_ns > 0) now_ns_.fetch_add(duration_ns, std::memory_order_acq_rel);
}

}  // namespace inkcell::ethercat
