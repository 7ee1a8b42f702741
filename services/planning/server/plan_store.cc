#include "services/planning/server/plan_store.h"

#include <filesystem>
#include <optional>

#include "absl/strings/str_cat.h"
#include "common/atomic_dir.h"
#include "common/client_text.h"
#include "common/file_util.h"
#include "common/ids.h"
#include "common/json_util.h"
#include "common/recipe.h"
#include "common/retention.h"
#include "common/sha256.h"
#include "common/status_macros.h"
#include "common/stopwatch.h"
#include "services/planning/core/plan_artifact.h"
#include "services/planning/core/planner.h"
#include "services/planning/core/preview.h"

namespace inkcell::planning_server {
namespace {

namespace fs = std::filesystem;

// Bump when the planner's output for the same input changes, so old plans are not reused.
// v2: the self-check (coverage, junctions, "complete"); an incomplete plan is never stored.
constexpr char kPlanVersion[] = "inkcell-plan-v2";

std::string PlansDir(const PlanStoreOptions& o) { return o.data_dir + "/plans"; }

absl::StatusOr<nlohmann::json> ReadJson(const std::string& path) {
  INKCELL_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path, std::size_t{1} << 30));
  nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) {
    return absl::DataLossError(absl::StrCat(path, " is not a JSON object"));
  }
  return j;
}

// The stored plan.json, checked against the contract (plan_artifact.h): a stored file that is not
// one is DATA_LOSS. An incomplete plan is never stored (PlanPath refuses first); it is refused here
// anyway so no path hands one to motion.
absl::Status ReadBack(PlanOutcome* out) {
  const std::string path = out->dir + "/plan.json";
  INKCELL_ASSIGN_OR_RETURN(out->plan, ReadJson(path));
  absl::StatusOr<planning::PlanArtifact> plan = planning::PlanArtifactFromJson(out->plan);
  if (plan.status().code() == absl::StatusCode::kFailedPrecondition) {
    return absl::FailedPreconditionError(
        absl::StrCat("plan is incomplete: stored plan ", out->plan_id,
                     " did not pass its self-check, re-plan; it must not be inked"));
  }
  if (!plan.ok()) return absl::DataLossError(absl::StrCat(path, ": ", plan.status().message()));
  out->T_S_B = plan->T_S_B;
  return absl::OkStatus();
}

}  // namespace

absl::Status PlanStoreOptions::Validate() const {
  if (data_dir.empty()) return absl::InvalidArgumentError("--data-dir: required");
  if (scan_data_dir.empty()) {
    return absl::InvalidArgumentError("--scan-data: required (the scan service's --data-dir)");
  }
  return absl::OkStatus();
}

absl::Status PreparePlanDataDir(const PlanStoreOptions& options) {
  INKCELL_RETURN_IF_ERROR(options.Validate());
  std::error_code ec;
  fs::create_directories(PlansDir(options), ec);
  if (ec) {
    return absl::InternalError(
        absl::StrCat("--data-dir: cannot create ", PlansDir(options), ": ", ec.message()));
  }
  return absl::OkStatus();
}

absl::StatusOr<PlanOutcome> PlanPath(const PlanStoreOptions& options, const ScanSource& scans,
                                     const PlanRequest& req) {
  INKCELL_ASSIGN_OR_RETURN(PlanningScan scan, scans.Load(req.scan_result_id));
  absl::StatusOr<Recipe> recipe;
  if (req.recipe_values) {
    // The caller's values, e.g. a job's stored recipe: every value counts, min_plan_coverage too.
    if (absl::Status s = req.recipe_values->Validate(); !s.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("recipe_values: ", s.message()));
    }
    recipe = *req.recipe_values;
  } else {
    const std::string recipe_name = req.recipe.empty() ? scan.recipe : req.recipe;
    recipe = BuiltinRecipe(recipe_name);
    if (!recipe.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("recipe: '", ClientText(recipe_name),
                       "' is not a recipe of this server; say size5, size6 or size7"));
    }
  }
  const std::string recipe_json = RecipeToJson(*recipe);
  PlanOutcome out;
  out.plan_id = absl::StrCat(
      "pl-", Sha256Hex(absl::StrCat(kPlanVersion, "\n", req.scan_result_id, "\n", recipe_json))
                 .substr(0, 32));
  out.dir = absl::StrCat(PlansDir(options), "/", out.plan_id);
  // Reused: renew its lease first (see scan_store.cc); gone meanwhile means it is made anew.
  if (absl::Status touched = TouchArtifact(PlansDir(options), out.plan_id);
      fs::exists(out.dir + "/plan.json") && touched.ok()) {
    INKCELL_RETURN_IF_ERROR(ReadBack(&out));
    out.reused = true;
    return out;
  } else if (!touched.ok() && !absl::IsNotFound(touched)) {
    return touched;
  }

  const Clock::time_point t0 = Clock::now();
  const PlanningScan& sr = scan;
  planning::PlannerOptions po = planning::PlannerOptions::ForRecipe(*recipe);
  INKCELL_ASSIGN_OR_RETURN(planning::PlanResult plan,
                           planning::PlanInkPath(sr.groove_B, sr.radius_mm, po));
  if (!plan.complete) {
    // Nothing is stored: a repeat plans again and fails the same way, it never reuses a refusal.
    return absl::FailedPreconditionError(
        absl::StrCat("plan is incomplete: ",
                     planning::IncompletePlanReason(plan, po.min_plan_coverage, sr.T_S_B),
                     "; it must not be inked"));
  }
  const planning::PlanScan plan_scan{.center_S = sr.center_S,
                                     .radius_mm = sr.radius_mm,
                                     .T_S_B = sr.T_S_B,
                                     .scan_total_ms = sr.scan_total_ms};
  nlohmann::json j =
      planning::PlanArtifactJson(plan_scan, plan, std::nullopt, po.min_plan_coverage);
  j["plan_id"] = out.plan_id;
  j["scan_result_id"] = req.scan_result_id;
  j["recipe"] = recipe->name;
  j["files"] = {{"preview_png", "preview.png"}};

  INKCELL_ASSIGN_OR_RETURN(
      Published published,
      PublishDirectory(PlansDir(options), out.plan_id, [&](const std::string& tmp) -> absl::Status {
        planning::PreviewInput pin;
        pin.cloud_B = sr.cleaned_B;
        pin.radius_mm = sr.radius_mm;
        pin.curves = plan.curves;
        pin.transitions = plan.transitions;
        pin.nodes = plan.nodes;
        pin.uncovered = plan.coverage.uncovered;
        pin.junctions = plan.junctions;
        pin.title = absl::StrCat(out.plan_id, " (", req.scan_result_id, "): ", plan.curves.size(),
                                 " curves");
        planning::PreviewOptions popt;
        popt.layer_step_deg = po.slice_step_deg;
        INKCELL_RETURN_IF_ERROR(planning::WritePlanPreview(tmp + "/preview.png", pin, popt));
        return planning::WritePlanArtifact(tmp + "/plan.json", j);
      }));
  // Another request for the same plan finished first: its plan is the same one.
  if (published == Published::kExisting && !fs::exists(out.dir + "/plan.json")) {
    return absl::InternalError(
        absl::StrCat("cannot rename into ", out.dir, ": it exists without plan.json"));
  }
  out.compute_ms = MillisecondsSince(t0);
  INKCELL_RETURN_IF_ERROR(ReadBack(&out));
  return out;
}

absl::StatusOr<planning::PlanArtifact> LoadStoredPlan(const std::string& data_dir,
                                                      absl::string_view plan_id) {
  INKCELL_RETURN_IF_ERROR(ValidateId("plan_id", plan_id));
  const fs::path path = fs::path(data_dir) / "plans" / std::string(plan_id) / "plan.json";
  std::error_code e;
  if (!fs::is_regular_file(path, e)) {
    return absl::NotFoundError(
        absl::StrCat("plan_id: no plan '", ClientText(plan_id), "' in ", data_dir));
  }
  return planning::ReadPlanArtifact(path.string());
}

}  // namespace inkcell::planning_server
