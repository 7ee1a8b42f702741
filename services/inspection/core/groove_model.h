// The physical groove from the scan, seen through the calibrated inspection camera.
//
// The grooves' physical edge cannot be had from the before image alone: where a groove's
// shoulders round into the panels the image turns dark inside the edge, and under a directional
// light the lit wall's shoulder reads narrower than the shaded one's (groove_edge.h). The cell
// knows every ball's grooves in 3D — the scan's centrelines in the ball frame B — and the
// camera's intrinsics and pose; the physical groove is then the band within half the groove's
// width of a centreline on the ball's surface, projected into the image.
//
// The pose of the ball in the camera (T_C_B) is known from the calibration and the turntable
// only to a degree or a few mm; a groove width is 4-6 mm. FitGroovePose corrects it from the
// image: centreline samples are projected, the observed groove fraction's centre is measured
// across each (the centroid of its profile along the projected normal; a soft or unevenly lit
// shoulder narrows a band but hardly moves its centre), and the ball's rotation about its centre
// and its translation are fitted to put every sample on its band's centre (Gauss-Newton, Huber
// weights; samples near a junction, near the limb, outside the inspected disc or whose profile is
// no band are left out). It says how well the model fits (rms px, samples) so a wrong model or
// pose is refused, never used.
//
//   GrooveModel model{.radius_mm = 110.25, .groove_width_mm = 6, .centrelines_B = ...};
//   absl::StatusOr<GroovePose> pose = FitGroovePose(fraction, box, inspected, model, prior, {});
//   GreyImage physical = PhysicalGrooveFraction(model, pose->camera, box);   // area fractions
//
// Units mm, radians unless a name says deg; frames B (ball) and C (camera: x right, y down, z
// along the optical axis); pixel (x, y) has its centre at (x, y) (image.h).
#pragma once

#include <string>
#include <vector>

#include "Eigen/Geometry"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "services/inspection/core/image.h"

namespace inkcell::inspection {

/// The ball's grooves: a sphere of radius_mm about B's origin with groove bands groove_width_mm
/// wide centred on the centrelines (polylines in B, points ≤ 2 mm apart, on or near the sphere).
struct GrooveModel {
  double radius_mm = 0;
  double groove_width_mm = 0;
  std::vector<std::vector<Eigen::Vector3d>> centrelines_B;
  std::vector<bool> closed;  ///< per centreline: its last point joins its first
  /// INVALID_ARGUMENT unless the sizes are positive and finite, every centreline has ≥ 2 finite
  /// points within 10 % of the radius from the sphere, and `closed` has one entry each.
  absl::Status Validate() const;
};

/// A pinhole camera: intrinsics (px) and the pose of the ball frame in the camera frame.
struct CameraModel {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  Eigen::Isometry3d T_C_B = Eigen::Isometry3d::Identity();
  /// INVALID_ARGUMENT unless the intrinsics are finite, fx, fy > 0, and the ball's centre lies in
  /// front of the camera.
  absl::Status Validate() const;
};

/// The inspection station's calibrated camera, fixed in the cell: intrinsics (px), image size
/// and its pose in the robot base frame W (T_W_C maps camera coordinates into W; C: x right,
/// y down, z along the optical axis). With the ball's pose in W at the photos (the turntable at
/// the park angle; the motion service reports it per trajectory) it gives the camera model:
///
///   CameraModel cam = CameraCalibration{...}.ModelFor(T_W_B);   // T_C_B = T_W_C⁻¹ · T_W_B
struct CameraCalibration {
  int width = 0, height = 0;  ///< the images' size, px (a pair of another size is refused)
  double fx = 0, fy = 0, cx = 0, cy = 0;
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
  /// INVALID_ARGUMENT unless the size is 16..20000 px each way, the intrinsics finite with
  /// fx, fy > 0, and T_W_C finite and rigid.
  absl::Status Validate() const;
  /// The camera model of a ball at T_W_B (INVALID_ARGUMENT when the ball is not in front).
  absl::StatusOr<CameraModel> ModelFor(const Eigen::Isometry3d& T_W_B) const;
};

/// {"width", "height", "fx", "fy", "cx", "cy", "T_W_C": 4 × 4 rows, mm}. INVALID_ARGUMENT
/// naming the field (and, for Read, the file) for a malformed file.
absl::StatusOr<CameraCalibration> ParseCameraCalibration(absl::string_view json);
absl::StatusOr<CameraCalibration> ReadCameraCalibration(const std::string& path);
std::string CameraCalibrationJson(const CameraCalibration& calibration);

/// The scan's grooves as a groove model: the planned ink curves' contact points (frame B, on the
/// groove floor) moved out onto the sphere and thinned to about `spacing_mm` (≤ 2 mm), with the
/// ball's fitted radius and the recipe's groove width. INVALID_ARGUMENT when the result does not
/// validate (no curve of two points, a point far from the sphere).
absl::StatusOr<GrooveModel> GrooveModelFromCurves(
    const std::vector<std::vector<Eigen::Vector3d>>& points_B, const std::vector<bool>& closed,
    double radius_mm, double groove_width_mm, double spacing_mm = 1.5);

/// JSON files (the renderer writes both for its pairs; a cell writes them from its scan and its
/// calibration): {"radius_mm", "groove_width_mm", "centrelines_B": [[[x, y, z], ...], ...],
/// "closed": [true, ...]} and {"fx", "fy", "cx", "cy", "T_C_B": 4 × 4 rows}. INVALID_ARGUMENT
/// naming the field for a malformed file; the reading errors of file_util.h otherwise.
absl::StatusOr<GrooveModel> ReadGrooveModel(const std::string& path);
absl::StatusOr<CameraModel> ReadCameraModel(const std::string& path);
/// The same from a file's text (INVALID_ARGUMENT naming the field; no path in the message).
absl::StatusOr<GrooveModel> ParseGrooveModel(absl::string_view json);
absl::StatusOr<CameraModel> ParseCameraModel(absl::string_view json);
std::string GrooveModelJson(const GrooveModel& model);
std::string CameraModelJson(const CameraModel& camera);

struct GroovePoseOptions {
  double sample_mm = 1.0;        ///< centreline samples this far apart
  int iterations = 15;           ///< Gauss-Newton steps at most
  double max_view_deg = 70;      ///< samples seen more obliquely than this are left out
  double junction_widths = 1.5;  ///< samples this many widths from another groove: left out
  double max_rotation_deg = 5;   ///< a correction larger than this is refused
  double max_shift_mm = 10;      ///< as is a translation of the ball's centre larger than this
  int min_samples = 60;          ///< fewer usable samples: refused
  /// Of the samples in view on the inspected disc, at least this share must lie on a band in
  /// the image (the others: junction-free grooves the image does not show — another ball's).
  double min_seen_share = 0.75;
  double max_rms_widths = 0.12;  ///< rms offset from the bands' centres, groove widths
  /// How far the camera model is trusted (one standard deviation of the calibration's error,
  /// per axis) against the bands' centres measured to residual_px: the fit minimises both
  /// together, so where the image cannot tell two poses apart the nearer one wins.
  double prior_rotation_deg = 1.0;
  double prior_shift_mm = 3.0;
  double residual_px = 0.25;
  /// The ink-edge check (InkOptions::min_edge_darkening) looks only where the ball's surface is
  /// seen within this of its normal: nearer the limb a groove's walls take its edge pixels
  /// and the foreshortened band is a few pixels wide, so ink that fills the groove reads there
  /// as ink leaving bare strips (a ball whose grooves in view lie mostly near the limb was
  /// refused at 0.77 for ink that fills them).
  double edge_check_view_deg = 60;
  absl::Status Validate() const;
};

/// The fitted pose and how well the model fits the image there.
struct GroovePose {
  CameraModel camera;          ///< the prior with the fitted T_C_B
  double rotation_deg = 0;     ///< the correction's rotation of the ball about its centre
  double shift_mm = 0;         ///< and its translation of the centre
  double rms_px = 0;           ///< rms offset of the samples from their bands' centres
  double groove_width_px = 0;  ///< the mean projected groove width over the samples
  int samples = 0;             ///< samples used in the last step
  double seen_share = 0;       ///< their share of the samples in view on the inspected disc
  int iterations = 0;
};

/// Fits the ball's pose in the camera to the observed grooves: `fraction` is the observed groove
/// fraction over `box` of the image (the classical segmentation's), `inspected` a mask over the
/// same box (samples outside are not used); `prior` the calibrated camera. FAILED_PRECONDITION
/// when too few samples are usable, the fit does not settle within the rms bound, or the
/// correction exceeds its bounds (the model is another ball's, or the prior is wrong);
/// INVALID_ARGUMENT for invalid inputs.
absl::StatusOr<GroovePose> FitGroovePose(const GreyImage& fraction, const PixelBox& box,
                                         const Mask& inspected, const GrooveModel& model,
                                         const CameraModel& prior,
                                         const GroovePoseOptions& options);

/// The physical groove's share of every pixel of `box` (its size; 0 off the ball): the part of
/// the pixel whose line of sight meets the sphere within groove_width / 2 of a centreline (4 × 4
/// samples in pixels the band's edge crosses, the pixel centre elsewhere).
GreyImage PhysicalGrooveFraction(const GrooveModel& model, const CameraModel& camera,
                                 const PixelBox& box);

/// The pixels of a width × height image, within `box`, whose line of sight meets the sphere of
/// `radius_mm` about B's origin at most `max_view_deg` from its normal (the rest of the image:
/// not set).
Mask SeenWithin(const CameraModel& camera, double radius_mm, int width, int height,
                const PixelBox& box, double max_view_deg);

}  // namespace inkcell::inspection
