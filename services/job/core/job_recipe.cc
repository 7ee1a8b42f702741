#include "services/job/core/job_recipe.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "common/client_text.h"
#include "common/ids.h"

namespace inkcell::job {

namespace {

constexpr const char* kBuiltins[] = {"size5", "size6", "size7"};

bool Same(double a, double b) { return std::abs(a - b) <= 1e-9 * std::max(1.0, std::abs(b)); }

}  // namespace

absl::StatusOr<JobRecipe> JobRecipeFromValues(const inkcell::Recipe& values) {
  if (absl::Status s = values.Validate(); !s.ok()) return s;
  JobRecipe out;
  out.values = values;
  if (BuiltinRecipe(values.name).ok()) {
    out.base = values.name;
    return out;
  }
  out.stored = true;
  for (const char* name : kBuiltins) {
    const inkcell::Recipe b = *BuiltinRecipe(name);
    if (b.radius_min_mm <= values.radius_min_mm + 1e-9 &&
        values.radius_max_mm <= b.radius_max_mm + 1e-9 &&
        Same(b.groove_width_mm, values.groove_width_mm) &&
        Same(b.groove_depth_mm, values.groove_depth_mm)) {
      out.base = name;
      return out;
    }
  }
  return absl::FailedPreconditionError(absl::StrCat(
      "recipe '", values.name, "': radius ", values.radius_min_mm, "–", values.radius_max_mm,
      " mm with a ", values.groove_width_mm, " × ", values.groove_depth_mm,
      " mm groove has no built-in base (a built-in with the same groove whose radius range "
      "contains it); the scan and inspection services take only built-in geometry"));
}

absl::StatusOr<JobRecipe> ResolveJobRecipe(JobStore& store, const std::string& name) {
  if (absl::Status s = ValidateId("recipe", name); !s.ok()) return s;
  absl::StatusOr<inkcell::Recipe> builtin = BuiltinRecipe(name);
  if (builtin.ok()) return JobRecipeFromValues(*builtin);
  absl::StatusOr<Recipe> stored = store.GetRecipe(name);
  if (!stored.ok()) {
    if (stored.status().code() == absl::StatusCode::kNotFound) {
      return absl::NotFoundError(absl::StrCat(
          "recipe: '", name, "' is neither built in (size5, size6, size7) nor in the store"));
    }
    return stored.status();
  }
  absl::StatusOr<inkcell::Recipe> values = RecipeFromJson(stored->json);
  if (!values.ok()) {
    return absl::DataLossError(absl::StrCat("recipe '", name, "' in the store does not parse: ",
                                            ClientText(values.status().message())));
  }
  values->name = name;
  return JobRecipeFromValues(*values);
}

bool PassesInspection(const inkcell::Recipe& recipe, double coverage, double overflow_of_ink) {
  return coverage > 0 && coverage >= recipe.min_coverage && overflow_of_ink <= recipe.max_overflow;
}

}  // namespace inkcell::job
