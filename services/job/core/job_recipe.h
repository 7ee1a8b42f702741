// The recipe a job is made with, and how each of its values reaches the stage that needs it.
//
// A job names a built-in recipe (size5, size6, size7) or one stored with CreateRecipe. The job
// service resolves the name once, when the job is scanned, and keeps the values with the job
// (artifact "recipe"), so a recipe replaced later does not change a ball halfway through.
//
// Where the values go:
//   scan        the recipe's built-in base by name (radius range, groove width); the job
//               service then checks the fitted radius against the job recipe's own range
//   planning    every value inline (PlanPathRequest.recipe_values: groove width,
//               min_plan_coverage), the base name as well for older planning services
//   motion      ink_speed_mm_s (PlanTrajectoryRequest), unless jobd's --ink-speed-mm-s overrides
//   inspection  the base by name for segmentation; the verdict is taken against the job
//               recipe's own min_coverage and max_overflow
// The scan and inspection services know recipes only by built-in name today, so a stored
// recipe must share its groove geometry (width, depth) with a built-in whose radius range
// contains its own: that built-in is its base. A stored recipe without one is refused when a
// job names it (FAILED_PRECONDITION, saying why) rather than scanned or inspected with
// geometry it does not have.
//
//   absl::StatusOr<JobRecipe> r = ResolveJobRecipe(store, "youth-7");
//   scan_request.set_recipe(r->base);
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "common/recipe.h"
#include "services/job/core/job_store.h"

namespace inkcell::job {

struct JobRecipe {
  inkcell::Recipe values;  ///< the job's recipe, validated
  std::string base;        ///< the built-in the scan and inspection services are sent
  bool stored = false;     ///< false: a built-in (values and base are the same recipe)
};

/// A built-in name or a recipe in `store`. INVALID_ARGUMENT for a name that is not an id,
/// NOT_FOUND for an unknown one, DATA_LOSS for a stored recipe that no longer parses,
/// FAILED_PRECONDITION for a stored recipe without a built-in base (see above).
absl::StatusOr<JobRecipe> ResolveJobRecipe(JobStore& store, const std::string& name);

/// The same from values already resolved (the job's "recipe" artifact).
absl::StatusOr<JobRecipe> JobRecipeFromValues(const inkcell::Recipe& values);

/// The inspection verdict against `recipe`: coverage ≥ min_coverage, overflow of the ink ≤
/// max_overflow, and some groove covered at all.
bool PassesInspection(const inkcell::Recipe& recipe, double coverage, double overflow_of_ink);

}  // namespace inkcell::job
