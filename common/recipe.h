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
  /// OK when every field is finite, positive and consistent; otherwise INVALID_ARGUMENT naming
  /// the field and its value.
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
