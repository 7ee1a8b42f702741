// JSON conventions shared by every file the cell writes: vectors as [x, y, z], transforms as
// 4×4 row-major nested arrays (DESIGN.md §3). Only .cc files and tools include this header.
#pragma once

#include <cstdint>
#include <initializer_list>
#include <string>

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

// Required members of a JSON object, for the readers of the stages' files: every error is
// INVALID_ARGUMENT naming the member's path ("<where>.<key>"; `where` empty: "<key>") and, for a
// wrong type, what was found. No member has a default: a missing one is an error.
//
//   INKCELL_ASSIGN_OR_RETURN(double r, JsonNumber(j["sphere"], "radius", "sphere"));

/// The path a reader names in errors: "where.key", or "key" when `where` is empty.
std::string JsonPath(absl::string_view where, absl::string_view key);
/// `j[key]`; INVALID_ARGUMENT when `j` is not an object or has no `key`.
absl::StatusOr<const nlohmann::json*> JsonMember(const nlohmann::json& j, absl::string_view key,
                                                 absl::string_view where);
/// A finite number.
absl::StatusOr<double> JsonNumber(const nlohmann::json& j, absl::string_view key,
                                  absl::string_view where);
/// A number, or null for +infinity (JSON has none; nlohmann writes a non-finite double as null).
absl::StatusOr<double> JsonNumberOrInfinity(const nlohmann::json& j, absl::string_view key,
                                            absl::string_view where);
/// A non-negative integer (a count).
absl::StatusOr<std::uint64_t> JsonCount(const nlohmann::json& j, absl::string_view key,
                                        absl::string_view where);
absl::StatusOr<std::string> JsonString(const nlohmann::json& j, absl::string_view key,
                                       absl::string_view where);
absl::StatusOr<bool> JsonBool(const nlohmann::json& j, absl::string_view key,
                              absl::string_view where);
/// INVALID_ARGUMENT "unknown key '<where>.<key>'" for the first member of `j` outside `keys` (a
/// typo must not pass as a default); OK for a non-object (the member readers say what it is).
absl::Status JsonOnlyKeys(const nlohmann::json& j, std::initializer_list<absl::string_view> keys,
                          absl::string_view where);

}  // namespace inkcell
