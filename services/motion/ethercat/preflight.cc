#include "services/motion/ethercat/preflight.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "services/motion/ethercat/counts.h"

namespace inkcell::ethercat {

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

absl::Status ReadActualInSafeOp(EthercatBus& bus, const BusConfig& cfg, CellImage& image,
                                std::array<std::int32_t, kAxes>& actual) {
  // Inputs of every slave; slaves that take outputs in SAFE-OP count them too (+2 each).
  const std::uint16_t min = image.safeop_wkc_min();
  const std::uint16_t max = image.safeop_wkc_max();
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
    if (r->wkc >= min && r->wkc <= max && (r->wkc - min) % 2 == 0) ++good;
  }
  if (good < 3) {
    return absl::UnavailableError(absl::StrCat(
        "could not read the actual positions in SAFE-OP: no exchange with working counter ", min,
        "..", max, " (inputs of every slave, outputs counted or not)"));
  }
  for (int j = 0; j < kAxes; ++j) actual[j] = image.Drive(j).position_counts;
  return absl::OkStatus();
}

StartOffset MeasureStartOffset(const motion::Trajectory& traj,
                               const std::array<double, kAxes>& actual_rad) {
  StartOffset offset;
  for (int j = 0; j < kAxes; ++j) {
    const double e = std::abs(traj.samples.front().q[j] - actual_rad[j]);
    if (e > offset.error_rad) {
      offset.error_rad = e;
      offset.axis = j;
    }
  }
  return offset;
}

absl::Status StartRefusal(const StartOffset& offset, const motion::Trajectory& traj,
                          const std::array<double, kAxes>& actual_rad,
                          const ExecutorOptions& options) {
  const int j = offset.axis;
  return absl::FailedPreconditionError(absl::StrFormat(
      "trajectory start is %.4f rad from the actual position on q%d (first sample %.4f rad, "
      "actual %.4f rad; tolerance %.4f rad): refused before any motion (use "
      "--move-to-start)",
      offset.error_rad, j + 1, traj.samples.front().q[j], actual_rad[j],
      options.start_tolerance_rad));
}

}  // namespace inkcell::ethercat
