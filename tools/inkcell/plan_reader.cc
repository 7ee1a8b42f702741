#include "tools/inkcell/plan_reader.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "common/json_util.h"
#include "common/status_macros.h"

namespace inkcell::cli {
namespace {

absl::StatusOr<std::vector<Eigen::Vector3d>> Vectors(const nlohmann::json& j,
                                                     const std::string& field) {
  if (!j.is_array())
    return absl::InvalidArgumentError(absl::StrCat("'", field, "' must be an array"));
  std::vector<Eigen::Vector3d> out;
  out.reserve(j.size());
  for (std::size_t i = 0; i < j.size(); ++i) {
    INKCELL_ASSIGN_OR_RETURN(Eigen::Vector3d v,
                             Vector3FromJson(j[i], absl::StrCat(field, "[", i, "]")));
    out.push_back(v);
  }
  return out;
}

absl::StatusOr<const nlohmann::json*> Field(const nlohmann::json& j, const char* key,
                                            const std::string& where) {
  if (!j.is_object() || !j.contains(key)) {
    return absl::InvalidArgumentError(absl::StrCat(where, " has no '", key, "'"));
  }
  return &j.at(key);
}

// The reading itself; json::value() and get<>() throw json::type_error on a field of the wrong
// type, which ReadPlanFile turns into INVALID_ARGUMENT.
absl::StatusOr<PlanFile> ReadPlanText(const std::string& path, const std::string& text,
                                      const ReadPlanOptions& options) {
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat("'", path, "' is not a JSON object"));
  }
  if (j.value("units", "") != "mm" || j.value("frame", "") != "scan") {
    return absl::InvalidArgumentError(
        absl::StrCat("'", path, "' is not a plan (need \"units\":\"mm\", \"frame\":\"scan\")"));
  }
  PlanFile plan;
  // Checked first: an incomplete plan is refused whatever else is in it. A file without the field
  // was written before the self-check existed; like every other optional field here (T_W_S,
  // tangents, transitions) its absence takes the default, here "complete". The planning service
  // versions its stored plans, so it never hands such an old file to the motion service.
  if (j.contains("complete")) {
    if (!j["complete"].is_boolean()) {
      return absl::InvalidArgumentError(
          absl::StrCat("plan 'complete' must be true or false, got ", j["complete"].dump()));
    }
    plan.complete = j["complete"].get<bool>();
  }
  if (!plan.complete) {
    if (j.contains("incomplete_reason") && j["incomplete_reason"].is_string()) {
      plan.incomplete_reason = j["incomplete_reason"].get<std::string>();
    }
    if (plan.incomplete_reason.empty() && j.contains("coverage") && j["coverage"].is_object() &&
        j["coverage"].contains("fraction") && j["coverage"]["fraction"].is_number()) {
      plan.incomplete_reason = absl::StrCat(
          "plan covers ", std::round(1000 * j["coverage"]["fraction"].get<double>()) / 10,
          " % of the detected groove network");
    }
    if (plan.incomplete_reason.empty()) plan.incomplete_reason = "its self-check failed";
    if (!options.allow_incomplete) {
      return absl::FailedPreconditionError(absl::StrCat(
          "plan is incomplete: ", plan.incomplete_reason, ", re-plan; it must not be inked"));
    }
  }
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* tsb, Field(j, "T_S_B", path));
  INKCELL_ASSIGN_OR_RETURN(plan.T_S_B, IsometryFromJson(*tsb, "T_S_B"));
  if (j.contains("T_W_S")) {
    INKCELL_ASSIGN_OR_RETURN(Eigen::Isometry3d T, IsometryFromJson(j["T_W_S"], "T_W_S"));
    plan.T_W_S = T;
  }
  if (j.contains("sphere") && j["sphere"].contains("radius") && j["sphere"]["radius"].is_number()) {
    plan.radius_mm = j["sphere"]["radius"].get<double>();
  }
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* curves, Field(j, "curves", path));
  if (!curves->is_array() || curves->empty()) {
    return absl::InvalidArgumentError("plan 'curves' must be a non-empty array");
  }
  for (std::size_t k = 0; k < curves->size(); ++k) {
    const nlohmann::json& c = (*curves)[k];
    const std::string where = absl::StrCat("curves[", k, "]");
    planning::InkCurve ic;
    ic.name = c.value("name", absl::StrCat("curve-", k + 1));
    ic.closed = c.value("closed", false);
    ic.length_mm = c.value("length_mm", 0.0);
    INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* pts, Field(c, "points", where));
    INKCELL_ASSIGN_OR_RETURN(ic.points, Vectors(*pts, where + ".points"));
    INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* nrm, Field(c, "normals", where));
    INKCELL_ASSIGN_OR_RETURN(ic.normals, Vectors(*nrm, where + ".normals"));
    if (c.contains("tangents")) {
      INKCELL_ASSIGN_OR_RETURN(ic.tangents, Vectors(c["tangents"], where + ".tangents"));
    }
    if (ic.points.size() < 2 || ic.normals.size() != ic.points.size() ||
        (!ic.tangents.empty() && ic.tangents.size() != ic.points.size())) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, " needs ≥ 2 points and one normal (and tangent) per point; got ",
                       ic.points.size(), " points, ", ic.normals.size(), " normals"));
    }
    plan.curves.push_back(std::move(ic));
  }
  if (j.contains("transitions")) {
    const nlohmann::json& ts = j["transitions"];
    if (!ts.is_array()) return absl::InvalidArgumentError("plan 'transitions' must be an array");
    for (std::size_t k = 0; k < ts.size(); ++k) {
      const std::string where = absl::StrCat("transitions[", k, "]");
      planning::Transition t;
      t.from = ts[k].value("from", "");
      t.to = ts[k].value("to", "");
      t.length_mm = ts[k].value("length_mm", 0.0);
      INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* pts, Field(ts[k], "points", where));
      INKCELL_ASSIGN_OR_RETURN(t.points, Vectors(*pts, where + ".points"));
      INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* nrm, Field(ts[k], "normals", where));
      INKCELL_ASSIGN_OR_RETURN(t.normals, Vectors(*nrm, where + ".normals"));
      INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* sf, Field(ts[k], "speed_factor", where));
      if (!sf->is_array() || sf->size() != t.points.size() || t.normals.size() != t.points.size()) {
        return absl::InvalidArgumentError(
            absl::StrCat(where, " needs one normal and one speed_factor per point"));
      }
      for (std::size_t i = 0; i < sf->size(); ++i) {
        const double f = (*sf)[i].is_number() ? (*sf)[i].get<double>() : -1;
        if (!(f > 0 && f <= 1)) {
          return absl::InvalidArgumentError(absl::StrCat(
              where, ".speed_factor[", i, "] must be in (0, 1], got ", (*sf)[i].dump()));
        }
        t.speed_factor.push_back(f);
      }
      plan.transitions.push_back(std::move(t));
    }
  }
  if (!plan.transitions.empty() && plan.transitions.size() + 1 != plan.curves.size()) {
    return absl::InvalidArgumentError(absl::StrCat("plan has ", plan.curves.size(), " curves and ",
                                                   plan.transitions.size(),
                                                   " transitions; need one transition fewer"));
  }
  return plan;
}

}  // namespace

absl::StatusOr<PlanFile> ReadPlanFile(const std::string& path, const ReadPlanOptions& options) {
  INKCELL_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path, std::size_t{1} << 30));
  try {
    return ReadPlanText(path, text, options);
  } catch (const nlohmann::json::exception& e) {
    // e.what() names the JSON type expected and found, not the file's content.
    return absl::InvalidArgumentError(absl::StrCat(
        "'", path, "' is not a plan: a field has the wrong JSON type (", e.what(), ")"));
  }
}

}  // namespace inkcell::cli
