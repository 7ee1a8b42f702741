// A sampled joint trajectory of the cell (6 robot joints + the turntable + the ink valve) and its
// file form, traj.csv: header `t,q1,q2,q3,q4,q5,q6,q7,valve`, one row per bus cycle (seconds,
// radians, valve 0/1).
//
//   inkcell::motion::Trajectory traj;           // from the motion planner
//   INKCELL_RETURN_IF_ERROR(inkcell::motion::WriteTrajectoryCsv("traj.csv", traj));
//   auto back = inkcell::motion::ReadTrajectoryCsv("traj.csv", {});
//
// Its picture for people, WriteTrajectoryPlot, is trajectory_plot.h (library inkcell_motion_plot).
#pragma once

#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "services/motion/core/cell.h"

namespace inkcell::motion {

struct TrajectorySample {
  double t = 0;                   ///< s, from the start
  std::array<double, kAxes> q{};  ///< rad: q[0..5] robot joints, q[6] turntable
  bool valve = false;             ///< ink valve command
};

struct Trajectory {
  double cycle_s = 0.001;                 ///< sample period (the bus cycle), s
  std::vector<TrajectorySample> samples;  ///< t = k · cycle_s
};

/// Writes traj.csv atomically (temp file + rename); times with 6 decimals, angles with 9.
/// Row k's time is written as k · cycle_s (s), so the file's step is constant.
/// INVALID_ARGUMENT, naming the sample, for no samples, cycle_s outside [1e-6, 1e6] s, a sample
/// time more than 1 ns from k · cycle_s, a non-finite angle or one beyond ±1e6 rad; otherwise
/// the errors of inkcell::WriteFileAtomic (NOT_FOUND for a missing directory, ...).
absl::Status WriteTrajectoryCsv(const std::string& path, const Trajectory& traj);

struct TrajectoryReadOptions {
  std::size_t max_rows = 10'000'000;  ///< refuse longer files (INVALID_ARGUMENT)
};
/// Reads and validates traj.csv: exact header, 9 finite columns, valve 0/1, t starting at 0 and
/// increasing by a constant cycle (±1 µs). INVALID_ARGUMENT names the line and column.
///
/// Messages read "<name_hint>:<line>: column <c> (<t|q1..q7|valve>): ..." with line 1 the header.
/// Accepted leniencies: CRLF line ends, a UTF-8 byte-order mark, spaces around fields, blank lines
/// at the end of the file (blank lines elsewhere are errors). Lines longer than 256 bytes, more
/// than options.max_rows data rows and zero data rows are INVALID_ARGUMENT. The returned cycle_s is
/// the mean step (t_last / (rows − 1)); a one-row file keeps the default 0.001 s.
/// ReadTrajectoryCsv: NOT_FOUND for a missing file; INVALID_ARGUMENT for a file larger than the
/// row limit allows (258 bytes per row) before reading it.
absl::StatusOr<Trajectory> ReadTrajectoryCsv(const std::string& path,
                                             const TrajectoryReadOptions& options);
absl::StatusOr<Trajectory> ParseTrajectoryCsv(absl::string_view text,
                                              const TrajectoryReadOptions& options,
                                              absl::string_view name_hint = "traj.csv");

}  // namespace inkcell::motion
