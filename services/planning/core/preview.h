// A picture of a plan for people: the unwrapped ball as a depth map with the ink curves drawn over
// it (`inkcell plan --preview plan.png`).
//
// The map is an equirectangular unwrapping of frame B about its X axis (the slicing axis, DESIGN
// §5): the polar angle θ = atan2(‖(y, z)‖, x) ∈ [0°, 180°] runs down (0° = the +X pole at the
// top), the azimuth φ = atan2(z, y) ∈ [−180°, 180°) runs right. Each map pixel is coloured by the
// mean depth below the fitted sphere, R − ‖p‖, of the scan points around it, like the seed paper's
// Fig. 4: the surface is yellow, the grooves blue, regions without scan points (holes) grey.
// Over it: each curve as a thick line in its own colour with arrowheads every ~60 mm in the ink
// direction and its ink order number at its start, the transitions as dashed white lines, the
// slicing nodes as small dots, optionally the layer boundaries, and the plan's self-check: each
// uncovered stretch of groove as a thick red line (start → centre → end; a groove end that meets
// nothing as a red ring) and each junction as a small white circle; around it: the title, θ/φ
// axes with ticks every 30°, a legend (order, name, closed/open, length, "uncovered: N
// stretches, L mm" in red when there are any) and the depth colour scale.
//
// Its own library (inkcell_planning_preview), linked by the CLI, the planning service's store and
// tests, not by the planning core.
//
//   inkcell::planning::PreviewInput in;
//   in.cloud_B = cleaned.points;  // scan points, frame B, mm
//   in.radius_mm = sphere.radius_mm;
//   in.curves = plan.curves;
//   in.transitions = plan.transitions;
//   in.uncovered = plan.coverage.uncovered;
//   in.junctions = plan.junctions;
//   in.title = "ball-0042.ply: 3 curves, 2 transitions";
//   INKCELL_RETURN_IF_ERROR(inkcell::planning::WritePlanPreview("plan.png", in, {}));
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/raster.h"
#include "services/planning/core/plan.h"

namespace inkcell::planning {

/// How the preview is drawn.
struct PreviewOptions {
  int width = 1440;  ///< map width in pixels (360° of φ); the image adds margins
  int height = 720;  ///< map height in pixels (180° of θ)
  double depth_range_mm =
      3.0;                   ///< colour scale: 0 = on the sphere (yellow) … this far below (blue)
  bool draw_layers = false;  ///< faint lines at the slicing layer boundaries θ = k·layer_step_deg
  double layer_step_deg = 3.6;  ///< slicing step Δθ, degrees (DESIGN §5)

  /// INVALID_ARGUMENT naming the field unless 360 ≤ width ≤ 8192, 180 ≤ height ≤ 4096,
  /// 0 < depth_range_mm ≤ 100 and 0.1 ≤ layer_step_deg ≤ 90.
  absl::Status Validate() const;
};

/// What the preview shows. Everything in frame B (origin at the fitted sphere centre), mm.
struct PreviewInput {
  std::vector<Eigen::Vector3f> cloud_B;  ///< cleaned scan points (may be empty: map all grey)
  double radius_mm = 0;                  ///< fitted sphere radius (> 0)
  std::vector<InkCurve> curves;          ///< in ink order: the first is numbered 1
  std::vector<Transition> transitions;   ///< drawn dashed
  std::vector<LayerNode> nodes;          ///< optional slicing nodes, drawn as small dots at `point`
  std::vector<UncoveredStretch> uncovered;  ///< the self-check's misses, drawn in red
  std::vector<Junction> junctions;          ///< where grooves meet, drawn as small white circles
  std::string title;                        ///< top line, e.g. file name and counts
};

/// Where the map lies in the preview image and how frame B maps onto it.
struct PreviewLayout {
  int image_width = 0, image_height = 0;  ///< size of the whole preview
  int map_x = 0, map_y = 0;               ///< image pixel of the map's top-left corner
  int map_width = 0, map_height = 0;      ///< = PreviewOptions::width, height

  /// Continuous map coordinates (pixel centres at integers, relative to map_x, map_y) of a
  /// direction in frame B (any non-zero length): x from φ, y from θ.
  Eigen::Vector2d MapPixel(const Eigen::Vector3d& p_B) const;
  /// The same in image coordinates (MapPixel + (map_x, map_y)).
  Eigen::Vector2d ImagePixel(const Eigen::Vector3d& p_B) const;
};

/// The layout of a preview drawn with `options` (assumed valid).
PreviewLayout ComputePreviewLayout(const PreviewOptions& options);

/// The colour curve `index` (0-based ink order) is drawn in; colours repeat after a dozen. None is
/// red: red is for what the plan does not cover.
Rgb PreviewCurveColor(std::size_t index);

/// The colour of uncovered stretches (their line cores are exactly this colour).
inline constexpr Rgb kPreviewUncoveredColor{255, 0, 0};

/// Renders the preview. INVALID_ARGUMENT for invalid options, a radius that is not a positive
/// finite number, or a non-finite scan, curve, transition, node, uncovered or junction point (the
/// message names it).
absl::StatusOr<Image> RenderPlanPreview(const PreviewInput& in, const PreviewOptions& options);

/// Renders the preview and writes it as a PNG at `path` (atomically: a failure leaves no file).
/// The errors of RenderPlanPreview and WritePng.
absl::Status WritePlanPreview(const std::string& path, const PreviewInput& in,
                              const PreviewOptions& options);

}  // namespace inkcell::planning
