// Where the pen actually put ink, for the renderer: from a plan's curves, or from the recorded
// feedback of an execution (forward kinematics of the cell's robot → pen contact points in W →
// the ball frame through the turntable angle q7).
//
//   absl::StatusOr<std::vector<FeedbackSample>> fb = ReadFeedbackCsv("feedback.csv");
//   absl::StatusOr<InkPath> path = PathFromFeedback(*fb, cell, T_T_B, ball.radius_mm, {});
//
// Feedback CSV: an execution's record (feedback.csv, services/motion/execution/feedback.h) or a
// joint trajectory (traj.csv, services/motion/core/trajectory.h, a perfect execution), each read
// by its own contract's reader; t (s), q1..q7 (rad; q7 the turntable) and valve are used.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "Eigen/Geometry"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "services/motion/core/cell.h"
#include "services/planning/core/plan.h"
#include "sim/render/renderer.h"

namespace inkcell::render {

/// One recorded cycle.
struct FeedbackSample {
  double t = 0;               ///< s
  std::array<double, 7> q{};  ///< rad: robot joints 1–6, turntable
  bool valve = false;         ///< ink valve open
};

/// Parses feedback.csv or traj.csv text. INVALID_ARGUMENT naming `name`, the line and the column
/// (the two readers' refusals), or for no data rows.
absl::StatusOr<std::vector<FeedbackSample>> ParseFeedbackCsv(absl::string_view text,
                                                             absl::string_view name);
/// Reads a feedback CSV file (see ParseFeedbackCsv). NOT_FOUND when it cannot be opened.
absl::StatusOr<std::vector<FeedbackSample>> ReadFeedbackCsv(const std::string& path);

struct ExecutionPathOptions {
  double spacing_mm = 0.5;          ///< stroke point spacing
  double max_surface_gap_mm = 3.0;  ///< a pen tip farther than this from the surface inks nothing
  double stop_speed_mm_s = 2.0;     ///< slower than this with the valve open is a stop …
  double min_stop_s = 0.05;         ///< … when it lasts at least this long: a blob
  absl::Status Validate() const;
};

/// The ink path of an execution. `T_T_B` is the ball frame in the turntable frame at q7 = 0
/// (where the ball really sits); the ball frame in W at angle q7 is T_W_T · Rz(q7) · T_T_B
/// (motion::BallInWorld). Pen contact = the cell's pen tip by forward kinematics.
absl::StatusOr<InkPath> PathFromFeedback(const std::vector<FeedbackSample>& samples,
                                         const motion::Cell& cell, const Eigen::Isometry3d& T_T_B,
                                         double radius_mm, const ExecutionPathOptions& options);

/// The ink path of a recorded execution of a ball whose true pose in the scanner frame is T_S_B
/// (the simulator's truth): reads the feedback CSV, places the ball on the turntable through the
/// cell's scanner placement (T_T_B = T_W_T⁻¹ · T_W_S · T_S_B) and calls PathFromFeedback.
absl::StatusOr<InkPath> PathFromFeedbackCsv(const std::string& feedback_csv,
                                            const motion::Cell& cell,
                                            const Eigen::Isometry3d& T_S_B, double radius_mm,
                                            const ExecutionPathOptions& options);

/// The ink path of a plan executed perfectly: every curve a stroke (closed ones closed).
InkPath PathFromCurves(const std::vector<planning::InkCurve>& curves_B);

}  // namespace inkcell::render
