// Synthetic inspection images of a ball with exact ground truth: the renderer that knows the
// truth (issue 6). A pinhole camera looks at the simulator's ball model (the same groove circles
// as sim/scan/scan_simulator.h, frame B) under a directional light; the panels carry a pebble
// texture, the grooves are darker bands with shaded walls, and — in the after image — ink laid
// by the pen along a path: a line pen_width wide that wicks across the groove channel where the
// pen touches it, blobs where the pen stopped, nothing where a stretch was missed.
//
//   inkcell::render::PairOptions o;                    // 640 × 480, paper pattern
//   inkcell::render::BallModel ball = inkcell::render::BallFromPattern(sim::GroovePattern::kPaper);
//   inkcell::render::InkPath path = inkcell::render::PathFromCircles(ball);   // a perfect path
//   inkcell::render::OffsetPath(&path, ball.radius_mm, 1.5);                 // 1.5 mm sideways
//   absl::StatusOr<inkcell::render::RenderedPair> pair = inkcell::render::RenderPair(ball, path,
//   o);
//   // pair->before, pair->after: images; pair->groove, pair->ink: true masks (before frame);
//   // pair->truth: the metrics those masks give.
//
// Units mm, radians unless a name says deg; frames: B ball, C camera (x right, y down, z along
// the optical axis). Pixel (x, y) has its centre at (x, y) (image.h). Same options and seed ⇒
// identical images.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "Eigen/Geometry"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "services/inspection/core/groove_model.h"
#include "services/inspection/core/image.h"
#include "services/inspection/core/metrics.h"
#include "sim/scan/scan_simulator.h"

namespace inkcell::render {

/// The ball: a sphere of radius_mm with groove bands of groove_width_mm centred on circles.
struct BallModel {
  double radius_mm = 110.25;
  double groove_width_mm = 6.0;
  std::vector<sim::GrooveCircle> circles;  ///< centrelines, frame B
  /// The ball's rotation on its seat: a surface point p of the model (grooves, texture, ink) is
  /// at R_seat · p in frame B (the cell's). Identity as scanned; the after image of a ball
  /// re-seated between the two photos has a small rotation here (not an image homography).
  Eigen::Matrix3d R_seat = Eigen::Matrix3d::Identity();
};

/// The simulator's groove pattern as a ball model.
BallModel BallFromPattern(sim::GroovePattern pattern, double radius_mm = 110.25,
                          double groove_width_mm = 6.0);

/// A pinhole camera: intrinsics in pixels and the ball frame's pose in the camera frame.
struct Camera {
  int width = 640, height = 480;
  double fx = 800, fy = 800, cx = 319.5, cy = 239.5;
  Eigen::Isometry3d T_C_B = Eigen::Isometry3d::Identity();
};

struct CameraOptions {
  int width = 640, height = 480;  ///< pixels
  double focal_px = 0;            ///< 0: 1.6 × width (≈ 34° horizontal field of view)
  /// Direction from the ball centre to the camera, frame B (normalised). The default sees the
  /// +X pole about 40° from the image centre, so the polar region is in view.
  Eigen::Vector3d view_dir_B = Eigen::Vector3d(1.0, 0.9, 0.7);
  /// Frame B; projected across the view it is the image's y axis, i.e. it points *down* the image
  /// (MakeCamera: y = z × (z × −up_B)). Renders and the shipped model's data were made with it.
  Eigen::Vector3d up_B = Eigen::Vector3d(0, 0, 1);
  double ball_fraction = 0.75;  ///< ball diameter in the image / the smaller image side
  absl::Status Validate() const;
};

/// The camera looking at the ball centre from view_dir_B, at the distance that makes the ball
/// ball_fraction of the image.
Camera MakeCamera(const CameraOptions& options, double radius_mm);

/// The camera moved for the after image: the image shifted by (shift_x_px, shift_y_px) (a shift
/// of the principal point) and rotated by roll_deg about the optical axis — together a
/// homography of the image.
Camera MoveCamera(const Camera& camera, double shift_x_px, double shift_y_px, double roll_deg);

/// What the pen left: strokes (pen contact points while the valve was open, frame B, mm, each a
/// polyline ≤ 1 mm spacing; they are projected onto the sphere) and blobs (where the pen stopped
/// with the valve open).
struct InkPath {
  std::vector<std::vector<Eigen::Vector3d>> strokes;
  std::vector<Eigen::Vector3d> blobs;
};

/// A perfect path: every groove centreline, closed, sampled every `spacing_mm`.
InkPath PathFromCircles(const BallModel& ball, double spacing_mm = 0.5);

/// Moves every stroke point `offset_mm` sideways on the surface (to the left of the stroke's
/// direction, seen from outside the ball); blobs move with their nearest stroke point.
void OffsetPath(InkPath* path, double radius_mm, double offset_mm);

/// Removes the stretch [start_mm, start_mm + length_mm) of path length, counted along the
/// strokes in order (a stroke cut in the middle becomes two).
void MissStretch(InkPath* path, double start_mm, double length_mm);

/// How ink lies on the ball.
struct InkOptions {
  double pen_width_mm = 3.0;      ///< recipe pen diameter: width of the line on a flat panel
  double blob_diameter_mm = 6.0;  ///< a stop of the pen leaves a disc this wide
  /// Inside a groove the ink wicks across the channel wherever the pen's footprint touches it
  /// (over the footprint's length along the groove).
  bool wick_into_groove = true;
  absl::Status Validate() const;
};

/// A further light: direction towards it (frame C) and its intensity relative to `light`.
struct ExtraLight {
  Eigen::Vector3d dir_C = Eigen::Vector3d(0.6, -0.3, -1.0);
  double intensity = 0.5;
};

/// What the camera sees behind the ball (camera-fixed: it fills the field of view).
enum class Backdrop {
  kUniform,   ///< background_rgb
  kGradient,  ///< background_rgb at the image top to background2_rgb at the bottom
  kTextured,  ///< cloth-like: background_rgb and background2_rgb mixed by a few waves
};

/// A holder finger in front of the ball (a cylinder of radius_mm with a round tip at tip_B,
/// running from the tip along axis_B), frame B of the cell: it occludes the ball where it
/// crosses it, and the truth masks leave those pixels out. HolderInFront places one.
struct Holder {
  bool enabled = false;
  Eigen::Vector3d tip_B = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis_B = Eigen::Vector3d::UnitZ();
  double radius_mm = 15;
  Eigen::Vector3d rgb = Eigen::Vector3d(0.45, 0.45, 0.47);
};

/// Optics and sensor, applied to the shaded image (in this order): defocus (Gaussian), motion
/// blur (a line kernel), vignetting, exposure gain, Gaussian noise (LookOptions::noise_sigma),
/// quantisation, JPEG compression.
struct SensorOptions {
  double defocus_sigma_px = 0;  ///< Gaussian blur, px (0: none)
  double motion_blur_px = 0;    ///< length of the motion streak, px (0: none)
  double motion_blur_deg = 0;   ///< its direction in the image
  double vignetting = 0;        ///< relative fall-off at the image corners, [0, 0.9]
  double exposure = 1;          ///< gain on the sensor signal
  int jpeg_quality = 0;         ///< 1..100: JPEG round trip (8-bit only); 0: none
  absl::Status Validate() const;
};

/// Light, materials, texture and sensor.
struct LookOptions {
  Eigen::Vector3d light_dir_C = Eigen::Vector3d(-0.35, -0.5, -1.0);  ///< towards the light, C
  double light = 1.0;                    ///< intensity (the after image may be brighter)
  double ambient = 0.3;                  ///< share of light that is ambient
  std::vector<ExtraLight> extra_lights;  ///< at most 2 more
  /// A ring light around the lens (light from the camera's direction), relative to `light`.
  double ring_light = 0;
  Eigen::Vector3d panel_rgb = Eigen::Vector3d(0.80, 0.40, 0.16);  ///< orange rubber albedo
  /// Two-colour ball: the panels inside the first groove circle have panel2_rgb.
  bool two_colour = false;
  Eigen::Vector3d panel2_rgb = Eigen::Vector3d(0.85, 0.80, 0.70);
  Eigen::Vector3d groove_rgb = Eigen::Vector3d(0.30, 0.15, 0.07);
  /// Soft groove edges: over this outer part of each side of the channel the groove rounds
  /// into the panel (albedo and slope fade out towards the physical edge, where the truth mask
  /// ends). 0: a sharp edge.
  double groove_edge_soft_mm = 0;
  Eigen::Vector3d ink_rgb = Eigen::Vector3d(0.035, 0.035, 0.04);
  double ink_gloss = 2.0;  ///< the ink's highlight strength relative to `specular` (matte < 1)
  Backdrop backdrop = Backdrop::kUniform;
  Eigen::Vector3d background_rgb = Eigen::Vector3d(0.05, 0.05, 0.06);
  Eigen::Vector3d background2_rgb = Eigen::Vector3d(0.20, 0.20, 0.22);
  double backdrop_wave_px = 40;  ///< wavelength of the textured backdrop
  Holder holder;
  double pebble_contrast = 0.12;  ///< relative albedo variation of the pebble texture
  double pebble_size_mm = 2.5;    ///< texture wavelength
  double specular = 0.08;         ///< Blinn highlight strength
  double shininess = 40;          ///< Blinn exponent
  double noise_sigma = 0.006;     ///< Gaussian sensor noise, fraction of full scale
  SensorOptions sensor;
  int supersample = 2;  ///< samples per pixel per axis (anti-aliasing)
  int bit_depth = 8;    ///< 8 or 16
  absl::Status Validate() const;
};

/// A holder finger hanging into the view from below, in front of the ball as `camera` sees it:
/// its axis x_frac ball radii right of the ball's centre in the image, its tip tip_frac radii
/// below it (negative: above), radius_frac radii thick. Frame B.
Holder HolderInFront(const Camera& camera, double ball_radius_mm, double x_frac, double tip_frac,
                     double radius_frac);

/// The image and the masks of one view. Masks test the pixel centre.
struct RenderedView {
  inspection::Photo image;      ///< RGB
  inspection::Mask visible;     ///< the ball's silhouette
  inspection::Mask groove;      ///< visible groove pixels
  inspection::Mask ink;         ///< visible inked pixels
  inspection::Mask polar;       ///< visible pixels within 30° of a pole (±X of B)
  inspection::Mask silhouette;  ///< the ball's disc as if nothing occluded it
};

/// Renders one view; `ink` may be null (a before image). `seed` drives the texture phases (keep
/// it the same for the two images of a pair) and `noise_stream` the sensor noise.
absl::StatusOr<RenderedView> RenderView(const BallModel& ball, const Camera& camera,
                                        const InkPath* ink, const InkOptions& ink_options,
                                        const LookOptions& look, std::uint64_t seed,
                                        std::uint64_t noise_stream, bool image = true);

struct PairOptions {
  CameraOptions camera;
  /// A calibrated camera fixed in the cell (intrinsics and the ball's pose in it), used instead
  /// of MakeCamera(camera, radius) — the simulated cell's station camera; its size must be
  /// camera.width × camera.height.
  std::optional<Camera> fixed_camera;
  LookOptions look;
  InkOptions ink;
  double after_shift_x_px = 0, after_shift_y_px = 0;  ///< camera motion for the after image
  double after_roll_deg = 0;
  double after_brightness = 1.0;  ///< light factor of the after image
  double after_exposure = 1.0;    ///< sensor gain factor of the after image
  /// The ball re-seated between the two photos: rotated by after_reseat_deg about
  /// after_reseat_axis_B through its centre (0: not moved).
  double after_reseat_deg = 0;
  Eigen::Vector3d after_reseat_axis_B = Eigen::Vector3d(0.3, 1.0, 0.2);
  double roi_fraction = 0.92;  ///< as inspection::BallOptions::roi_fraction
  std::uint64_t seed = 1;
  absl::Status Validate() const;
};

/// The true metrics of a pair, from the true masks in the before image's frame.
struct PairTruth {
  inspection::RegionMetrics visible;  ///< over the whole visible ball
  inspection::RegionMetrics roi;  ///< over the inspected disc (centroid, roi_fraction · radius)
  inspection::RegionMetrics roi_polar, roi_elsewhere;
  double centre_x_px = 0, centre_y_px = 0, radius_px = 0;  ///< true silhouette
};

struct RenderedPair {
  inspection::Photo before, after;
  inspection::Mask groove, ink, polar, roi;  ///< truth, before frame
  PairTruth truth;
  Camera before_camera, after_camera;
};

/// The before view of a pair (no ink, the unmoved camera). It depends only on the ball,
/// options.camera, options.look and options.seed, so pairs that share those can share it.
absl::StatusOr<RenderedView> RenderBefore(const BallModel& ball, const PairOptions& options);

/// Renders the before image (no ink) and the after image (ink along `path`, moved camera,
/// brighter light), plus the truth in the before frame. `before` (optional) is what
/// RenderBefore(ball, options) returned for the same ball, camera, look and seed: it is used
/// instead of rendering the before view again. `truth_ink` (optional) is the true ink mask in the
/// before frame for the same ball, camera, ink options and path — the `ink` of a pair rendered
/// with the unmoved camera — used instead of rendering it again when the camera moved.
absl::StatusOr<RenderedPair> RenderPair(const BallModel& ball, const InkPath& path,
                                        const PairOptions& options,
                                        const RenderedView* before = nullptr,
                                        const inspection::Mask* truth_ink = nullptr);

/// The ball's grooves as the inspection's groove model (groove_model.h): each circle a closed
/// polyline with points `spacing_mm` apart, frame B (the seat's rotation applied).
inspection::GrooveModel GrooveModelOf(const BallModel& ball, double spacing_mm = 1.0);
/// The camera as the inspection's camera model.
inspection::CameraModel CameraModelOf(const Camera& camera);

/// The homography H_after_before (homogeneous pixels of the before image → the after image) of
/// a camera moved by MoveCamera: K_after · R_roll · K_before⁻¹ (exact for a pure rotation about
/// the optical centre and a principal-point shift).
Eigen::Matrix3d TrueHomography(const Camera& before, const Camera& after);

}  // namespace inkcell::render
