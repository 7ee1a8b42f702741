// JSON conventions shared by every file the cell writes: vectors as [x, y, z], transforms as
// 4×4 row-major nested arrays (DESIGN.md §3). Only .cc files and tools include this header.
#pragma once

#include "Eigen/Geometry"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "nlohmann/json.hpp"

namespace inkcell {

/// [x, y, z]
nlohmann::json ToJson(const Eigen::Vector3d& v);
/// 4×4 row-major: [[r00, r01, r02, tx], ..., [0, 0, 0, 1]]
nlohmann::json ToJson(const Eigen::Isometry3d& T);

/// Reads [x, y, z]; INVALID_ARGUMENT naming `field` when it is not three finite numbers.
absl::StatusOr<Eigen::Vector3d> Vector3FromJson(const nlohmann::json& j, absl::string_view field);
/// Reads a 4×4 row-major rigid transform; INVALID_ARGUMENT naming `field` when it is malformed,
/// not finite or its rotation part is not orthonormal (tolerance 1e-6).
absl::StatusOr<Eigen::Isometry3d> IsometryFromJson(const nlohmann::json& j,
                                                   absl::string_view field);

}  // namespace inkcell
