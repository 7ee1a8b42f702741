// Sphere fitting: 4-point RANSAC with a radius range, then a trimmed geometric least-squares
// refinement (seed paper §2.1.2, improved).
//
// RANSAC draws 4 points, solves the sphere through them, rejects candidates whose radius is
// outside [radius_min_mm, radius_max_mm], and keeps the one with most inliers
// (|‖p − c‖ − r| < inlier_mm). The number of draws adapts to the best inlier ratio so far
// (confidence 0.999). The refinement minimises Σ(‖p − c‖ − r)² by Gauss–Newton over the points
// whose residual lies within `trim_sigmas` robust standard deviations of the median residual:
// groove points (below the surface) and pebble peaks are trimmed away instead of biasing the
// centre, which matters when logos or a holder leave the groove network seen asymmetrically.
// The radius range is checked again after refinement.
//
//   inkcell::scan::SphereFitOptions options;             // size-5 range, 1.5 mm inliers
//   absl::StatusOr<inkcell::scan::SphereFit> fit = inkcell::scan::FitSphere(points, options);
#pragma once

#include <cstdint>
#include <vector>

#include "Eigen/Core"
#include "absl/status/statusor.h"

namespace inkcell::scan {

struct SphereFitOptions {
  double radius_min_mm = 109.07;  ///< smallest accepted radius (recipe)
  double radius_max_mm = 111.46;  ///< largest accepted radius (recipe)
  double inlier_mm = 1.5;         ///< RANSAC inlier band half-width
  double confidence = 0.999;      ///< probability of drawing one all-inlier sample
  int min_iterations = 8;         ///< draws before the adaptive stop may end the search
  int max_iterations = 2000;      ///< hard cap on draws
  int refine_rounds = 4;          ///< trimmed least-squares rounds
  double trim_sigmas = 2.5;       ///< trimming band, in robust σ (1.4826·MAD)
  double min_inlier_ratio = 0.3;  ///< a best candidate explaining fewer points is no ball
  bool refine = true;             ///< false = RANSAC only (the seed paper's method)
  std::uint64_t seed = 1;
  absl::Status Validate() const;
};

struct SphereFit {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  ///< frame of the input points, mm
  double radius_mm = 0;
  double inlier_ratio = 0;         ///< RANSAC inliers / points (with inlier_mm)
  int ransac_iterations = 0;       ///< draws made
  int ransac_rejected_radius = 0;  ///< candidates refused by the radius range
  Eigen::Vector3d ransac_center = Eigen::Vector3d::Zero();  ///< before refinement
  double ransac_radius_mm = 0;
  std::size_t refined_points = 0;  ///< points used by the last refinement round
  double rms_residual_mm = 0;      ///< RMS of ‖p − c‖ − r over those points
};

/// FAILED_PRECONDITION when fewer than 4 points are given or no candidate in the radius range
/// explains at least min_inlier_ratio of the points (the message gives the radii seen, which tells
/// wrong units or a wrong recipe);
/// OUT_OF_RANGE when the refined radius leaves the range.
absl::StatusOr<SphereFit> FitSphere(const std::vector<Eigen::Vector3f>& points,
                                    const SphereFitOptions& options);

/// Algebraic least-squares sphere through all points (no robustness). Used for the units guess
/// and as a baseline. INVALID_ARGUMENT for fewer than 4 points or a degenerate configuration.
absl::StatusOr<SphereFit> FitSphereAlgebraic(const std::vector<Eigen::Vector3f>& points);

}  // namespace inkcell::scan
