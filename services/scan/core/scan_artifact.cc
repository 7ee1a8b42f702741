#include "services/scan/core/scan_artifact.h"

#include <cmath>
#include <set>

#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "common/json_util.h"
#include "common/status_macros.h"

namespace inkcell::scan {
namespace {

// The contract's top-level members; everything else is the writer's own (ScanArtifact::extra).
const std::set<std::string>& ContractKeys() {
  static const std::set<std::string> keys = {
      "schema", "units", "frame",     "recipe", "units_detected", "units_reason",
      "sphere", "T_S_B", "frame_fit", "counts", "timings_ms"};
  return keys;
}

nlohmann::json CandidateJson(const FrameCandidate& f) {
  nlohmann::json j = {{"method", FrameMethodName(f.method)},
                      {"valid", f.valid},
                      {"ring_points", {f.ring_points[0], f.ring_points[1]}},
                      {"x_axis", ToJson(Eigen::Vector3d(f.R_S_B.col(0)))}};
  // JSON has no infinity: an invalid frame's residual is null.
  j["residual_mm"] =
      std::isfinite(f.residual_mm) ? nlohmann::json(f.residual_mm) : nlohmann::json();
  return j;
}

absl::StatusOr<FrameMethod> MethodFromJson(const nlohmann::json& j, absl::string_view where) {
  INKCELL_ASSIGN_OR_RETURN(std::string m, JsonString(j, "method", where));
  if (m == "pca") return FrameMethod::kPca;
  if (m == "rings") return FrameMethod::kRings;
  return absl::InvalidArgumentError(absl::StrCat("'", JsonPath(where, "method"),
                                                 "' must be \"pca\" or \"rings\", got \"",
                                                 m.substr(0, 40), "\""));
}

absl::StatusOr<FrameCandidate> CandidateFromJson(const nlohmann::json& frame_fit, const char* key) {
  const std::string where = absl::StrCat("frame_fit.", key);
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* j, JsonMember(frame_fit, key, "frame_fit"));
  FrameCandidate f;
  INKCELL_ASSIGN_OR_RETURN(f.method, MethodFromJson(*j, where));
  INKCELL_ASSIGN_OR_RETURN(f.valid, JsonBool(*j, "valid", where));
  INKCELL_ASSIGN_OR_RETURN(f.residual_mm, JsonNumberOrInfinity(*j, "residual_mm", where));
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* rp, JsonMember(*j, "ring_points", where));
  for (int i = 0; i < 2; ++i) {
    if (!rp->is_array() || rp->size() != 2 || !(*rp)[i].is_number_unsigned()) {
      return absl::InvalidArgumentError(
          absl::StrCat("'", where, ".ring_points' must be two non-negative integers"));
    }
    f.ring_points[i] = (*rp)[i].get<std::size_t>();
  }
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* x, JsonMember(*j, "x_axis", where));
  INKCELL_ASSIGN_OR_RETURN(Eigen::Vector3d axis, Vector3FromJson(*x, where + ".x_axis"));
  if (axis.norm() < 0.5) {
    return absl::InvalidArgumentError(absl::StrCat("'", where, ".x_axis' is not a unit vector"));
  }
  // Only the X axis is stored: the smallest rotation that takes x̂ there.
  f.R_S_B = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitX(), axis.normalized())
                .toRotationMatrix();
  return f;
}

template <typename T>
absl::Status Count(const nlohmann::json& j, const char* key, absl::string_view where, T* out) {
  INKCELL_ASSIGN_OR_RETURN(std::uint64_t v, JsonCount(j, key, where));
  *out = static_cast<T>(v);
  return absl::OkStatus();
}

absl::Status Number(const nlohmann::json& j, const char* key, absl::string_view where,
                    double* out) {
  INKCELL_ASSIGN_OR_RETURN(*out, JsonNumber(j, key, where));
  return absl::OkStatus();
}

absl::Status SchemaFromJson(const nlohmann::json& j, bool* inferred) {
  *inferred = !j.contains("schema");
  if (*inferred) return absl::OkStatus();
  INKCELL_ASSIGN_OR_RETURN(std::string schema, JsonString(j, "schema", ""));
  if (schema != kScanSchema) {
    return absl::InvalidArgumentError(absl::StrCat("'schema' is \"", schema.substr(0, 40),
                                                   "\"; this build reads \"", kScanSchema, "\""));
  }
  return absl::OkStatus();
}

}  // namespace

nlohmann::json ScanArtifactJson(const ScanResult& r, absl::string_view recipe,
                                const nlohmann::json& extra) {
  nlohmann::json j = extra.is_object() ? extra : nlohmann::json::object();
  const SphereFit& s = r.sphere;
  j["schema"] = kScanSchema;
  j["units"] = "mm";
  j["frame"] = "scan";
  j["recipe"] = std::string(recipe);
  j["units_detected"] = UnitsName(r.units_detected);
  j["units_reason"] = r.units_reason;
  j["sphere"] = {{"center", ToJson(s.center)},
                 {"radius", s.radius_mm},
                 {"inlier_ratio", s.inlier_ratio},
                 {"rms_residual_mm", s.rms_residual_mm},
                 {"ransac_iterations", s.ransac_iterations},
                 {"ransac_center", ToJson(s.ransac_center)},
                 {"ransac_radius", s.ransac_radius_mm},
                 {"refined_points", s.refined_points}};
  j["T_S_B"] = ToJson(r.T_S_B);
  j["frame_fit"] = {{"method", FrameMethodName(r.frame.chosen.method)},
                    {"residual_mm", r.frame.chosen.residual_mm},
                    {"ring_angle_deg", r.frame.ring_angle_deg},
                    {"pca", CandidateJson(r.frame.pca)},
                    {"rings", CandidateJson(r.frame.rings)}};
  const ScanCounts& c = r.counts;
  j["counts"] = {{"input", c.input},
                 {"after_voxel", c.after_voxel},
                 {"after_outliers", c.after_outliers},
                 {"removed_sparse", c.removed_sparse},
                 {"removed_statistic", c.removed_statistic},
                 {"sphere_inliers", c.sphere_inliers},
                 {"groove_candidates", c.groove_candidates},
                 {"groove_points", c.groove_points},
                 {"groove_clusters", c.groove_clusters},
                 {"dense_groove_points", c.dense_groove_points}};
  const ScanTimings& t = r.timings;
  j["timings_ms"] = {{"units", t.units_ms},   {"voxel", t.voxel_ms},   {"outliers", t.outliers_ms},
                     {"sphere", t.sphere_ms}, {"groove", t.groove_ms}, {"frame", t.frame_ms},
                     {"total", t.total_ms}};
  return j;
}

absl::Status WriteScanArtifact(const std::string& path, const ScanResult& result,
                               absl::string_view recipe, const nlohmann::json& extra) {
  return WriteFileAtomic(path, ScanArtifactJson(result, recipe, extra).dump(2) + "\n");
}

absl::StatusOr<ScanArtifact> ScanArtifactFromJson(const nlohmann::json& j) {
  ScanArtifact a;
  INKCELL_RETURN_IF_ERROR(JsonMember(j, "units", "").status());  // j is an object from here on
  INKCELL_RETURN_IF_ERROR(SchemaFromJson(j, &a.schema_inferred));
  INKCELL_ASSIGN_OR_RETURN(std::string units, JsonString(j, "units", ""));
  INKCELL_ASSIGN_OR_RETURN(std::string frame, JsonString(j, "frame", ""));
  if (units != "mm" || frame != "scan") {
    return absl::InvalidArgumentError(
        "'units' and 'frame' must be \"mm\" and \"scan\" (a scan.json is in S, millimetres)");
  }
  INKCELL_ASSIGN_OR_RETURN(a.recipe, JsonString(j, "recipe", ""));
  ScanResult& r = a.result;
  INKCELL_ASSIGN_OR_RETURN(std::string detected, JsonString(j, "units_detected", ""));
  absl::StatusOr<Units> u = ParseUnits(detected);
  if (!u.ok() || *u == Units::kAuto) {
    return absl::InvalidArgumentError(absl::StrCat(
        "'units_detected' must be \"mm\" or \"m\", got \"", detected.substr(0, 40), "\""));
  }
  r.units_detected = *u;
  r.scale_to_mm = *u == Units::kMetres ? 1000.0 : 1.0;
  INKCELL_ASSIGN_OR_RETURN(r.units_reason, JsonString(j, "units_reason", ""));

  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* sphere, JsonMember(j, "sphere", ""));
  SphereFit& s = r.sphere;
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* c, JsonMember(*sphere, "center", "sphere"));
  INKCELL_ASSIGN_OR_RETURN(s.center, Vector3FromJson(*c, "sphere.center"));
  INKCELL_RETURN_IF_ERROR(Number(*sphere, "radius", "sphere", &s.radius_mm));
  INKCELL_RETURN_IF_ERROR(Number(*sphere, "inlier_ratio", "sphere", &s.inlier_ratio));
  INKCELL_RETURN_IF_ERROR(Number(*sphere, "rms_residual_mm", "sphere", &s.rms_residual_mm));
  INKCELL_RETURN_IF_ERROR(Count(*sphere, "ransac_iterations", "sphere", &s.ransac_iterations));
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* rc,
                           JsonMember(*sphere, "ransac_center", "sphere"));
  INKCELL_ASSIGN_OR_RETURN(s.ransac_center, Vector3FromJson(*rc, "sphere.ransac_center"));
  INKCELL_RETURN_IF_ERROR(Number(*sphere, "ransac_radius", "sphere", &s.ransac_radius_mm));
  INKCELL_RETURN_IF_ERROR(Count(*sphere, "refined_points", "sphere", &s.refined_points));
  if (!(s.radius_mm > 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("'sphere.radius' must be > 0, got ", s.radius_mm));
  }

  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* tsb, JsonMember(j, "T_S_B", ""));
  INKCELL_ASSIGN_OR_RETURN(r.T_S_B, IsometryFromJson(*tsb, "T_S_B"));

  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* ff, JsonMember(j, "frame_fit", ""));
  INKCELL_ASSIGN_OR_RETURN(r.frame.pca, CandidateFromJson(*ff, "pca"));
  INKCELL_ASSIGN_OR_RETURN(r.frame.rings, CandidateFromJson(*ff, "rings"));
  INKCELL_RETURN_IF_ERROR(Number(*ff, "ring_angle_deg", "frame_fit", &r.frame.ring_angle_deg));
  INKCELL_ASSIGN_OR_RETURN(FrameMethod chosen, MethodFromJson(*ff, "frame_fit"));
  r.frame.chosen = chosen == FrameMethod::kPca ? r.frame.pca : r.frame.rings;
  INKCELL_ASSIGN_OR_RETURN(r.frame.chosen.residual_mm,
                           JsonNumberOrInfinity(*ff, "residual_mm", "frame_fit"));
  r.frame.chosen.R_S_B = r.T_S_B.linear();
  (chosen == FrameMethod::kPca ? r.frame.pca : r.frame.rings).R_S_B = r.T_S_B.linear();

  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* counts, JsonMember(j, "counts", ""));
  ScanCounts& n = r.counts;
  for (auto [key, out] : {std::pair{"input", &n.input},
                          {"after_voxel", &n.after_voxel},
                          {"after_outliers", &n.after_outliers},
                          {"removed_sparse", &n.removed_sparse},
                          {"removed_statistic", &n.removed_statistic},
                          {"sphere_inliers", &n.sphere_inliers},
                          {"groove_candidates", &n.groove_candidates},
                          {"groove_points", &n.groove_points},
                          {"groove_clusters", &n.groove_clusters},
                          {"dense_groove_points", &n.dense_groove_points}}) {
    INKCELL_RETURN_IF_ERROR(Count(*counts, key, "counts", out));
  }
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* timings, JsonMember(j, "timings_ms", ""));
  ScanTimings& t = r.timings;
  for (auto [key, out] : {std::pair{"units", &t.units_ms},
                          {"voxel", &t.voxel_ms},
                          {"outliers", &t.outliers_ms},
                          {"sphere", &t.sphere_ms},
                          {"groove", &t.groove_ms},
                          {"frame", &t.frame_ms},
                          {"total", &t.total_ms}}) {
    INKCELL_RETURN_IF_ERROR(Number(*timings, key, "timings_ms", out));
  }
  for (const auto& [key, value] : j.items()) {
    if (!ContractKeys().contains(key)) a.extra[key] = value;
  }
  return a;
}

absl::StatusOr<ScanArtifact> ReadScanArtifact(const std::string& path) {
  INKCELL_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path, std::size_t{64} << 20));
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": not a JSON object"));
  }
  absl::StatusOr<ScanArtifact> a = ScanArtifactFromJson(j);
  if (!a.ok())
    return absl::Status(a.status().code(), absl::StrCat(path, ": ", a.status().message()));
  return a;
}

}  // namespace inkcell::scan
