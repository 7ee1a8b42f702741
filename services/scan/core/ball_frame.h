// The ball frame B: origin at the fitted sphere centre, X along the polar axis where the two
// great-circle groove rings cross, ring-1 in the XY plane, ring-2 in the XZ plane.
//
// Two estimators (seed paper §2.1.4 and DESIGN.md §4.7):
//  * kPca: the paper's — principal axes of the centred points (X first, Y second, Z = X × Y).
//    On a sphere the covariance is nearly isotropic, so these axes are close to arbitrary.
//  * kRings: fit the two great circles of the groove network (RANSAC on pairs of groove
//    directions, then least squares on the band), X = n₁ × n₂, Z = n₁.
// Both are scored with the same residual — the RMS distance (mm) of the groove points near the
// frame's two ring planes to those planes — and the lower one is chosen.
// Axis signs: each ring normal is flipped so that its largest scanner-frame component is positive,
// which makes the frame a deterministic function of the scan.
//
//   inkcell::scan::BallFrameResult f = inkcell::scan::EstimateBallFrame(centred, groove, r, {});
#pragma once

#include <string>
#include <vector>

#include "Eigen/Core"
#include "absl/status/statusor.h"

namespace inkcell::scan {

enum class FrameMethod { kPca, kRings };
const char* FrameMethodName(FrameMethod m);

struct BallFrameOptions {
  double groove_width_mm = 6.0;    ///< ring band width (recipe)
  int ransac_iterations = 300;     ///< draws per ring
  double min_ring_angle_deg = 60;  ///< ring-2's plane must be at least this far from ring-1's
  std::uint64_t seed = 1;
  absl::Status Validate() const;
};

struct FrameCandidate {
  FrameMethod method = FrameMethod::kRings;
  Eigen::Matrix3d R_S_B = Eigen::Matrix3d::Identity();  ///< columns: X, Y, Z of B in S
  double residual_mm = 0;               ///< ring residual, +inf when the frame explains no ring
  std::size_t ring_points[2] = {0, 0};  ///< groove points within the band of each ring plane
  bool valid = false;
};

struct BallFrameResult {
  FrameCandidate chosen;
  FrameCandidate pca;
  FrameCandidate rings;
  double ring_angle_deg = 0;  ///< angle between the fitted ring planes (90° on a standard ball)
};

/// `centred`: all cleaned points with the sphere centre at the origin (for PCA); `groove`: the
/// groove points, same frame; `radius_mm`: fitted radius. FAILED_PRECONDITION when neither
/// method yields a frame (e.g. no groove points).
absl::StatusOr<BallFrameResult> EstimateBallFrame(const std::vector<Eigen::Vector3f>& centred,
                                                  const std::vector<Eigen::Vector3f>& groove,
                                                  double radius_mm,
                                                  const BallFrameOptions& options);

}  // namespace inkcell::scan
