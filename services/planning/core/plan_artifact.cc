// plan.json's reader. It needs nothing of the planner (plan_artifact_write.cc is the writer), so
// the plan fuzzer builds it with the common library alone.
#include "services/planning/core/plan_artifact.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "common/json_util.h"
#include "common/status_macros.h"

namespace inkcell::planning {
namespace {

absl::StatusOr<std::vector<Eigen::Vector3d>> Vectors(const nlohmann::json& j, const char* key,
                                                     const std::string& where) {
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* a, JsonMember(j, key, where));
  const std::string field = JsonPath(where, key);
  if (!a->is_array()) {
    return absl::InvalidArgumentError(absl::StrCat("'", field, "' must be an array"));
  }
  std::vector<Eigen::Vector3d> out;
  out.reserve(a->size());
  for (std::size_t i = 0; i < a->size(); ++i) {
    INKCELL_ASSIGN_OR_RETURN(Eigen::Vector3d v,
                             Vector3FromJson((*a)[i], absl::StrCat(field, "[", i, "]")));
    out.push_back(v);
  }
  return out;
}

// The names plan_artifact_write.cc writes (TransitionKindName); the round-trip test holds the
// two together.
absl::StatusOr<TransitionKind> KindFromJson(const nlohmann::json& j, const std::string& where) {
  INKCELL_ASSIGN_OR_RETURN(std::string kind, JsonString(j, "kind", where));
  if (kind == "continue") return TransitionKind::kContinue;
  if (kind == "blend") return TransitionKind::kBlend;
  if (kind == "retract") return TransitionKind::kRetract;
  return absl::InvalidArgumentError(absl::StrCat("'", where, ".kind' must be continue, blend or ",
                                                 "retract, got \"", kind.substr(0, 40), "\""));
}

absl::StatusOr<InkCurve> CurveFromJson(const nlohmann::json& c, const std::string& where) {
  InkCurve ic;
  INKCELL_ASSIGN_OR_RETURN(ic.name, JsonString(c, "name", where));
  INKCELL_ASSIGN_OR_RETURN(ic.closed, JsonBool(c, "closed", where));
  INKCELL_ASSIGN_OR_RETURN(ic.length_mm, JsonNumber(c, "length_mm", where));
  INKCELL_ASSIGN_OR_RETURN(ic.points, Vectors(c, "points", where));
  INKCELL_ASSIGN_OR_RETURN(ic.normals, Vectors(c, "normals", where));
  INKCELL_ASSIGN_OR_RETURN(ic.tangents, Vectors(c, "tangents", where));
  if (ic.points.size() < 2 || ic.normals.size() != ic.points.size() ||
      ic.tangents.size() != ic.points.size()) {
    return absl::InvalidArgumentError(absl::StrCat(
        where, " needs ≥ 2 points and one normal and one tangent per point; got ", ic.points.size(),
        " points, ", ic.normals.size(), " normals, ", ic.tangents.size(), " tangents"));
  }
  return ic;
}

absl::StatusOr<Transition> TransitionFromJson(const nlohmann::json& tj, const std::string& where) {
  Transition t;
  INKCELL_ASSIGN_OR_RETURN(t.from, JsonString(tj, "from", where));
  INKCELL_ASSIGN_OR_RETURN(t.to, JsonString(tj, "to", where));
  INKCELL_ASSIGN_OR_RETURN(t.kind, KindFromJson(tj, where));
  INKCELL_ASSIGN_OR_RETURN(t.length_mm, JsonNumber(tj, "length_mm", where));
  INKCELL_ASSIGN_OR_RETURN(t.points, Vectors(tj, "points", where));
  INKCELL_ASSIGN_OR_RETURN(t.normals, Vectors(tj, "normals", where));
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* sf, JsonMember(tj, "speed_factor", where));
  if (t.normals.size() != t.points.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("'", where, ".normals' must hold one normal per point"));
  }
  if (!sf->is_array() || sf->size() != t.points.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("'", where, ".speed_factor' must hold one factor per point"));
  }
  for (std::size_t i = 0; i < sf->size(); ++i) {
    const double f = (*sf)[i].is_number() ? (*sf)[i].get<double>() : -1;
    if (!(f > 0 && f <= 1)) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ".speed_factor[", i, "] must be in (0, 1], got ", (*sf)[i].dump()));
    }
    t.speed_factor.push_back(f);
  }
  return t;
}

}  // namespace

absl::StatusOr<PlanArtifact> PlanArtifactFromJson(const nlohmann::json& j,
                                                  const ReadPlanOptions& options) {
  PlanArtifact plan;
  INKCELL_ASSIGN_OR_RETURN(std::string units, JsonString(j, "units", ""));
  INKCELL_ASSIGN_OR_RETURN(std::string frame, JsonString(j, "frame", ""));
  if (units != "mm" || frame != "scan") {
    return absl::InvalidArgumentError("not a plan (need \"units\":\"mm\", \"frame\":\"scan\")");
  }
  plan.schema_inferred = !j.contains("schema");
  if (!plan.schema_inferred) {
    INKCELL_ASSIGN_OR_RETURN(std::string schema, JsonString(j, "schema", ""));
    if (schema != kPlanSchema) {
      return absl::InvalidArgumentError(absl::StrCat("'schema' is \"", schema.substr(0, 40),
                                                     "\"; this build reads \"", kPlanSchema, "\""));
    }
  }
  // Checked first: an incomplete plan is refused whatever else is in it.
  absl::StatusOr<bool> complete = JsonBool(j, "complete", "");
  if (!complete.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("plan ", complete.status().message()));
  }
  plan.complete = *complete;
  if (!plan.complete) {
    absl::StatusOr<std::string> reason = JsonString(j, "incomplete_reason", "");
    if (!options.allow_incomplete) {  // refused either way; the reason only words the refusal
      return absl::FailedPreconditionError(absl::StrCat(
          "plan is incomplete: ", reason.ok() ? *reason : "(no incomplete_reason given)",
          ", re-plan; it must not be inked"));
    }
    if (!reason.ok()) return reason.status();
    plan.incomplete_reason = *std::move(reason);
  }
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* tsb, JsonMember(j, "T_S_B", ""));
  INKCELL_ASSIGN_OR_RETURN(plan.T_S_B, IsometryFromJson(*tsb, "T_S_B"));
  if (j.contains("T_W_S")) {  // absent: an uncalibrated plan
    INKCELL_ASSIGN_OR_RETURN(Eigen::Isometry3d T, IsometryFromJson(j["T_W_S"], "T_W_S"));
    plan.T_W_S = T;
  }
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* sphere, JsonMember(j, "sphere", ""));
  INKCELL_ASSIGN_OR_RETURN(plan.radius_mm, JsonNumber(*sphere, "radius", "sphere"));
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* curves, JsonMember(j, "curves", ""));
  if (!curves->is_array() || curves->empty()) {
    return absl::InvalidArgumentError("plan 'curves' must be a non-empty array");
  }
  for (std::size_t k = 0; k < curves->size(); ++k) {
    INKCELL_ASSIGN_OR_RETURN(InkCurve c,
                             CurveFromJson((*curves)[k], absl::StrCat("curves[", k, "]")));
    plan.curves.push_back(std::move(c));
  }
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* ts, JsonMember(j, "transitions", ""));
  if (!ts->is_array()) return absl::InvalidArgumentError("plan 'transitions' must be an array");
  for (std::size_t k = 0; k < ts->size(); ++k) {
    INKCELL_ASSIGN_OR_RETURN(Transition t,
                             TransitionFromJson((*ts)[k], absl::StrCat("transitions[", k, "]")));
    plan.transitions.push_back(std::move(t));
  }
  if (!plan.transitions.empty() && plan.transitions.size() + 1 != plan.curves.size()) {
    return absl::InvalidArgumentError(absl::StrCat("plan has ", plan.curves.size(), " curves and ",
                                                   plan.transitions.size(),
                                                   " transitions; need one transition fewer"));
  }
  return plan;
}

absl::StatusOr<PlanArtifact> ReadPlanArtifact(const std::string& path,
                                              const ReadPlanOptions& options) {
  INKCELL_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path, std::size_t{1} << 30));
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat("'", path, "' is not a JSON object"));
  }
  try {
    return PlanArtifactFromJson(j, options);
  } catch (const nlohmann::json::exception& e) {
    // Not expected (every member is type-checked before use); kept so hostile input can never
    // abort a reader. e.what() names JSON types, not the file's content.
    return absl::InvalidArgumentError(absl::StrCat(
        "'", path, "' is not a plan: a field has the wrong JSON type (", e.what(), ")"));
  }
}

}  // namespace inkcell::planning
