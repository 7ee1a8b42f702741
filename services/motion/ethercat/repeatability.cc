#include "services/motion/ethercat/repeatability.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "services/motion/core/kinematics.h"

namespace inkcell::ethercat {

absl::StatusOr<RepeatabilityReport> ComputeRepeatability(
    const std::vector<std::vector<std::array<double, 7>>>& runs, const motion::Cell& cell) {
  if (runs.size() < 2) {
    return absl::InvalidArgumentError(
        absl::StrCat("repeatability: ", runs.size(), " run(s), at least 2 are needed"));
  }
  const std::size_t n = runs[0].size();
  if (n == 0) return absl::InvalidArgumentError("repeatability: the runs have no path points");
  for (std::size_t r = 1; r < runs.size(); ++r) {
    if (runs[r].size() != n) {
      return absl::InvalidArgumentError(absl::StrCat("repeatability: run ", r + 1, " has ",
                                                     runs[r].size(), " points, run 1 has ", n));
    }
  }
  const motion::Kinematics kin(cell.robot);
  const double m = static_cast<double>(runs.size());
  std::vector<PointRepeatability> points(n);
  for (std::size_t k = 0; k < n; ++k) {
    Eigen::Vector3d sum(0, 0, 0), sum2(0, 0, 0);
    std::vector<Eigen::Vector3d> tips;
    tips.reserve(runs.size());
    for (const auto& run : runs) {
      motion::Joints q;
      for (int j = 0; j < 6; ++j) q[j] = run[k][j];
      const Eigen::Vector3d tip = (kin.Forward(q) * cell.T_F_P).translation();
      tips.push_back(tip);
      sum += tip;
    }
    const Eigen::Vector3d mean = sum / m;
    for (const Eigen::Vector3d& t : tips) sum2 += (t - mean).cwiseAbs2();
    const Eigen::Vector3d sigma = (sum2 / (m - 1)).cwiseSqrt();
    PointRepeatability& p = points[k];
    p.sample = k;
    p.mean_mm = mean;
    p.sigma_x_mm = sigma.x();
    p.sigma_y_mm = sigma.y();
    p.sigma_z_mm = sigma.z();
    p.spatial_mm = sigma.norm();
  }
  RepeatabilityReport rep;
  rep.runs = static_cast<int>(runs.size());
  rep.points = n;
  rep.start = points.front();
  rep.middle = points[n / 2];
  rep.end = points.back();
  for (const PointRepeatability& p : points) {
    rep.mean_sigma_x_mm += p.sigma_x_mm / static_cast<double>(n);
    rep.mean_sigma_y_mm += p.sigma_y_mm / static_cast<double>(n);
    rep.mean_sigma_z_mm += p.sigma_z_mm / static_cast<double>(n);
    rep.mean_spatial_mm += p.spatial_mm / static_cast<double>(n);
    if (p.spatial_mm > rep.max_spatial_mm) {
      rep.max_spatial_mm = p.spatial_mm;
      rep.max_spatial_sample = p.sample;
    }
  }
  return rep;
}

}  // namespace inkcell::ethercat
