// Smoothing cubic B-spline curves for the planning stage (DESIGN.md §5.5): a least-squares fit,
// not an interpolation, of a groove curve's path points, so scan noise is not copied into the
// pen path; then arc-length resampling into the points the motion stage follows.
//
// Parameter u is arc length in millimetres along the data's chord polygon (chord-length
// parameterisation), u ∈ [0, domain_length()]. Open curves use clamped uniform knots (the curve
// starts at u = 0 near the first data point and ends at u = L near the last); closed curves use
// periodic uniform knots (C² across the seam, the closing chord from the last point back to the
// first is part of the parameter domain). Points are in whatever frame the caller uses (the ball
// frame B in the planner); all lengths are mm.
//
//   inkcell::planning::BSplineOptions options;            // 10 mm knot spacing
//   absl::StatusOr<inkcell::planning::CubicBSpline> curve =
//       inkcell::planning::CubicBSpline::Fit(ring_points_B, /*closed=*/true, options);
//   if (!curve.ok()) return curve.status();
//   for (const inkcell::planning::CurveSample& s : curve->Resample(/*max_spacing_mm=*/1.0)) {
//     // s.point (mm), s.tangent (unit), s.u (mm of parameter)
//   }
#pragma once

#include <vector>

#include "Eigen/Core"
#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace inkcell::planning {

/// Fitting parameters.
///
/// The fit minimises, over the control points,
///   E = (1/m)·Σᵢ ‖C(uᵢ) − pᵢ‖²  +  (ℓ^2k / L)·∫₀ᴸ ‖C⁽ᵏ⁾(u)‖² du
/// (m data points, L = domain length, k = penalty_order) with the smoothing length
///   ℓ = 10 · h · smoothing^¼,   h = L / segments ≈ knot_spacing_mm   (ℓ = h at the default).
/// Both terms are averages in mm², so the result does not depend on the point density or on the
/// curve's length: a 50 mm arc and a 700 mm ring are smoothed over the same ℓ (≈ 10–12 mm), and
/// scaling the points and the knot spacing by s scales the curve by s. Roughly, noise is
/// averaged over ±ℓ of arc, and features much shorter than ℓ are smoothed away.
///
/// penalty_order 2 is the classic bending energy ∫‖C''‖² (the penalty term is then
/// smoothing·(10h)⁴/L·∫‖C''‖²). It pulls curves towards straight lines: a circle of radius R
/// shrinks by ≈ (ℓ/R)⁴·R (0.008 mm at R = 108.5 mm, 0.08 mm at R = 50 mm) and, worse, a free end
/// of an open curve is straightened (natural-spline condition C'' = 0 there), which moves the
/// end by ≈ ℓ²/R (0.8 mm on a 108.5 mm groove). The default order 4 penalises the jumps J of
/// C''' at the knots, Σ‖J‖²/h ≈ ∫‖C''''‖² (the P-spline penalty on 4th differences of the
/// control points): locally cubic curves pass unchanged, so circles keep their radius and open
/// ends stay in place (both biases < 0.01 mm on a 108.5 mm arc) for the same noise reduction.
/// Order 3 (∫‖C'''‖²) is in between (ends move ≈ 0.07 mm along the curve).
struct BSplineOptions {
  /// Target arc length between knots, mm (> 0). Segments = max(min_segments,
  /// round(L / knot_spacing_mm)), at most one segment per data point.
  double knot_spacing_mm = 10.0;
  /// Smoothing strength, dimensionless (finite, ≥ 0; see above). 0 gives a plain least-squares
  /// fit (a negligible regularisation keeps the system definite).
  double smoothing = 1e-4;
  /// Derivative order k of the roughness penalty: 2, 3 or 4 (see above).
  int penalty_order = 4;
  /// Lower bound on the number of polynomial segments (1…100000; closed curves use at least 4).
  int min_segments = 4;

  /// OK when every field is finite and in range; otherwise INVALID_ARGUMENT naming the field
  /// and its value.
  absl::Status Validate() const;
};

/// One resampled point of a curve.
struct CurveSample {
  double u = 0;             ///< curve parameter, mm (chord-length scale)
  Eigen::Vector3d point;    ///< C(u), mm, frame of the fitted points
  Eigen::Vector3d tangent;  ///< unit tangent C'(u)/‖C'(u)‖, direction of increasing u
};

/// A cubic B-spline curve C: [0, L] → R³ with uniform knots (clamped when open, periodic when
/// closed). Immutable once fitted; copyable.
class CubicBSpline {
 public:
  /// Fits a smoothing cubic B-spline to `points` (mm, ordered along the curve).
  ///
  /// For `closed` curves the first point must not be repeated at the end; if it is (last point
  /// within 1e-9 of the first, relative to the extent), the repeat is dropped. INVALID_ARGUMENT
  /// for fewer than 4 points (open) / 5 points (closed, after dropping a repeat), a non-finite
  /// coordinate (names the index), all points coincident, or invalid `options`.
  static absl::StatusOr<CubicBSpline> Fit(const std::vector<Eigen::Vector3d>& points, bool closed,
                                          const BSplineOptions& options);

  /// C(u), mm. u outside [0, L] is clamped (open) or wrapped modulo L (closed).
  Eigen::Vector3d Evaluate(double u) const;
  /// d^order C / du^order at u (order 0…3; order 1 in mm/mm, i.e. ≈ unit length; order 2 in
  /// 1/mm; orders > 3 are zero, negative orders are treated as 0). u clamped/wrapped as in
  /// Evaluate. At an interior knot the derivative of order 3 is the right-hand one.
  Eigen::Vector3d Derivative(double u, int order = 1) const;

  /// L: the parameter domain length, mm of chord length of the data polygon (closing chord
  /// included for closed curves). Close to, but not exactly, the curve's arc length.
  double domain_length() const { return length_; }
  /// Whether the curve is periodic (closed).
  bool closed() const { return closed_; }
  /// Number of polynomial segments (knot spans inside [0, L]).
  int segments() const { return segments_; }
  /// Control points, mm: segments + 3 of them for an open curve, `segments` for a closed one
  /// (index j is used cyclically).
  const std::vector<Eigen::Vector3d>& control_points() const { return control_; }
  /// The full knot vector in u (mm), control_points().size() + 4 values for an open curve
  /// (0 and L repeated 4 times); for a closed curve the uniform knots from −3h to L + 3h
  /// (segments + 7 values, h = L / segments).
  std::vector<double> knots() const { return knots_; }

  /// Samples at uniform arc length (computed numerically) so that consecutive points are at
  /// most `max_spacing_mm` apart (and, unless the curve is shorter than that, at least about
  /// half of it). An open curve's samples include both ends; a closed curve's do not repeat the
  /// start (the last sample is followed by the first). Empty when `max_spacing_mm` is not a
  /// positive finite number or would need more than 10⁸ samples.
  std::vector<CurveSample> Resample(double max_spacing_mm) const;

  /// Arc length of the curve over its whole domain, mm (numerical quadrature).
  double ArcLength() const;

  /// Largest distance from `points` (mm) to the curve (closest-point search), mm; 0 when
  /// `points` is empty.
  double MaxDeviation(const std::vector<Eigen::Vector3d>& points) const;
  /// Root-mean-square distance from `points` (mm) to the curve, mm; 0 when `points` is empty.
  double RmsDeviation(const std::vector<Eigen::Vector3d>& points) const;
  /// Parameter u (mm) of the point of the curve closest to `p` (mm) (local refinement of the
  /// closest of a few samples per segment).
  double ClosestParameter(const Eigen::Vector3d& p) const;

 private:
  CubicBSpline() = default;

  // Index s of the knot span containing u (already clamped/wrapped), knots_[s] ≤ u < knots_[s+1].
  int Span(double u) const;
  // u clamped (open) or wrapped (closed) into [0, L].
  double Normalize(double u) const;
  // Control point index for the unwrapped index j (cyclic for closed curves).
  int ControlIndex(int j) const { return closed_ ? ((j % segments_) + segments_) % segments_ : j; }
  // Arc-length table: cumulative arc length at sub-sampled parameters.
  void ArcLengthTable(std::vector<double>* u, std::vector<double>* s) const;
  // ∫ₐᵇ ‖C'(u)‖ du by 5-point Gauss–Legendre (a, b inside one span).
  double SpeedIntegral(double a, double b) const;
  // Closest-point seeds: kSubSteps curve points per span at uniform u.
  std::vector<Eigen::Vector3d> SeedPoints() const;
  // ClosestParameter with precomputed seeds.
  double Closest(const Eigen::Vector3d& q, const std::vector<Eigen::Vector3d>& seeds) const;

  bool closed_ = false;
  double length_ = 0;
  int segments_ = 0;
  std::vector<double> knots_;
  std::vector<Eigen::Vector3d> control_;
};

}  // namespace inkcell::planning
