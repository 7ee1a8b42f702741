// scan.json, the scan stage's file contract: written by `inkcell scan` and the scan service, read
// by the planning service (and anything else downstream). One writer and one reader, so the two
// cannot drift. The clouds are not in it: the scan service stores them beside it as PLY.
//
//   {"schema": "inkcell.scan/1", "units": "mm", "frame": "scan", "recipe": "size5",
//    "units_detected": "mm|m", "units_reason": "...",
//    "sphere": {center, radius, inlier_ratio, rms_residual_mm, ransac_iterations, ransac_center,
//               ransac_radius, refined_points},
//    "T_S_B": [[4x4 row-major]],
//    "frame_fit": {method, residual_mm, ring_angle_deg,
//                  pca|rings: {method, valid, ring_points [2], x_axis, residual_mm|null}},
//    "counts": {...}, "timings_ms": {...},
//    ...the writer's own members (input, files, ids), kept as they are}
//
// Everything in S, mm, ms. Reading refuses an unknown "schema" and any missing or wrongly typed
// member, naming it; nothing takes a default. Files without "schema" were written before the
// field existed; every such file the product wrote has exactly the version-1 layout, so it is
// read as inkcell.scan/1 (strictly) and ScanArtifact::schema_inferred says so, for the caller to
// note. Candidates store only their X axis: the chosen frame's rotation comes back from T_S_B, the
// other candidate's as the smallest rotation taking x̂ to its X axis.
//
//   INKCELL_RETURN_IF_ERROR(scan::WriteScanArtifact("scan.json", result, "size5", {}));
//   INKCELL_ASSIGN_OR_RETURN(scan::ScanArtifact a, scan::ReadScanArtifact("scan.json"));
//   double r = a.result.sphere.radius_mm;
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "nlohmann/json.hpp"
#include "services/scan/core/scan_stage.h"

namespace inkcell::scan {

/// The version this build writes and the only one it reads.
inline constexpr char kScanSchema[] = "inkcell.scan/1";

/// scan.json read back.
struct ScanArtifact {
  ScanResult result;   ///< all but the clouds (cleaned_B, groove_B empty) and surface counts
  std::string recipe;  ///< the recipe's name the scan ran with
  nlohmann::json extra = nlohmann::json::object();  ///< members outside the contract, as stored
  bool schema_inferred = false;  ///< the file had no "schema" (written before versioning)
};

/// scan.json's document. `extra` is an object of the writer's own members; a member with a
/// contract name is overwritten by the contract's value.
nlohmann::json ScanArtifactJson(const ScanResult& result, absl::string_view recipe,
                                const nlohmann::json& extra);

/// Writes ScanArtifactJson atomically (temporary file + rename), indented for people.
absl::Status WriteScanArtifact(const std::string& path, const ScanResult& result,
                               absl::string_view recipe, const nlohmann::json& extra);

/// Reads a parsed scan.json. INVALID_ARGUMENT naming the member for an unknown schema and for a
/// missing, wrongly typed or non-finite member.
absl::StatusOr<ScanArtifact> ScanArtifactFromJson(const nlohmann::json& j);

/// Reads scan.json: NOT_FOUND when there is no file; INVALID_ARGUMENT "<path>: ..." when it is
/// not JSON or not a scan.json (ScanArtifactFromJson).
absl::StatusOr<ScanArtifact> ReadScanArtifact(const std::string& path);

}  // namespace inkcell::scan
