// The cell's CollisionChecker (collision_checker.h) on FCL, the Flexible Collision Library: the
// collision model's bodies (cell.h, collision_model.h) placed by the arm's forward kinematics and
// the table angle, plus the ball — the scan's fitted sphere minus the model's ball margin,
// centred on the cell's holder (T_T_B's origin) and turning with the table.
//
//   absl::StatusOr<std::unique_ptr<CollisionChecker>> checker =
//       MakeFclCollisionChecker(cell, /*ball_radius_mm=*/110.2);
//
// Checked pairs: every pair of bodies except bodies in the same frame (the ball counts as in T),
// arm bodies in neighbouring frames of the chain (W–L1, …, L5–F) and the model's allowed pairs.
// Distances are FCL's (analytic for sphere–capsule, sphere–box, sphere–cylinder,
// capsule–capsule, GJK on libccd otherwise); overlapping bodies are −1 (the depth is not
// computed).
// Units mm, rad; FCL's types stay inside the .cc.
#pragma once

#include <memory>

#include "absl/status/statusor.h"
#include "services/motion/core/cell.h"
#include "services/motion/core/collision_checker.h"

namespace inkcell::motion {

/// INVALID_ARGUMENT when the cell's collision model does not validate, or ball_radius_mm is not
/// finite or not above the model's ball margin (the ball body would be empty).
absl::StatusOr<std::unique_ptr<CollisionChecker>> MakeFclCollisionChecker(const Cell& cell,
                                                                          double ball_radius_mm);

}  // namespace inkcell::motion
