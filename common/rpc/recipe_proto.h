// inkcell::Recipe ⇄ v1::Recipe (proto/inkcell/v1/common.proto): the job service's recipe calls,
// and a job's recipe values as the planning service receives them (PlanPathRequest.recipe_values).
//
//   v1::Recipe p = inkcell::rpc::RecipeToProto(recipe, /*version=*/0);
//   inkcell::Recipe back = inkcell::rpc::RecipeFromProto(p);  // then back.Validate()
#pragma once

#include <cstdint>

#include "common/recipe.h"
#include "inkcell/v1/common.pb.h"

namespace inkcell::rpc {

inline v1::Recipe RecipeToProto(const inkcell::Recipe& r, std::int64_t version) {
  v1::Recipe p;
  p.set_name(r.name);
  p.set_radius_min_mm(r.radius_min_mm);
  p.set_radius_max_mm(r.radius_max_mm);
  p.set_groove_width_mm(r.groove_width_mm);
  p.set_groove_depth_mm(r.groove_depth_mm);
  p.set_pen_diameter_mm(r.pen_diameter_mm);
  p.set_ink_speed_mm_s(r.ink_speed_mm_s);
  p.set_min_coverage(r.min_coverage);
  p.set_max_overflow(r.max_overflow);
  p.mutable_min_plan_coverage()->set_value(r.min_plan_coverage);
  p.set_version(version);
  return p;
}

/// Not validated here (Recipe::Validate). An unset min_plan_coverage keeps the default (0.99):
/// presence, not zero, since 0 would accept any plan.
inline inkcell::Recipe RecipeFromProto(const v1::Recipe& p) {
  inkcell::Recipe r;
  r.name = p.name();
  r.radius_min_mm = p.radius_min_mm();
  r.radius_max_mm = p.radius_max_mm();
  r.groove_width_mm = p.groove_width_mm();
  r.groove_depth_mm = p.groove_depth_mm();
  r.pen_diameter_mm = p.pen_diameter_mm();
  r.ink_speed_mm_s = p.ink_speed_mm_s();
  r.min_coverage = p.min_coverage();
  r.max_overflow = p.max_overflow();
  if (p.has_min_plan_coverage()) r.min_plan_coverage = p.min_plan_coverage().value();
  return r;
}

}  // namespace inkcell::rpc
