#include "services/motion/ethercat/turntable_wrap.h"

#include <cmath>

#include "services/motion/ethercat/preflight.h"

namespace inkcell::ethercat {
namespace {

constexpr int kTable = motion::kTurntableAxis;
constexpr double kTurn = 6.283185307179586;

}  // namespace

double NearestTableTurns(const motion::Trajectory& traj, double actual_table_rad) {
  return std::round((actual_table_rad - traj.samples.front().q[kTable]) / kTurn);
}

std::optional<motion::Trajectory> WrapTurntable(const motion::Trajectory& traj,
                                                double actual_table_rad,
                                                const motion::AxisLimits& limits,
                                                const ExecutorOptions& options) {
  const double k = NearestTableTurns(traj, actual_table_rad);
  if (k == 0) return std::nullopt;
  motion::Trajectory wrapped = traj;
  for (motion::TrajectorySample& smp : wrapped.samples) smp.q[kTable] += k * kTurn;
  if (!ValidateTrajectory(wrapped, limits, options).ok()) return std::nullopt;
  return wrapped;
}

}  // namespace inkcell::ethercat
