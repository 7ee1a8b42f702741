// The inspection stage (paper §3.10, DESIGN.md §7): a before/after image pair of one ball →
// registration → groove mask (before) and ink mask (after) → coverage, overflow, pass/fail.
//
//   InspectionOptions options = InspectionOptions::ForRecipe(recipe);
//   absl::StatusOr<InspectionResult> r = Inspect(before_photo, after_photo, options);
//   std::string json = InspectionReportJson(*r);       // {"coverage":..,"pass":..,...}
//
// Segmentation is classical by default (segmentation.h); with `model_path` an ONNX model
// (onnx_segmenter.h; the cell ships one in models/inspection/) makes both, on a window around the
// ball. Every mask is in the before image's pixel grid. Coverage is counted on the physical
// groove (the channel up to where the surface leaves the ball's sphere): the report's
// "coverage_definition". Something in front of the ball (a holder finger crossing its outline) is
// left out of the inspected disc; the report gives its share ("ball"."occluded_share"). Pairs the
// stage cannot judge are refused (refusal.h), never scored.
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "common/recipe.h"
#include "services/inspection/core/groove_model.h"
#include "services/inspection/core/image.h"
#include "services/inspection/core/ink_channel.h"
#include "services/inspection/core/metrics.h"
#include "services/inspection/core/onnx_segmenter.h"
#include "services/inspection/core/registration.h"
#include "services/inspection/core/segmentation.h"

namespace inkcell::inspection {

struct InspectionOptions {
  RegistrationOptions registration;
  BallOptions ball;
  GrooveOptions groove;
  InkOptions ink;
  Thresholds thresholds;
  /// Register a coloured ball (both photos colour, its specular-free share of the luma at
  /// least ink.min_groove_colour) on SpecularFreeGrey instead of the luma when the after image
  /// has more of it bright and neutral (a white ink).
  bool registration_specular_free = true;
  /// Classical segmentation of two colour photos: judge the grey form in which the ink darkens
  /// the grooves most (ink_channel.h), not always the (specular-free) luma.
  bool choose_ink_channel = true;
  InkChannelOptions ink_channel;
  /// The grooves found (classical or network) must be this share of the recipe's width on
  /// average (2 · area / outline length against groove.groove_width_mm in the image), else the
  /// pair is refused (groove_width). Soft, rounded groove edges read about 0.8 (the mask ends
  /// where the groove is half dark, inside its physical edge) and panels taken for groove
  /// change it too; sharp grooves read 0.95-1.02 on the renderer's looks.
  double min_groove_width_ratio = 0.9, max_groove_width_ratio = 1.15;
  /// The inspection camera's focal length (px, from its calibration); 0: unknown. With it,
  /// classical grooves narrower than min_groove_width_ratio whose edges show a soft shoulder
  /// are widened to the recipe's width on the ball (groove_edge.h) and judged; without it, or
  /// with no shoulder to see, they are refused (groove_width).
  double camera_focal_px = 0;
  /// A widened groove's added band must be darkened by at least this share of the groove's
  /// depth more than the image's blur darkens it beside a sharp edge: the shoulder the mask left
  /// out. A groove that is sharp but narrower than the recipe (a wrong recipe) shows none there,
  /// and a shoulder too narrow for the resolution none beyond the blur: both are refused.
  double min_shoulder_darkening = 0.05;
  /// The scan's grooves (frame B) and the calibrated camera with the ball's pose in it
  /// (groove_model.h). With both (classical segmentation), the groove is the physical band
  /// projected through the camera after the pose is fitted to the grooves found in the image —
  /// soft shoulders and unevenly lit walls do not move its edge — the ink is judged against it
  /// (each pixel's groove part at its own level in the before image), and a model that does not
  /// fit is refused (groove_model). The groove-width check then only refuses masks wider than
  /// max_groove_width_ratio. On the renderer's looks: sharp grooves within 0.5 pp, soft
  /// shoulders within 1.3 pp (overflow up to 2.7 %); the ink-edge check refuses more pairs
  /// (JPEG + blur, a two-colour ball) than on the observed mask.
  std::optional<GrooveModel> groove_model;
  std::optional<CameraModel> camera;
  GroovePoseOptions groove_pose;
  std::string model_path;  ///< ONNX model; empty = classical segmentation
  OnnxOptions onnx;
  /// Thresholds and groove size from a recipe.
  static InspectionOptions ForRecipe(const Recipe& recipe);
  absl::Status Validate() const;
};

struct InspectionResult {
  Registration registration;
  BallRegion ball;
  Mask groove;  ///< groove pixels (inside `inspected`)
  Mask ink;     ///< ink pixels (inside `inspected`)
  /// The ball's inspected disc ∩ pixels the after image covers, without what something in
  /// front of the ball (a holder) hides.
  Mask inspected;
  double occluded_share = 0;  ///< share of the inspected disc hidden by something in front
  /// The grooves' mean width found / the recipe's (InspectionOptions).
  double groove_width_ratio = 0;
  /// The grooves' edge the coverage is counted on: "observed" (where a pixel is half as dark
  /// as the groove), "recipe_width" (soft shoulders: the mask widened on the ball, below) or
  /// "scan_model" (the scan's grooves through the camera, InspectionOptions::groove_model).
  std::string groove_edge = "observed";
  /// With a groove model: the fitted pose (groove_model.h; the correction's rotation and
  /// translation, the rms offset from the grooves' centres and the samples used).
  std::optional<GroovePose> groove_pose;
  /// The observed mask's width on the ball, its median chord (GrooveWidthOnBall; set when the
  /// widening was tried).
  double groove_width_on_ball_mm = 0;
  double groove_widened_mm = 0;   ///< added on each side, mm on the ball
  double shoulder_darkening = 0;  ///< the added band's mean darkening share
  double blur_darkening = 0;      ///< what the image's blur alone would give a sharp edge there
  /// Per-pixel groove and ink fractions in [0, 1] the metrics count (classical segmentation:
  /// sub-pixel along the edges; ONNX: the network's sigmoid outputs), over `fraction_box` only
  /// (the ball's box; the network's window with ONNX): their pixel (x, y) is image pixel
  /// (x0 + x, y0 + y).
  GreyImage groove_fraction, ink_fraction;
  GreyImage covered_fraction;  ///< part of each pixel both groove and ink (≤ groove_fraction)
  PixelBox fraction_box;
  InkStats ink_stats;
  InspectionMetrics metrics;
  std::string segmentation = "classical";                  ///< or "onnx"
  std::vector<std::pair<std::string, double>> timings_ms;  ///< per step, in order
};

/// Runs the stage. INVALID_ARGUMENT for bad options or images of different sizes (naming both
/// sizes); a refusal (FAILED_PRECONDITION, refusal.h) when the pair cannot be judged: no ball,
/// ball out of view, no registration (another ball), too little overlap, clipped or dark,
/// too blurred, grooves not of the recipe's width; the model's errors with `model_path`. `polar`
/// (optional, the before image's size) marks the pixels near the poles for the per-region
/// breakdown.
absl::StatusOr<InspectionResult> Inspect(const Photo& before, const Photo& after,
                                         const InspectionOptions& options,
                                         const Mask* polar = nullptr);

/// The report JSON: {"coverage", "overflow_of_ink", "overflow_of_groove", "pass", "verdict",
/// "thresholds", "pixels" {...}, "regions" {"polar", "elsewhere"} (when given), "registration"
/// {"method", "correlation", "residual", "shift_px", "rotation_deg", "scale", "H_after_before"},
/// "ball" {...}, "segmentation", "timings_ms"}. Ratios are fractions.
std::string InspectionReportJson(const InspectionResult& result);

}  // namespace inkcell::inspection
