// Hand–eye calibration from point pairs (DESIGN.md §5.7): the rigid transform T_W_S that maps
// scanner coordinates (frame S) into robot base coordinates (frame W), from ≥ 3 points measured
// in both frames (the paper uses 10: a probe tip touched by the robot and seen by the scanner).
// Least squares by SVD (Kabsch), residual per pair and RMS, and rejection of pairs that disagree
// with the rest (a mis-touched point, a swapped row).
//
//   absl::StatusOr<std::vector<inkcell::planning::PointPair>> pairs =
//       inkcell::planning::ReadPointPairsCsv("calib/pairs.csv");
//   if (!pairs.ok()) return pairs.status();
//   absl::StatusOr<inkcell::planning::HandEyeResult> r =
//       inkcell::planning::CalibrateHandEye(*pairs, inkcell::planning::HandEyeOptions());
//   if (!r.ok()) return r.status();
//   Eigen::Vector3d p_W = r->T_W_S * p_S;   // r->rms_mm, r->rejected
//
// CSV format (one pair per line, millimetres):
//   # comment lines and blank lines are skipped; '#' also starts a trailing comment
//   x_s,y_s,z_s,x_w,y_w,z_w
//   12.5, -3.0, 410.2, 602.1, 88.0, 140.7
#pragma once

#include <string>
#include <vector>

#include "Eigen/Core"
#include "Eigen/Geometry"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace inkcell::planning {

/// One calibration point measured in both frames.
struct PointPair {
  Eigen::Vector3d p_s;  ///< the point in the scanner frame S, mm
  Eigen::Vector3d p_w;  ///< the same point in the robot base frame W, mm
};

/// Parses point pairs from CSV text (format in the file comment). The header line
/// `x_s,y_s,z_s,x_w,y_w,z_w` is required (exact names, in this order; spaces around names are
/// allowed). INVALID_ARGUMENT, naming `name_hint`, the 1-based line number and the column, for a
/// missing or wrong header, a wrong number of columns, a non-numeric or non-finite value; and for
/// fewer than 3 pairs.
absl::StatusOr<std::vector<PointPair>> ParsePointPairsCsv(absl::string_view text,
                                                          absl::string_view name_hint);

/// Reads and parses a point-pair CSV file (at most 64 MiB). NOT_FOUND if the file cannot be
/// opened; otherwise as ParsePointPairsCsv with the path as name.
absl::StatusOr<std::vector<PointPair>> ReadPointPairsCsv(const std::string& path);

/// Outlier rejection parameters.
struct HandEyeOptions {
  /// A pair is never rejected when its leave-one-out residual is at most this, mm (≥ 0). Keeps
  /// good pairs when the others agree almost perfectly (σ → 0).
  double outlier_floor_mm = 0.5;
  /// A pair is rejected when its leave-one-out residual exceeds this many robust σ of the other
  /// pairs' residuals (> 0). σ is the per-axis noise estimated from the median residual.
  double outlier_sigmas = 4.0;

  /// OK when both fields are finite and in range; otherwise INVALID_ARGUMENT naming the field.
  absl::Status Validate() const;
};

/// Calibration result.
struct HandEyeResult {
  /// Maps S coordinates into W: p_w ≈ T_W_S * p_s. A proper rigid transform (det R = +1).
  Eigen::Isometry3d T_W_S = Eigen::Isometry3d::Identity();
  /// ‖T_W_S·p_s − p_w‖ for every input pair (rejected ones included), mm, with the final
  /// transform; same order as the input.
  std::vector<double> residual_mm;
  /// Root-mean-square residual over the kept pairs, mm.
  double rms_mm = 0;
  /// Indices (into the input) of the pairs rejected as disagreeing with the rest, ascending.
  std::vector<int> rejected;
};

/// Estimates T_W_S from `pairs` (mm) by SVD (Kabsch, reflection-safe), then repeatedly rejects
/// the worst pair while at least 4 pairs are kept: for each kept pair i the transform is fitted
/// to the others, and i's residual under it, rᵢ, is compared with
/// max(outlier_floor_mm, outlier_sigmas·σ̂ᵢ), σ̂ᵢ = the other pairs' median residual / 1.538
/// (the median of a 3-D Gaussian residual's length is 1.538·σ), corrected for the fitted
/// degrees of freedom; the pair with the largest rᵢ / threshold above 1 is rejected and the loop
/// repeats. A pair whose removal would leave a degenerate set is not rejected.
///
/// INVALID_ARGUMENT for fewer than 3 pairs, non-finite coordinates (names the pair), invalid
/// options, or a degenerate configuration: all points coincident or collinear in either frame
/// (second singular value of the centred points below 1e-3 of the first) →
/// "degenerate (collinear) calibration points".
absl::StatusOr<HandEyeResult> CalibrateHandEye(const std::vector<PointPair>& pairs,
                                               const HandEyeOptions& options);

}  // namespace inkcell::planning
