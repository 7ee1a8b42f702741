#include "common/json_util.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"
#include "common/rotation.h"

namespace inkcell {

nlohmann::json ToJson(const Eigen::Vector3d& v) {
  return nlohmann::json::array({v.x(), v.y(), v.z()});
}

nlohmann::json ToJson(const Eigen::Isometry3d& T) {
  nlohmann::json rows = nlohmann::json::array();
  const Eigen::Matrix4d& m = T.matrix();
  for (int r = 0; r < 4; ++r) {
    rows.push_back(nlohmann::json::array({m(r, 0), m(r, 1), m(r, 2), m(r, 3)}));
  }
  return rows;
}

absl::StatusOr<Eigen::Vector3d> Vector3FromJson(const nlohmann::json& j, absl::string_view field) {
  if (!j.is_array() || j.size() != 3) {
    return absl::InvalidArgumentError(absl::StrCat("'", field, "' must be [x, y, z]"));
  }
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) {
    if (!j[i].is_number() || !std::isfinite(j[i].get<double>())) {
      return absl::InvalidArgumentError(
          absl::StrCat("'", field, "'[", i, "] must be a finite number"));
    }
    v[i] = j[i].get<double>();
  }
  return v;
}

absl::StatusOr<Eigen::Isometry3d> IsometryFromJson(const nlohmann::json& j,
                                                   absl::string_view field) {
  if (!j.is_array() || j.size() != 4) {
    return absl::InvalidArgumentError(absl::StrCat("'", field, "' must be a 4x4 row-major matrix"));
  }
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r) {
    if (!j[r].is_array() || j[r].size() != 4) {
      return absl::InvalidArgumentError(
          absl::StrCat("'", field, "' row ", r, " must have 4 numbers"));
    }
    for (int c = 0; c < 4; ++c) {
      if (!j[r][c].is_number() || !std::isfinite(j[r][c].get<double>())) {
        return absl::InvalidArgumentError(
            absl::StrCat("'", field, "'[", r, "][", c, "] must be a finite number"));
      }
      m(r, c) = j[r][c].get<double>();
    }
  }
  if (!IsProperRotation(m.topLeftCorner<3, 3>())) {
    return absl::InvalidArgumentError(
        absl::StrCat("'", field, "' rotation part is not a proper rotation"));
  }
  if (m.row(3).transpose() != Eigen::Vector4d(0, 0, 0, 1)) {
    return absl::InvalidArgumentError(absl::StrCat("'", field, "' last row must be [0, 0, 0, 1]"));
  }
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.matrix() = m;
  return T;
}

std::string JsonPath(absl::string_view where, absl::string_view key) {
  return where.empty() ? std::string(key) : absl::StrCat(where, ".", key);
}

namespace {

// What was found instead, short enough for a log line.
std::string Found(const nlohmann::json& v) {
  std::string text = v.dump();
  if (text.size() > 60) text = text.substr(0, 57) + "...";
  return absl::StrCat(v.type_name(), " ", text);
}

absl::Status WrongType(absl::string_view where, absl::string_view key, absl::string_view want,
                       const nlohmann::json& v) {
  return absl::InvalidArgumentError(
      absl::StrCat("'", JsonPath(where, key), "' must be ", want, ", got ", Found(v)));
}

}  // namespace

absl::StatusOr<const nlohmann::json*> JsonMember(const nlohmann::json& j, absl::string_view key,
                                                 absl::string_view where) {
  if (!j.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat("'", where.empty() ? "(document)" : where,
                                                   "' must be an object, got ", Found(j)));
  }
  const auto it = j.find(std::string(key));
  if (it == j.end()) {
    return absl::InvalidArgumentError(absl::StrCat("'", JsonPath(where, key), "' is missing"));
  }
  return &*it;
}

absl::StatusOr<double> JsonNumber(const nlohmann::json& j, absl::string_view key,
                                  absl::string_view where) {
  absl::StatusOr<const nlohmann::json*> v = JsonMember(j, key, where);
  if (!v.ok()) return v.status();
  if (!(*v)->is_number() || !std::isfinite((*v)->get<double>())) {
    return WrongType(where, key, "a finite number", **v);
  }
  return (*v)->get<double>();
}

absl::StatusOr<double> JsonNumberOrInfinity(const nlohmann::json& j, absl::string_view key,
                                            absl::string_view where) {
  absl::StatusOr<const nlohmann::json*> v = JsonMember(j, key, where);
  if (!v.ok()) return v.status();
  if ((*v)->is_null()) return std::numeric_limits<double>::infinity();
  return JsonNumber(j, key, where);
}

absl::StatusOr<std::uint64_t> JsonCount(const nlohmann::json& j, absl::string_view key,
                                        absl::string_view where) {
  absl::StatusOr<const nlohmann::json*> v = JsonMember(j, key, where);
  if (!v.ok()) return v.status();
  if (!(*v)->is_number_unsigned() &&
      !((*v)->is_number_integer() && (*v)->get<std::int64_t>() >= 0)) {
    return WrongType(where, key, "a non-negative integer", **v);
  }
  return (*v)->get<std::uint64_t>();
}

absl::StatusOr<std::string> JsonString(const nlohmann::json& j, absl::string_view key,
                                       absl::string_view where) {
  absl::StatusOr<const nlohmann::json*> v = JsonMember(j, key, where);
  if (!v.ok()) return v.status();
  if (!(*v)->is_string()) return WrongType(where, key, "a string", **v);
  return (*v)->get<std::string>();
}

absl::StatusOr<bool> JsonBool(const nlohmann::json& j, absl::string_view key,
                              absl::string_view where) {
  absl::StatusOr<const nlohmann::json*> v = JsonMember(j, key, where);
  if (!v.ok()) return v.status();
  if (!(*v)->is_boolean()) return WrongType(where, key, "true or false", **v);
  return (*v)->get<bool>();
}

absl::Status JsonOnlyKeys(const nlohmann::json& j, std::initializer_list<absl::string_view> keys,
                          absl::string_view where) {
  if (!j.is_object()) return absl::OkStatus();
  for (const auto& [key, value] : j.items()) {
    if (std::find(keys.begin(), keys.end(), key) == keys.end()) {
      return absl::InvalidArgumentError(absl::StrCat("unknown key '", JsonPath(where, key), "'"));
    }
  }
  return absl::OkStatus();
}

}  // namespace inkcell
