// The scan stage (DESIGN.md §4): raw scan → cleaned cloud → sphere → ball frame → groove points.
//
// Steps, each with its own options struct (defaults are the seed paper's values):
//   1. validate (finite, count) and decide units (mm, m, or auto from the fitted radius)
//   2. voxel downsampling, 3. radius statistical outlier removal, 4. sphere fit (RANSAC +
//   trimmed refinement), 5. centring, 6. groove points + clustering, 7. ball frame.
//
//   absl::StatusOr<inkcell::Recipe> recipe = inkcell::LoadRecipe("size5");
//   inkcell::scan::ScanOptions options = inkcell::scan::ScanOptions::ForRecipe(*recipe);
//   absl::StatusOr<inkcell::scan::ScanResult> r = inkcell::scan::RunScanStage(cloud, options);
//   // r->sphere.center (frame S, mm), r->T_S_B, r->groove_B (frame B, mm)
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "Eigen/Geometry"
#include "absl/status/statusor.h"
#include "common/point_cloud.h"
#include "common/recipe.h"
#include "services/scan/core/ball_frame.h"
#include "services/scan/core/groove_extractor.h"
#include "services/scan/core/outlier_filter.h"
#include "services/scan/core/sphere_fit.h"
#include "services/scan/core/voxel_filter.h"

namespace inkcell::scan {

/// Units of the input coordinates.
enum class Units { kAuto, kMillimetres, kMetres };
/// "auto", "mm", "m" → Units; INVALID_ARGUMENT otherwise.
absl::StatusOr<Units> ParseUnits(absl::string_view text);
const char* UnitsName(Units u);

struct ScanOptions {
  Units units = Units::kAuto;
  std::size_t max_points = 20'000'000;  ///< refuse larger clouds (INVALID_ARGUMENT)
  std::size_t min_points = 1000;        ///< refuse smaller clouds (INVALID_ARGUMENT)
  VoxelOptions voxel;
  OutlierOptions outliers;
  SphereFitOptions sphere;
  /// Grooves relative to the local panel surface (DESIGN §4.6); false: the seed paper's band below
  /// the fitted sphere (δ = groove.depth_threshold_mm).
  bool grooves_relative_to_panels = true;
  LocalSurfaceOptions surface;
  GrooveOptions groove;  ///< on the cleaned voxel cloud (for the ball frame)
  /// Groove points for planning from the full-resolution scan instead of the voxel centroids:
  /// about 7× denser, which is what the centreline estimate needs (see path_points.h).
  bool dense_grooves = true;
  GrooveOptions dense_groove = DenseGrooveDefaults();
  BallFrameOptions frame;

  static GrooveOptions DenseGrooveDefaults() {
    GrooveOptions g;
    g.max_depth_mm = 4.0;
    g.min_neighbors = 1;
    g.neighbor_cell_mm = 1.5;
    return g;
  }

  /// Options with the recipe's radius range and groove width filled in.
  static ScanOptions ForRecipe(const Recipe& recipe);
  absl::Status Validate() const;
};

/// Diagnostics: points in/out per step.
struct ScanCounts {
  std::size_t input = 0;
  std::size_t after_voxel = 0;
  std::size_t after_outliers = 0;
  std::size_t removed_sparse = 0;
  std::size_t removed_statistic = 0;
  std::size_t sphere_inliers = 0;
  std::size_t surface_cells = 0;           ///< local panel-surface fits
  std::size_t surface_cells_unfitted = 0;  ///< cells with too few panel points around them
  std::size_t groove_candidates = 0;
  std::size_t groove_points = 0;
  std::size_t groove_clusters = 0;
  std::size_t dense_groove_points = 0;  ///< full-resolution groove points (0 when not asked)
};

/// Wall time per step, ms.
struct ScanTimings {
  double units_ms = 0, voxel_ms = 0, outliers_ms = 0, sphere_ms = 0, groove_ms = 0, frame_ms = 0,
         total_ms = 0;
};

struct ScanResult {
  Units units_detected = Units::kMillimetres;
  std::string units_reason;  ///< how units were decided, for the report
  double scale_to_mm = 1.0;  ///< input coordinate × this = mm
  SphereFit sphere;          ///< centre in S (mm)
  BallFrameResult frame;     ///< rotation of B in S, both estimators
  Eigen::Isometry3d T_S_B = Eigen::Isometry3d::Identity();  ///< maps B into S
  std::vector<Eigen::Vector3f> cleaned_B;                   ///< voxelised, filtered cloud in B (mm)
  std::vector<Eigen::Vector3f> groove_B;  ///< groove points in B (mm), dense when asked
  ScanCounts counts;
  ScanTimings timings;
};

/// Runs the whole stage. Errors: INVALID_ARGUMENT for bad input (too few/many points, non-finite
/// values, invalid options), FAILED_PRECONDITION/OUT_OF_RANGE when no ball of the recipe's size
/// is found (with the radius that was seen).
absl::StatusOr<ScanResult> RunScanStage(const PointCloud& cloud, const ScanOptions& options);

}  // namespace inkcell::scan
