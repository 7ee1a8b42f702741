#include "services/scan/core/scan_stage.h"

#include <chrono>
#include <cmath>
#include <optional>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"
#include "common/stopwatch.h"

namespace inkcell::scan {
namespace {

// Algebraic sphere through an even subsample of ≤ 20 000 points: a cheap, non-robust size of the
// cloud in its own units, enough to tell millimetres from metres.
absl::StatusOr<SphereFit> RoughSphere(const std::vector<Eigen::Vector3f>& pts) {
  std::vector<Eigen::Vector3f> sub;
  const std::size_t step = std::max<std::size_t>(1, pts.size() / 20000);
  for (std::size_t i = 0; i < pts.size(); i += step) sub.push_back(pts[i]);
  return FitSphereAlgebraic(sub);
}

// Decides mm vs m from an algebraic fit of a subsample: a ball of the recipe's size is ~100 mm,
// i.e. ~0.1 in metres. Picks the scale whose radius is closer (in log terms) to the recipe range.
absl::StatusOr<double> GuessScale(const std::vector<Eigen::Vector3f>& pts, const ScanOptions& o,
                                  std::string* reason) {
  INKCELL_ASSIGN_OR_RETURN(SphereFit rough, RoughSphere(pts));
  const double mid = 0.5 * (o.sphere.radius_min_mm + o.sphere.radius_max_mm);
  const double e_mm = std::abs(std::log(rough.radius_mm / mid));
  const double e_m = std::abs(std::log(rough.radius_mm * 1000.0 / mid));
  const double scale = e_m < e_mm ? 1000.0 : 1.0;
  *reason = absl::StrCat("auto: rough radius ", rough.radius_mm, " in file units; recipe radius ",
                         mid, " mm ⇒ ", scale == 1.0 ? "millimetres" : "metres");
  if (std::min(e_mm, e_m) > std::log(3.0)) {
    return absl::FailedPreconditionError(
        absl::StrCat("cannot decide units: rough radius ", rough.radius_mm, " is neither ~", mid,
                     " mm nor ~", mid / 1000.0, " m (wrong recipe?)"));
  }
  return scale;
}

// With units given, a cloud whose rough size is far from the recipe's ball is refused up front
// with the reason, instead of failing later in a filter that sees one voxel.
absl::Status CheckGivenScale(const std::vector<Eigen::Vector3f>& pts, const ScanOptions& o,
                             double scale, const char* units) {
  absl::StatusOr<SphereFit> rough = RoughSphere(pts);
  if (!rough.ok()) return absl::OkStatus();  // leave it to the robust fit to explain
  const double r_mm = rough->radius_mm * scale;
  if (r_mm < 0.5 * o.sphere.radius_min_mm || r_mm > 2.0 * o.sphere.radius_max_mm) {
    return absl::FailedPreconditionError(absl::StrCat(
        "the scan's rough radius is ", rough->radius_mm, " in ", units, " (", r_mm,
        " mm) but the recipe's ball has a radius of ", o.sphere.radius_min_mm, "–",
        o.sphere.radius_max_mm, " mm: wrong units or wrong recipe? (try --units auto)"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<Units> ParseUnits(absl::string_view text) {
  if (text == "auto") return Units::kAuto;
  if (text == "mm") return Units::kMillimetres;
  if (text == "m") return Units::kMetres;
  return absl::InvalidArgumentError(absl::StrCat("units must be auto, mm or m, got '", text, "'"));
}

const char* UnitsName(Units u) {
  switch (u) {
    case Units::kAuto:
      return "auto";
    case Units::kMillimetres:
      return "mm";
    case Units::kMetres:
      return "m";
  }
  return "?";
}

ScanOptions ScanOptions::ForRecipe(const Recipe& recipe) {
  ScanOptions o;
  o.sphere.radius_min_mm = recipe.radius_min_mm;
  o.sphere.radius_max_mm = recipe.radius_max_mm;
  o.frame.groove_width_mm = recipe.groove_width_mm;
  // The panel fit looks 1.5 groove widths around a point: far enough to see panel on both sides
  // of a groove, near enough to follow a pillowed panel; one fit per cell of that size (a
  // quadric fitted over the disc holds across its cell; a groove-width cell is 25 % slower and
  // follows pillowed panels a little better).
  o.surface.radius_mm = 1.5 * recipe.groove_width_mm;
  o.surface.cell_mm = 1.5 * recipe.groove_width_mm;
  return o;
}

absl::Status ScanOptions::Validate() const {
  if (min_points < 4 || max_points < min_points) {
    return absl::InvalidArgumentError(absl::StrCat("scan point limits: need 4 ≤ min_points (",
                                                   min_points, ") ≤ max_points (", max_points,
                                                   ")"));
  }
  INKCELL_RETURN_IF_ERROR(voxel.Validate());
  INKCELL_RETURN_IF_ERROR(outliers.Validate());
  INKCELL_RETURN_IF_ERROR(sphere.Validate());
  INKCELL_RETURN_IF_ERROR(surface.Validate());
  INKCELL_RETURN_IF_ERROR(groove.Validate());
  INKCELL_RETURN_IF_ERROR(dense_groove.Validate());
  INKCELL_RETURN_IF_ERROR(frame.Validate());
  return absl::OkStatus();
}

absl::StatusOr<ScanResult> RunScanStage(const PointCloud& cloud, const ScanOptions& options) {
  INKCELL_RETURN_IF_ERROR(options.Validate());
  const auto t0 = Clock::now();
  ScanResult r;
  r.counts.input = cloud.size();
  if (cloud.size() < options.min_points) {
    return absl::InvalidArgumentError(absl::StrCat(
        "scan has ", cloud.size(), " points, fewer than the minimum ", options.min_points));
  }
  if (cloud.size() > options.max_points) {
    return absl::InvalidArgumentError(absl::StrCat(
        "scan has ", cloud.size(), " points, more than the limit ", options.max_points));
  }
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (!cloud.points[i].allFinite()) {
      return absl::InvalidArgumentError(
          absl::StrCat("scan point ", i, " has a non-finite coordinate"));
    }
  }

  // 1. Units.
  switch (options.units) {
    case Units::kMillimetres:
      r.scale_to_mm = 1.0;
      r.units_reason = "given: millimetres";
      INKCELL_RETURN_IF_ERROR(CheckGivenScale(cloud.points, options, 1.0, "millimetres"));
      break;
    case Units::kMetres:
      r.scale_to_mm = 1000.0;
      r.units_reason = "given: metres";
      INKCELL_RETURN_IF_ERROR(CheckGivenScale(cloud.points, options, 1000.0, "metres"));
      break;
    case Units::kAuto: {
      INKCELL_ASSIGN_OR_RETURN(r.scale_to_mm, GuessScale(cloud.points, options, &r.units_reason));
      break;
    }
  }
  r.units_detected = r.scale_to_mm == 1.0 ? Units::kMillimetres : Units::kMetres;
  std::vector<Eigen::Vector3f> scaled;
  const std::vector<Eigen::Vector3f>* pts = &cloud.points;
  if (r.scale_to_mm != 1.0) {
    scaled.reserve(cloud.size());
    const float s = static_cast<float>(r.scale_to_mm);
    for (const auto& p : cloud.points) scaled.push_back(p * s);
    pts = &scaled;
  }
  const auto t1 = Clock::now();

  // 2. Voxel grid.
  std::vector<Eigen::Vector3f> voxels = VoxelDownsample(*pts, options.voxel);
  r.counts.after_voxel = voxels.size();
  const auto t2 = Clock::now();

  // 3. Outliers.
  OutlierResult clean = RemoveOutliers(voxels, options.outliers);
  r.counts.after_outliers = clean.kept.size();
  if (clean.kept.size() < 100) {
    return absl::FailedPreconditionError(
        absl::StrCat("only ", clean.kept.size(), " of ", cloud.size(),
                     " points are left after the ", options.voxel.leaf_mm,
                     " mm voxel grid and outlier removal: the scan is too sparse for "
                     "these settings, or its units are wrong"));
  }
  r.counts.removed_sparse = clean.removed_sparse;
  r.counts.removed_statistic = clean.removed_statistic;
  std::vector<Eigen::Vector3f>().swap(voxels);
  const auto t3 = Clock::now();

  // 4. Sphere.
  absl::StatusOr<SphereFit> sphere = FitSphere(clean.kept, options.sphere);
  if (!sphere.ok()) {
    // Say what the points are, so the operator can tell a wrong recipe from a bad scan.
    SphereFitOptions any = options.sphere;
    any.radius_min_mm = 1.0;
    any.radius_max_mm = 5000.0;
    any.refine_rounds = 1;
    absl::StatusOr<SphereFit> seen = FitSphere(clean.kept, any);
    const std::string hint =
        seen.ok() ? absl::StrCat("; the points fit a sphere of radius ", seen->radius_mm, " mm (",
                                 100.0 * seen->inlier_ratio, " % inliers): wrong recipe or units?")
                  : std::string("; the points do not fit any sphere");
    return absl::Status(sphere.status().code(), absl::StrCat(sphere.status().message(), hint,
                                                             " [units: ", r.units_reason, "]"));
  }
  r.sphere = *sphere;
  r.counts.sphere_inliers =
      static_cast<std::size_t>(std::llround(r.sphere.inlier_ratio * clean.kept.size()));
  const auto t4 = Clock::now();

  // 5. Centre, 6. grooves.
  const Eigen::Vector3f c = r.sphere.center.cast<float>();
  for (auto& p : clean.kept) p -= c;
  std::optional<LocalSurface> surface;
  if (options.grooves_relative_to_panels) {
    surface.emplace(clean.kept, r.sphere.radius_mm, options.surface);
    r.counts.surface_cells = surface->cells();
    r.counts.surface_cells_unfitted = surface->cells_without_fit();
  }
  const LocalSurface* panels = surface ? &*surface : nullptr;
  // The points the outlier statistic removed link groove points, with the panels: on a clean
  // surface that test drops ~16 % of the points at random (more on a groove floor), which cut the
  // groove network into pieces at the clustering tolerance, and a piece below the size floor took
  // a stretch of real groove with it.
  if (panels != nullptr) {
    for (auto& p : clean.statistic_outliers) p -= c;
  }
  GrooveResult groove = ExtractGrooves(clean.kept, r.sphere.radius_mm, options.groove, panels,
                                       panels != nullptr ? &clean.statistic_outliers : nullptr);
  r.counts.groove_candidates = groove.candidates;
  r.counts.groove_points = groove.points.size();
  r.counts.groove_clusters = groove.clusters_kept;
  GrooveResult dense;
  if (options.dense_grooves) {
    dense.points = DenseGroovePoints(*pts, c, r.sphere.radius_mm, groove.points,
                                     2.0 * options.voxel.leaf_mm, options.dense_groove, panels);
    r.counts.dense_groove_points = dense.points.size();
  }
  std::vector<Eigen::Vector3f>().swap(scaled);
  const auto t5 = Clock::now();
  if (groove.points.empty()) {
    return absl::FailedPreconditionError(
        panels != nullptr
            ? absl::StrCat("no groove points found deeper than ",
                           options.groove.relief_threshold_mm,
                           " mm below the panel surface around them (sphere radius ",
                           r.sphere.radius_mm, " mm)")
            : absl::StrCat("no groove points found deeper than ", options.groove.depth_threshold_mm,
                           " mm below the fitted sphere (radius ", r.sphere.radius_mm, " mm)"));
  }

  // 7. Frame.
  INKCELL_ASSIGN_OR_RETURN(
      r.frame, EstimateBallFrame(clean.kept, groove.points, r.sphere.radius_mm, options.frame));
  r.T_S_B.linear() = r.frame.chosen.R_S_B;
  r.T_S_B.translation() = r.sphere.center;
  const Eigen::Matrix3f R_B_S = r.frame.chosen.R_S_B.transpose().cast<float>();
  r.cleaned_B.reserve(clean.kept.size());
  for (const auto& p : clean.kept) r.cleaned_B.push_back(R_B_S * p);
  const std::vector<Eigen::Vector3f>& out = options.dense_grooves ? dense.points : groove.points;
  r.groove_B.reserve(out.size());
  for (const auto& p : out) r.groove_B.push_back(R_B_S * p);
  const auto t6 = Clock::now();

  r.timings = {MillisecondsBetween(t0, t1), MillisecondsBetween(t1, t2),
               MillisecondsBetween(t2, t3), MillisecondsBetween(t3, t4),
               MillisecondsBetween(t4, t5), MillisecondsBetween(t5, t6),
               MillisecondsBetween(t0, t6)};
  return r;
}

}  // namespace inkcell::scan
