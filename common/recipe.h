// Recipes: the per-ball-size parameters of the cell (radius range, groove, pen, ink speed,
// inspection thresholds). Built-ins for FIBA sizes 5, 6 and 7; others from a JSON file.
//
//   absl::StatusOr<inkcell::Recipe> recipe = inkcell::LoadRecipe("size5");   // or "my.json"
//
// Radius ranges come from the FIBA circumference ranges (circumference / 2π); size 5 uses the
// seed paper's published range 109.07–111.46 mm.
#pragma once

#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace inkcell {

/// The accepted range of a recipe value (inclusive); NaN and infinities are always refused.
struct RecipeBounds {
  double lo, hi;
  const char* unit;
};
/// Fitted-ball radius: from a mini ball to a large medicine ball, in millimetres (a value in
/// metres is refused, not silently scaled).
inline constexpr RecipeBounds kRadiusBounds{10.0, 1000.0, "mm"};
/// Groove width at the surface; also below a quarter of radius_min_mm.
inline constexpr RecipeBounds kGrooveWidthBounds{0.5, 30.0, "mm"};
/// Groove depth; also below groove_width_mm.
inline constexpr RecipeBounds kGrooveDepthBounds{0.05, 20.0, "mm"};
inline constexpr RecipeBounds kPenDiameterBounds{0.1, 20.0, "mm"};
/// Pen speed over the surface. The upper bound is the motion service's; the lower one keeps a
/// trajectory's sample count sane (a 3 m path at 1 mm/s is 50 min, ≈ 3 M bus cycles).
inline constexpr RecipeBounds kInkSpeedBounds{1.0, 1000.0, "mm/s"};
/// min_coverage, max_overflow.
inline constexpr RecipeBounds kFractionBounds{0.0, 1.0, ""};
/// A plan covering less than half the detected grooves is never a plan of the ball: the
/// self-check cannot be switched off by a recipe.
inline constexpr RecipeBounds kMinPlanCoverageBounds{0.5, 1.0, ""};

/// Parameters for one ball type. All lengths in millimetres, speeds in mm/s.
struct Recipe {
  std::string name = "size5";
  double radius_min_mm = 109.07;  ///< smallest accepted fitted radius
  double radius_max_mm = 111.46;  ///< largest accepted fitted radius
  double groove_width_mm = 6.0;   ///< nominal groove (channel) width at the surface
  double groove_depth_mm = 1.5;   ///< nominal groove depth below the surface
  double pen_diameter_mm = 3.0;   ///< ink pen tip diameter
  double ink_speed_mm_s = 100.0;  ///< pen speed relative to the ball surface while inking
  double min_coverage = 0.95;     ///< inspection: pass needs coverage ≥ this (fraction)
  double max_overflow = 0.05;     ///< inspection: pass needs overflow-of-ink ≤ this (fraction)
  /// planning self-check: a plan covering less of the detected groove network than this
  /// (fraction) is incomplete and is never inked
  double min_plan_coverage = 0.99;

  /// Mid-range radius, mm.
  double nominal_radius_mm() const { return 0.5 * (radius_min_mm + radius_max_mm); }
  /// OK when the name is an id (common/ids.h) and every field is finite, within its bounds
  /// above and consistent; otherwise INVALID_ARGUMENT naming the field and its value.
  absl::Status Validate() const;
};

/// The built-in recipe "size5", "size6" or "size7"; NOT_FOUND otherwise.
absl::StatusOr<Recipe> BuiltinRecipe(absl::string_view name);

/// A built-in name, or else a path to a JSON recipe file (fields as in Recipe; missing fields
/// take the size-5 defaults). The result is validated.
absl::StatusOr<Recipe> LoadRecipe(absl::string_view name_or_path);

/// Parses and validates a JSON recipe.
absl::StatusOr<Recipe> RecipeFromJson(absl::string_view json_text);

/// Serialises a recipe as JSON.
std::string RecipeToJson(const Recipe& recipe);

}  // namespace inkcell
