#include "services/scan/core/sphere_fit.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "Eigen/Dense"
#include "absl/strings/str_cat.h"
#include "common/kth_smallest.h"
#include "common/random.h"
#include "common/spd_solve.h"

namespace inkcell::scan {
namespace {

// Sphere through 4 points: |p|² + D·p + G = 0 ⇒ 4 linear equations in (D, G).
bool SphereFrom4(const Eigen::Vector3d p[4], Eigen::Vector3d* c, double* r) {
  Eigen::Matrix4d A;
  Eigen::Vector4d b;
  for (int i = 0; i < 4; ++i) {
    A.row(i) << p[i].x(), p[i].y(), p[i].z(), 1.0;
    b[i] = -p[i].squaredNorm();
  }
  // Shift to the first point for conditioning is not needed at these scales (≤ 1e3 mm), but a
  // near-coplanar sample must be refused.
  Eigen::FullPivLU<Eigen::Matrix4d> lu(A);
  if (lu.rank() < 4) return false;
  const double scale = (p[1] - p[0]).norm() * (p[2] - p[0]).norm() * (p[3] - p[0]).norm();
  if (std::abs(A.determinant()) < 1e-6 * scale) return false;
  const Eigen::Vector4d x = lu.solve(b);
  *c = -0.5 * x.head<3>();
  const double r2 = c->squaredNorm() - x[3];
  if (!(r2 > 0)) return false;
  *r = std::sqrt(r2);
  return true;
}

// Gauss–Newton on the geometric residual ‖p − c‖ − r.
// `stride` > 1 uses every stride-th point: the early rounds only need to get close.
void GeometricRefine(const std::vector<Eigen::Vector3f>& points,
                     const std::vector<std::uint32_t>& idx, Eigen::Vector3d* c, double* r,
                     std::size_t stride = 1) {
  for (int it = 0; it < 10; ++it) {
    // J = (−u, −1) with u the unit vector from the centre: JᵀJ and Jᵀe from the 14 distinct sums.
    double uu[6] = {}, us[3] = {}, ue[3] = {}, m = 0, es = 0;
    const Eigen::Vector3d centre = *c;
    for (std::size_t k = 0; k < idx.size(); k += stride) {
      const Eigen::Vector3d d = points[idx[k]].cast<double>() - centre;
      const double n = d.norm();
      if (n < 1e-9) continue;
      const Eigen::Vector3d u = d / n;
      const double e = n - *r;
      uu[0] += u.x() * u.x(), uu[1] += u.x() * u.y(), uu[2] += u.x() * u.z();
      uu[3] += u.y() * u.y(), uu[4] += u.y() * u.z(), uu[5] += u.z() * u.z();
      us[0] += u.x(), us[1] += u.y(), us[2] += u.z();
      ue[0] += u.x() * e, ue[1] += u.y() * e, ue[2] += u.z() * e;
      m += 1, es += e;
    }
    Eigen::Matrix4d JtJ;
    JtJ << uu[0], uu[1], uu[2], us[0],  //
        uu[1], uu[3], uu[4], us[1],     //
        uu[2], uu[4], uu[5], us[2],     //
        us[0], us[1], us[2], m;
    const Eigen::Vector4d Jte(-ue[0], -ue[1], -ue[2], -es);
    const std::optional<Eigen::Vector4d> fast = SolveSpd(JtJ, Eigen::Vector4d(-Jte));
    const Eigen::Vector4d step = fast ? *fast : Eigen::Vector4d(JtJ.ldlt().solve(-Jte));
    if (!step.allFinite()) return;
    *c += step.head<3>();
    *r += step[3];
    if (step.norm() < 1e-6) return;
  }
}

}  // namespace

absl::Status SphereFitOptions::Validate() const {
  if (!(radius_min_mm > 0) || !(radius_max_mm > radius_min_mm) || !std::isfinite(radius_max_mm)) {
    return absl::InvalidArgumentError(absl::StrCat("sphere radius range [", radius_min_mm, ", ",
                                                   radius_max_mm, "] mm is not a valid range"));
  }
  if (!(inlier_mm > 0) || !std::isfinite(inlier_mm)) {
    return absl::InvalidArgumentError(
        absl::StrCat("sphere inlier_mm must be > 0, got ", inlier_mm));
  }
  if (!(min_inlier_ratio >= 0 && min_inlier_ratio < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("sphere min_inlier_ratio must be in [0, 1), got ", min_inlier_ratio));
  }
  if (!(confidence > 0 && confidence < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("sphere confidence must be in (0, 1), got ", confidence));
  }
  if (min_iterations < 1 || max_iterations < min_iterations) {
    return absl::InvalidArgumentError(absl::StrCat(
        "sphere iterations: need 1 ≤ min (", min_iterations, ") ≤ max (", max_iterations, ")"));
  }
  if (refine_rounds < 0 || !(trim_sigmas > 0)) {
    return absl::InvalidArgumentError("sphere refine_rounds must be ≥ 0 and trim_sigmas > 0");
  }
  return absl::OkStatus();
}

absl::StatusOr<SphereFit> FitSphere(const std::vector<Eigen::Vector3f>& points,
                                    const SphereFitOptions& options) {
  if (points.size() < 4) {
    return absl::FailedPreconditionError(
        absl::StrCat("sphere fit needs at least 4 points, got ", points.size()));
  }
  Rng rng(options.seed);
  const std::size_t n = points.size();
  // Inliers are counted on a fixed subsample while searching (the ranking of candidates needs
  // far fewer points than the final count); the best candidate is then counted on all points.
  const std::size_t eval_n = std::min<std::size_t>(n, 4000);
  std::vector<std::uint32_t> eval(eval_n);
  for (std::size_t k = 0; k < eval_n; ++k) {
    eval[k] = static_cast<std::uint32_t>(eval_n == n ? k : rng.Index(n));
  }
  SphereFit fit;
  std::size_t best_count = 0;
  double closest_radius = std::numeric_limits<double>::quiet_NaN();
  double closest_gap = std::numeric_limits<double>::infinity();
  int needed = options.max_iterations;
  int it = 0;
  const double band = options.inlier_mm;
  for (; it < options.max_iterations && (it < options.min_iterations || it < needed); ++it) {
    Eigen::Vector3d s[4];
    for (auto& p : s) p = points[rng.Index(n)].cast<double>();
    Eigen::Vector3d c;
    double r;
    if (!SphereFrom4(s, &c, &r)) continue;
    if (r < options.radius_min_mm || r > options.radius_max_mm) {
      ++fit.ransac_rejected_radius;
      const double gap =
          r < options.radius_min_mm ? options.radius_min_mm - r : r - options.radius_max_mm;
      if (gap < closest_gap) {
        closest_gap = gap;
        closest_radius = r;
      }
      continue;
    }
    std::size_t count = 0;
    for (std::uint32_t i : eval) {
      if (std::abs((points[i].cast<double>() - c).norm() - r) < band) ++count;
    }
    if (count > best_count) {
      best_count = count;
      fit.ransac_center = c;
      fit.ransac_radius_mm = r;
      const double w = static_cast<double>(count) / eval_n;
      const double p_good = std::pow(w, 4);
      needed = p_good >= 1.0 ? options.min_iterations
                             : static_cast<int>(std::ceil(std::log(1.0 - options.confidence) /
                                                          std::log(1.0 - std::max(p_good, 1e-12))));
    }
  }
  fit.ransac_iterations = it;
  if (best_count == 0) {
    return absl::FailedPreconditionError(absl::StrCat(
        "no sphere with radius in [", options.radius_min_mm, ", ", options.radius_max_mm,
        "] mm found in ", it, " RANSAC draws",
        std::isfinite(closest_radius) ? absl::StrCat(" (closest candidate radius ", closest_radius,
                                                     " mm: wrong units or wrong recipe?)")
                                      : std::string(" (no valid 4-point sample)")));
  }
  // Final RANSAC inliers on all points.
  std::vector<std::uint32_t> inliers;
  inliers.reserve(n);
  for (std::uint32_t i = 0; i < n; ++i) {
    if (std::abs((points[i].cast<double>() - fit.ransac_center).norm() - fit.ransac_radius_mm) <
        band) {
      inliers.push_back(i);
    }
  }
  fit.inlier_ratio = static_cast<double>(inliers.size()) / n;
  if (fit.inlier_ratio < options.min_inlier_ratio) {
    return absl::FailedPreconditionError(
        absl::StrCat("no sphere with radius in [", options.radius_min_mm, ", ",
                     options.radius_max_mm, "] mm explains the points: the best candidate (radius ",
                     fit.ransac_radius_mm, " mm) has only ", 100.0 * fit.inlier_ratio, " % inliers",
                     std::isfinite(closest_radius)
                         ? absl::StrCat("; closest candidate radius outside the range ",
                                        closest_radius, " mm (wrong units or wrong recipe?)")
                         : std::string()));
  }
  fit.center = fit.ransac_center;
  fit.radius_mm = fit.ransac_radius_mm;
  fit.refined_points = inliers.size();
  if (options.refine && inliers.size() >= 4) {
    const std::size_t coarse = std::max<std::size_t>(1, inliers.size() / 20000);
    GeometricRefine(points, inliers, &fit.center, &fit.radius_mm, coarse);
    std::vector<double> res;
    std::vector<std::uint32_t> kept;
    // Median and MAD from a fixed subsample: plenty for a trimming band, and a selection over
    // all inliers would cost more than the fit itself.
    const std::size_t stride = std::max<std::size_t>(1, inliers.size() / 20000);
    std::vector<double> sorted;
    for (int round = 0; round < options.refine_rounds; ++round) {
      res.clear();
      for (std::uint32_t i : inliers) {
        res.push_back((points[i].cast<double>() - fit.center).norm() - fit.radius_mm);
      }
      sorted.clear();
      for (std::size_t k = 0; k < res.size(); k += stride) sorted.push_back(res[k]);
      const std::size_t mid = sorted.size() / 2;
      const double median = KthSmallest(sorted.data(), sorted.size(), mid);
      for (double& v : sorted) v = std::abs(v - median);
      const double sigma = std::max(1.4826 * KthSmallest(sorted.data(), sorted.size(), mid), 1e-4);
      kept.clear();
      for (std::size_t k = 0; k < inliers.size(); ++k) {
        if (std::abs(res[k] - median) < options.trim_sigmas * sigma) kept.push_back(inliers[k]);
      }
      if (kept.size() < 4) break;
      const bool last = round + 1 == options.refine_rounds;
      GeometricRefine(points, kept, &fit.center, &fit.radius_mm, last ? 1 : coarse);
      fit.refined_points = kept.size();
    }
    double ss = 0;
    for (std::uint32_t i : kept) {
      const double e = (points[i].cast<double>() - fit.center).norm() - fit.radius_mm;
      ss += e * e;
    }
    fit.rms_residual_mm = kept.empty() ? 0 : std::sqrt(ss / kept.size());
  } else {
    double ss = 0;
    for (std::uint32_t i : inliers) {
      const double e = (points[i].cast<double>() - fit.center).norm() - fit.radius_mm;
      ss += e * e;
    }
    fit.rms_residual_mm = std::sqrt(ss / std::max<std::size_t>(1, inliers.size()));
  }
  if (fit.radius_mm < options.radius_min_mm || fit.radius_mm > options.radius_max_mm) {
    return absl::OutOfRangeError(
        absl::StrCat("refined sphere radius ", fit.radius_mm, " mm is outside the recipe range [",
                     options.radius_min_mm, ", ", options.radius_max_mm, "] mm"));
  }
  return fit;
}

absl::StatusOr<SphereFit> FitSphereAlgebraic(const std::vector<Eigen::Vector3f>& points) {
  if (points.size() < 4) {
    return absl::InvalidArgumentError(
        absl::StrCat("algebraic sphere fit needs at least 4 points, got ", points.size()));
  }
  // Centre the data first: the normal equations of |p|² + D·p + G = 0 are badly conditioned when
  // the ball sits hundreds of mm from the scanner origin.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) mean += p.cast<double>();
  mean /= static_cast<double>(points.size());
  Eigen::Matrix4d AtA = Eigen::Matrix4d::Zero();
  Eigen::Vector4d Atb = Eigen::Vector4d::Zero();
  for (const auto& pf : points) {
    const Eigen::Vector3d p = pf.cast<double>() - mean;
    Eigen::Vector4d a(p.x(), p.y(), p.z(), 1.0);
    AtA.noalias() += a * a.transpose();
    Atb.noalias() += a * (-p.squaredNorm());
  }
  Eigen::FullPivLU<Eigen::Matrix4d> lu(AtA);
  if (lu.rank() < 4) return absl::InvalidArgumentError("points are degenerate (coplanar)");
  const Eigen::Vector4d x = lu.solve(Atb);
  SphereFit fit;
  fit.center = -0.5 * x.head<3>();
  const double r2 = fit.center.squaredNorm() - x[3];
  if (!(r2 > 0)) return absl::InvalidArgumentError("points do not describe a sphere");
  fit.radius_mm = std::sqrt(r2);
  fit.center += mean;
  fit.inlier_ratio = 1.0;
  fit.ransac_center = fit.center;
  fit.ransac_radius_mm = fit.radius_mm;
  fit.refined_points = points.size();
  return fit;
}

}  // namespace inkcell::scan
