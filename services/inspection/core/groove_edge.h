// The grooves' physical edge where their shoulders are soft, measured on the ball through the
// camera.
//
// The classical groove mask (segmentation.h) ends where a pixel is half as dark as the groove. A
// groove whose shoulders round into the panels fades out over its outer part, so that contour
// lies inside the physical edge: the mask is narrower than the recipe's groove and ink that fills
// the groove to its edge would read as overflow. Here the physical groove is the recipe's: the
// mask is widened on both sides by the same length on the ball's surface, half of (recipe width
// − the mask's mean width), so a shoulder's share of the cross-section is given back everywhere
// (the shoulders are one moulding, the same all over the ball).
//
// Lengths on the ball are mapped into the image through the camera, a pinhole of focal length f
// (px) looking at the ball's centre from D = R / sin α (tan α = outline radius / f): a disc of
// radius δ on the surface at depth z is an ellipse in the image, δ·f/z across the line of sight
// (tangential) and δ·f·(D cos θ − R)/z² along it (radial; θ the angle from the view direction).
// Without perspective (f → ∞) that is δ·s and δ·s·cos θ, s = outline radius / R.
//
// The mask's width on the ball: from every edge pixel the chord across the groove along the
// fraction's gradient (between its two 1/2 crossings, sub-pixel), in mm through the image scales
// along it; the median of the chords (crossings and junctions make long ones). On bands drawn
// with exact pixel areas it reads within 0.3 % (groove_edge_test); on the renderer's paper ball
// (480 × 360, grooves 7.3 px) its true groove mask reads 6.04 mm for 6 and the classical mask of
// a sharp groove 6.07.
//
//   const BallProjection p = BallProjection::FromOutline(cx, cy, radius_px, focal_px, 110.25);
//   absl::StatusOr<GrooveWidth> w = GrooveWidthOnBall(fraction, box, inspected, p);
//   GreyImage physical = WidenOnBall(fraction, box, p, 0.5 * (6.0 - w->median_mm));
#pragma once

#include <cstddef>

#include "absl/status/statusor.h"
#include "services/inspection/core/image.h"

namespace inkcell::inspection {

/// The ball as the camera sees it: image centre and outline radius (px), the camera's focal
/// length (px) and the ball's radius (mm).
class BallProjection {
 public:
  /// INVALID_ARGUMENT unless 0 < radius_px < focal_px and radius_mm > 0, all finite.
  static absl::StatusOr<BallProjection> FromOutline(double centre_x_px, double centre_y_px,
                                                    double radius_px, double focal_px,
                                                    double radius_mm);

  /// Image scales of a length on the ball's surface at image point (x, y) (px): tangential
  /// (across the line from the ball's centre) and radial, px per mm; `ux`, `uy` get the radial
  /// unit vector in the image. False where the point is off the ball.
  bool Scales(double x, double y, double* tangential, double* radial, double* ux, double* uy) const;
  /// px per mm at the ball's image centre.
  double centre_scale() const { return focal_px_ / (distance_mm_ - radius_mm_); }

 private:
  BallProjection(double cx, double cy, double f, double r_mm, double d_mm)
      : cx_(cx), cy_(cy), focal_px_(f), radius_mm_(r_mm), distance_mm_(d_mm) {}
  double cx_, cy_, focal_px_, radius_mm_, distance_mm_;
};

/// `fraction` (groove fraction in [0, 1], covering `box` of the image) widened on both sides of
/// every edge by `per_side_mm` on the ball's surface (the Minkowski sum with the image of a disc
/// of that radius, sampled at 32 directions and read bilinearly: an edge moves by its sub-pixel
/// amount). per_side_mm ≤ 0: a copy.
GreyImage WidenOnBall(const GreyImage& fraction, const PixelBox& box, const BallProjection& p,
                      double per_side_mm);

/// The chords across the grooves, mm on the ball.
struct GrooveWidth {
  double median_mm = 0;                       ///< the grooves' width
  double quartile1_mm = 0, quartile3_mm = 0;  ///< their spread (grooves: a few %; blobs: more)
  std::size_t chords = 0;
};

/// The width on the ball (mm) of the grooves in `fraction` (fractions or a 0/1 mask) at their
/// edge pixels inside `inspected` (a mask over `box`, the size of `fraction`): the median chord.
/// FAILED_PRECONDITION with fewer than 50 chords.
absl::StatusOr<GrooveWidth> GrooveWidthOnBall(const GreyImage& fraction, const PixelBox& box,
                                              const Mask& inspected, const BallProjection& p);

}  // namespace inkcell::inspection
