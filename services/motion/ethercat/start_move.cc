#include "services/motion/ethercat/start_move.h"

#include "services/motion/core/joint_move.h"

namespace inkcell::ethercat {

motion::Trajectory MoveBetween(const std::array<double, kAxes>& from,
                               const std::array<double, kAxes>& to,
                               const motion::AxisLimits& limits, const ExecutorOptions& options) {
  return motion::JerkLimitedJointMove(from, to, limits, options.move_limit_fraction,
                                      options.cycle_s);
}

motion::Trajectory PrependMove(motion::Trajectory move, const motion::Trajectory& path,
                               double cycle_s) {
  for (const motion::TrajectorySample& s : path.samples) {
    move.samples.push_back(s);
    move.samples.back().t = (move.samples.size() - 1) * cycle_s;
  }
  return move;
}

}  // namespace inkcell::ethercat
