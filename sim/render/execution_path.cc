#include "sim/render/execution_path.h"

#include <cmath>
#include <cstdlib>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "common/file_util.h"
#include "services/motion/core/kinematics.h"
#include "services/motion/core/trajectory.h"
#include "services/motion/execution/feedback.h"

namespace inkcell::render {

absl::StatusOr<std::vector<FeedbackSample>> ParseFeedbackCsv(absl::string_view text,
                                                             absl::string_view name) {
  // Each file through its own contract's reader: an execution's record or a trajectory.
  std::vector<FeedbackSample> out;
  if (motion_exec::LooksLikeFeedbackCsv(text)) {
    absl::StatusOr<motion_exec::FeedbackRecord> fb = motion_exec::ParseFeedbackCsv(text, name);
    if (!fb.ok()) return fb.status();
    for (const ethercat::FeedbackRow& r : fb->rows) out.push_back({r.t, r.q, r.valve});
  } else {
    absl::StatusOr<motion::Trajectory> traj = motion::ParseTrajectoryCsv(text, {}, name);
    if (!traj.ok()) return traj.status();
    for (const motion::TrajectorySample& s : traj->samples) out.push_back({s.t, s.q, s.valve});
  }
  if (out.empty()) return absl::InvalidArgumentError(absl::StrCat(name, ": no data rows"));
  return out;
}

absl::StatusOr<std::vector<FeedbackSample>> ReadFeedbackCsv(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileToString(path, std::size_t{2} << 30);
  if (!text.ok()) return text.status();
  return ParseFeedbackCsv(*text, path);
}

absl::Status ExecutionPathOptions::Validate() const {
  if (!(spacing_mm > 0.01 && spacing_mm <= 5)) {
    return absl::InvalidArgumentError(absl::StrCat("spacing_mm ", spacing_mm, " not in (0.01, 5]"));
  }
  if (!(max_surface_gap_mm > 0 && max_surface_gap_mm < 50)) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_surface_gap_mm ", max_surface_gap_mm, " not in (0, 50)"));
  }
  if (!(stop_speed_mm_s >= 0 && stop_speed_mm_s < 1000)) {
    return absl::InvalidArgumentError(
        absl::StrCat("stop_speed_mm_s ", stop_speed_mm_s, " not in [0, 1000)"));
  }
  if (!(min_stop_s > 0 && min_stop_s < 100)) {
    return absl::InvalidArgumentError(absl::StrCat("min_stop_s ", min_stop_s, " not in (0, 100)"));
  }
  return absl::OkStatus();
}

absl::StatusOr<InkPath> PathFromFeedback(const std::vector<FeedbackSample>& samples,
                                         const motion::Cell& cell, const Eigen::Isometry3d& T_T_B,
                                         double R, const ExecutionPathOptions& o) {
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  if (absl::Status s = cell.Validate(); !s.ok()) return s;
  if (samples.empty()) return absl::InvalidArgumentError("feedback has no samples");
  const motion::Kinematics kin(cell.robot);
  InkPath path;
  std::vector<Eigen::Vector3d> stroke;
  // Stop detection state.
  double stop_start_t = -1;
  Eigen::Vector3d stop_sum = Eigen::Vector3d::Zero();
  int stop_n = 0;
  auto end_stop = [&](double t_now) {
    if (stop_start_t >= 0 && t_now - stop_start_t >= o.min_stop_s && stop_n > 0) {
      path.blobs.push_back(stop_sum / stop_n);
    }
    stop_start_t = -1;
    stop_sum.setZero();
    stop_n = 0;
  };
  auto end_stroke = [&] {
    if (stroke.size() >= 2) path.strokes.push_back(stroke);
    stroke.clear();
  };
  Eigen::Vector3d prev = Eigen::Vector3d::Zero();
  double prev_t = 0;
  bool have_prev = false;
  for (const FeedbackSample& s : samples) {
    const Eigen::Isometry3d T_W_B =
        cell.T_W_T * Eigen::AngleAxisd(s.q[6], Eigen::Vector3d::UnitZ()) * T_T_B;
    const Eigen::Vector3d p = T_W_B.inverse() * motion::PenTipW(cell, kin, s.q);
    const bool touching = std::abs(p.norm() - R) <= o.max_surface_gap_mm;
    if (!s.valve || !touching) {
      end_stop(s.t);
      end_stroke();
      have_prev = false;
      continue;
    }
    if (have_prev) {
      const double v = (p - prev).norm() / std::max(s.t - prev_t, 1e-9);
      if (v < o.stop_speed_mm_s) {
        if (stop_start_t < 0) stop_start_t = prev_t;
        stop_sum += p;
        ++stop_n;
      } else {
        end_stop(s.t);
      }
    }
    if (stroke.empty() || (p - stroke.back()).norm() >= o.spacing_mm) stroke.push_back(p);
    prev = p;
    prev_t = s.t;
    have_prev = true;
  }
  end_stop(samples.back().t + 1e9 * 0);
  if (!stroke.empty() && (samples.back().valve)) {
    if (stroke.size() == 1 || (stroke.back() - prev).norm() > 1e-9) stroke.push_back(prev);
  }
  end_stroke();
  return path;
}

InkPath PathFromCurves(const std::vector<planning::InkCurve>& curves) {
  InkPath p;
  for (const auto& c : curves) {
    if (c.points.empty()) continue;
    std::vector<Eigen::Vector3d> s = c.points;
    if (c.closed) s.push_back(c.points.front());
    p.strokes.push_back(std::move(s));
  }
  return p;
}

absl::StatusOr<InkPath> PathFromFeedbackCsv(const std::string& feedback_csv,
                                            const motion::Cell& cell,
                                            const Eigen::Isometry3d& T_S_B, double radius_mm,
                                            const ExecutionPathOptions& options) {
  absl::StatusOr<std::vector<FeedbackSample>> fb = ReadFeedbackCsv(feedback_csv);
  if (!fb.ok()) return fb.status();
  const Eigen::Isometry3d T_T_B = cell.T_W_T.inverse() * cell.T_W_S * T_S_B;
  return PathFromFeedback(*fb, cell, T_T_B, radius_mm, options);
}

}  // namespace inkcell::render
