// Registration of the after-inking image onto the before-inking image: a homography found by
// ECC (enhanced correlation coefficient, OpenCV's findTransformECC with MOTION_HOMOGRAPHY) on the
// coarse levels of an image pyramid, started from a phase-correlation shift estimate (ORB feature
// matching with RANSAC is the fallback for large offsets), then refined on the finer levels by a
// sparse, robust inverse-compositional Gauss-Newton (Lucas-Kanade) fit of the homography on the
// ball pixels with the strongest gradients that the ink did not change. ECC's correlation
// coefficient is invariant to a global gain and offset of the brightness, and the refinement fits
// a brightness gain that varies linearly across the image plus an offset, so a brighter after
// image (or light that moved a little with the camera) registers as well.
//
//   absl::StatusOr<Registration> r = RegisterImages(before_grey, after_grey, {});
//   if (!r.ok()) ...                     // FAILED_PRECONDITION: could not register, says why
//   Mask valid;
//   GreyImage after_in_before = WarpToBefore(after_grey, *r, &valid);
//
// Pixel coordinates as in image.h. H_after_before maps homogeneous pixel coordinates of the
// before image to the after image: the after pixel that shows what before pixel x shows.
#pragma once

#include <string>

#include "Eigen/Core"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "services/inspection/core/image.h"

namespace inkcell::inspection {

struct RegistrationOptions {
  bool enabled = true;        ///< false: identity (a camera trusted not to move)
  int coarse_width_px = 160;  ///< the pyramid's top level is at most this wide
  int finest_width_px = 170;  ///< ECC stops at the first level at most this wide (speed)
  /// The sparse refinement runs on each level below ECC's finest down to the first level at most
  /// this wide (0 = no refinement: ECC's homography is scaled up to full resolution).
  int refine_width_px = 1400;
  int refine_pixels = 16000;      ///< about this many pixels per refinement level (≥ 200)
  int refine_iterations = 8;      ///< Gauss-Newton iteration cap per refinement level
  int iterations_per_level = 40;  ///< ECC iteration cap per pyramid level
  /// ECC iteration cap at its finest level (it starts close).
  int fine_iterations = 40;
  /// ECC runs on high-passed images (each level minus its Gaussian blur of this σ, in that
  /// level's pixels; 0 = off): a smooth change of shading between the two images (the light
  /// moved with the camera) would otherwise pull the estimate.
  double highpass_sigma_px = 0.0;
  double epsilon = 1e-6;  ///< ECC convergence threshold on the parameter update
  /// Refuse (FAILED_PRECONDITION) when the final ECC correlation is below this.
  double min_correlation = 0.75;
  bool feature_fallback = true;  ///< try ORB + RANSAC when the phase-correlation start fails
  /// Refuse a homography whose scale (sqrt |det| of its linear part) is outside
  /// [1 / max_scale_change, max_scale_change].
  double max_scale_change = 1.5;
  /// Leave the changed (inked) pixels, found with ECC's estimate, out of the refinement, so the
  /// ink does not pull the estimate (the refinement's robust weights also discount changes).
  bool mask_changes = true;
  absl::Status Validate() const;
};

struct Registration {
  Eigen::Matrix3d H_after_before = Eigen::Matrix3d::Identity();  ///< see the header comment
  std::string method =
      "identity";  ///< "identity", "ecc" (phase-correlation start) or "features+ecc"
  /// Correlation coefficient in [−1, 1] of the before image and the registered after image:
  /// over the refinement's pixels when it ran, else ECC's final one.
  double correlation = 1.0;
  double residual = 0.0;  ///< 1 − correlation
  double shift_x_px = 0,
         shift_y_px =
             0;  ///< where the before image centre lands in the after image, minus the centre
  double rotation_deg = 0;  ///< rotation of the after image relative to the before image
  double scale = 1;         ///< sqrt |det| of the linear part
  int levels = 0;           ///< pyramid levels ECC and the refinement ran on
  int finest_level = 0;     ///< of them the finest: 0 = full resolution, 1 = half, ...
  int masked_px = 0;        ///< changed pixels found (at ECC's finest level), left out
  int refine_px = 0;        ///< pixels the refinement fitted at the finest level (0: it did not run
                            ///< or failed, and the homography is ECC's)
};

/// Where the ball is in each image (each mask in its own image; either may be null): the motion
/// is fitted on the ball alone. A backdrop that stays with the camera while the ball moves (a
/// textured cloth, a gradient) would otherwise pull the estimate towards no motion. Outside its
/// region each image is taken as its region's mean; the refinement fits only before pixels of
/// `before`'s region. Without regions the ball is what is brighter than a dark background.
struct RegistrationRegions {
  const Mask* before = nullptr;
  const Mask* after = nullptr;
};

/// Registers `after` onto `before` (same size). INVALID_ARGUMENT for mismatched or empty
/// images (or a region of another size); FAILED_PRECONDITION naming the residual when no start
/// converges to a correlation ≥ min_correlation with a plausible scale.
absl::StatusOr<Registration> RegisterImages(const GreyImage& before, const GreyImage& after,
                                            const RegistrationOptions& options,
                                            const RegistrationRegions& regions = {});

/// The after image resampled (bilinear) into the before image's pixel grid. `valid` (optional)
/// receives the pixels whose source lies inside the after image. With `box` (optional) only the
/// pixels inside it are resampled (and can be valid); the rest is 0.
GreyImage WarpToBefore(const GreyImage& after, const Registration& registration, Mask* valid,
                       const PixelBox* box = nullptr);

/// The same for a photo (every channel, same bit depth), e.g. for a learned segmenter; with `box`
/// only its pixels (clipped to the image) are resampled, the rest is black.
Photo WarpPhotoToBefore(const Photo& after, const Registration& registration,
                        const PixelBox* box = nullptr);

}  // namespace inkcell::inspection
