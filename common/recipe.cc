#include "common/recipe.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <numbers>

#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "common/ids.h"
#include "nlohmann/json.hpp"

namespace inkcell {
namespace {

Recipe FromCircumference(std::string name, double c_min_mm, double c_max_mm) {
  Recipe r;
  r.name = std::move(name);
  r.radius_min_mm = c_min_mm / (2.0 * std::numbers::pi);
  r.radius_max_mm = c_max_mm / (2.0 * std::numbers::pi);
  return r;
}

// Finite and within [lo, hi] (NaN and infinities refused), naming the field.
absl::Status Within(absl::string_view field, double v, double lo, double hi,
                    absl::string_view unit) {
  if (!std::isfinite(v) || v < lo || v > hi) {
    return absl::InvalidArgumentError(absl::StrCat("recipe field '", field, "' must be within [",
                                                   lo, ", ", hi, "]", unit.empty() ? "" : " ", unit,
                                                   ", got ", v));
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status Recipe::Validate() const {
  if (name.empty()) return absl::InvalidArgumentError("recipe field 'name' is empty");
  if (absl::Status s = ValidateId("recipe field 'name'", name); !s.ok()) return s;
  const struct {
    const char* field;
    double value;
    RecipeBounds bounds;
  } fields[] = {
      {"radius_min_mm", radius_min_mm, kRadiusBounds},
      {"radius_max_mm", radius_max_mm, kRadiusBounds},
      {"groove_width_mm", groove_width_mm, kGrooveWidthBounds},
      {"groove_depth_mm", groove_depth_mm, kGrooveDepthBounds},
      {"pen_diameter_mm", pen_diameter_mm, kPenDiameterBounds},
      {"ink_speed_mm_s", ink_speed_mm_s, kInkSpeedBounds},
      {"min_coverage", min_coverage, kFractionBounds},
      {"max_overflow", max_overflow, kFractionBounds},
      {"min_plan_coverage", min_plan_coverage, kMinPlanCoverageBounds},
  };
  for (const auto& f : fields) {
    if (absl::Status s = Within(f.field, f.value, f.bounds.lo, f.bounds.hi, f.bounds.unit);
        !s.ok()) {
      return s;
    }
  }
  if (radius_max_mm <= radius_min_mm) {
    return absl::InvalidArgumentError(
        absl::StrCat("recipe radius range is empty: radius_min_mm=", radius_min_mm,
                     " radius_max_mm=", radius_max_mm));
  }
  if (groove_width_mm >= 0.25 * radius_min_mm || groove_depth_mm >= groove_width_mm) {
    return absl::InvalidArgumentError(
        absl::StrCat("recipe groove is not plausible: groove_width_mm=", groove_width_mm,
                     " groove_depth_mm=", groove_depth_mm, " for radius_min_mm=", radius_min_mm,
                     " (need width < radius/4 and depth < width)"));
  }
  return absl::OkStatus();
}

absl::StatusOr<Recipe> BuiltinRecipe(absl::string_view name) {
  if (name == "size5") return Recipe{};  // the seed paper's range, see header
  if (name == "size6") return FromCircumference("size6", 715.0, 730.0);
  if (name == "size7") return FromCircumference("size7", 749.0, 780.0);
  return absl::NotFoundError(
      absl::StrCat("no built-in recipe '", name, "' (built-ins: size5, size6, size7)"));
}

absl::StatusOr<Recipe> RecipeFromJson(absl::string_view json_text) {
  nlohmann::json j = nlohmann::json::parse(json_text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) {
    return absl::InvalidArgumentError("recipe is not a JSON object");
  }
  static constexpr const char* kKnown[] = {"name",
                                           "radius_min_mm",
                                           "radius_max_mm",
                                           "groove_width_mm",
                                           "groove_depth_mm",
                                           "pen_diameter_mm",
                                           "ink_speed_mm_s",
                                           "min_coverage",
                                           "max_overflow",
                                           "min_plan_coverage"};
  for (const auto& [key, value] : j.items()) {
    if (std::find(std::begin(kKnown), std::end(kKnown), key) == std::end(kKnown)) {
      return absl::InvalidArgumentError(absl::StrCat("unknown recipe field '", key, "'"));
    }
  }
  Recipe r;
  try {
    if (j.contains("name")) r.name = j.at("name").get<std::string>();
    auto num = [&](const char* key, double& out) {
      if (j.contains(key)) out = j.at(key).get<double>();
    };
    num("radius_min_mm", r.radius_min_mm);
    num("radius_max_mm", r.radius_max_mm);
    num("groove_width_mm", r.groove_width_mm);
    num("groove_depth_mm", r.groove_depth_mm);
    num("pen_diameter_mm", r.pen_diameter_mm);
    num("ink_speed_mm_s", r.ink_speed_mm_s);
    num("min_coverage", r.min_coverage);
    num("max_overflow", r.max_overflow);
    num("min_plan_coverage", r.min_plan_coverage);
  } catch (const nlohmann::json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat("recipe field has the wrong type: ", e.what()));
  }
  if (auto s = r.Validate(); !s.ok()) return s;
  return r;
}

absl::StatusOr<Recipe> LoadRecipe(absl::string_view name_or_path) {
  absl::StatusOr<Recipe> builtin = BuiltinRecipe(name_or_path);
  if (builtin.ok()) return builtin;
  absl::StatusOr<std::string> text = ReadFileToString(std::string(name_or_path), 1 << 20);
  if (!text.ok()) {
    return absl::NotFoundError(absl::StrCat("recipe '", name_or_path,
                                            "' is neither a built-in (size5, size6, size7) nor a "
                                            "readable file: ",
                                            text.status().message()));
  }
  absl::StatusOr<Recipe> r = RecipeFromJson(*text);
  if (!r.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("recipe file '", name_or_path, "': ", r.status().message()));
  }
  return r;
}

std::string RecipeToJson(const Recipe& r) {
  nlohmann::json j = {{"name", r.name},
                      {"radius_min_mm", r.radius_min_mm},
                      {"radius_max_mm", r.radius_max_mm},
                      {"groove_width_mm", r.groove_width_mm},
                      {"groove_depth_mm", r.groove_depth_mm},
                      {"pen_diameter_mm", r.pen_diameter_mm},
                      {"ink_speed_mm_s", r.ink_speed_mm_s},
                      {"min_coverage", r.min_coverage},
                      {"max_overflow", r.max_overflow},
                      {"min_plan_coverage", r.min_plan_coverage}};
  return j.dump(2);
}

}  // namespace inkcell
