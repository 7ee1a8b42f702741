#include "services/planning/server/planning_service.h"

#include <filesystem>
#include <memory>

#include "absl/strings/str_cat.h"
#include "common/rpc/offload_unary.h"
#include "common/rpc/recipe_proto.h"
#include "common/rpc/status.h"
#include "common/status_macros.h"
#include "inkcell/v1/planning.grpc.pb.h"
#include "services/planning/server/stored_scan_source.h"

namespace inkcell::planning_server {
namespace {

Eigen::Vector3d Vec(const nlohmann::json& a) {
  return {a.at(0).get<double>(), a.at(1).get<double>(), a.at(2).get<double>()};
}

void SetVec(const Eigen::Vector3d& v, v1::Vector3* out) {
  out->set_x(v.x());
  out->set_y(v.y());
  out->set_z(v.z());
}

// PlanPathResponse from the stored plan.json. plan.json holds points in the scan frame S; the
// API returns them in the ball frame B.
absl::Status FillResponse(const PlanOutcome& out, bool include_points, v1::PlanPathResponse* resp) {
  try {
    const nlohmann::json& j = out.plan;
    const Eigen::Isometry3d T_B_S = out.T_S_B.inverse();
    const Eigen::Matrix3d R_B_S = T_B_S.linear();
    resp->set_plan_id(out.plan_id);
    for (const nlohmann::json& c : j.at("curves")) {
      v1::InkCurve* curve = resp->add_curves();
      curve->set_name(c.at("name").get<std::string>());
      curve->set_closed(c.at("closed").get<bool>());
      curve->set_length_mm(c.at("length_mm").get<double>());
      const nlohmann::json& pts = c.at("points");
      curve->set_point_count(pts.size());
      if (!include_points) continue;
      const nlohmann::json& nrm = c.at("normals");
      const nlohmann::json& tan = c.at("tangents");
      for (std::size_t i = 0; i < pts.size(); ++i) {
        v1::ToolPoint* p = curve->add_points();
        SetVec(T_B_S * Vec(pts.at(i)), p->mutable_position_mm());
        SetVec(R_B_S * Vec(nrm.at(i)), p->mutable_normal());
        SetVec(R_B_S * Vec(tan.at(i)), p->mutable_tangent());
      }
    }
    const nlohmann::json& stats = j.at("stats");
    resp->set_inked_length_mm(stats.at("inked_length_mm").get<double>());
    resp->set_transition_length_mm(stats.at("transition_length_mm").get<double>());
    resp->set_preview_png_path(out.dir + "/preview.png");
    resp->set_plan_json_path(out.dir + "/plan.json");
    for (const auto& [name, value] : j.at("timings_ms").items()) {
      if (!value.is_number()) continue;
      v1::Metric* m = resp->add_metrics();
      m->set_name(absl::StrCat(name, "_ms"));
      m->set_value(value.get<double>());
    }
    if (j.contains("coverage")) {  // the self-check's fraction, for the job's metrics
      v1::Metric* coverage = resp->add_metrics();
      coverage->set_name("plan_coverage");
      coverage->set_value(j.at("coverage").at("fraction").get<double>());
    }
    v1::Metric* reused = resp->add_metrics();
    reused->set_name("reused");
    reused->set_value(out.reused ? 1 : 0);
  } catch (const nlohmann::json::exception& e) {
    return absl::DataLossError(absl::StrCat("stored plan.json of ", out.plan_id, ": ", e.what()));
  }
  return absl::OkStatus();
}

class PlanningServiceImpl final : public v1::PlanningService::CallbackService {
 public:
  PlanningServiceImpl(PlanStoreOptions options, std::unique_ptr<const ScanSource> scans,
                      rpc::WorkerPool* pool)
      : options_(std::move(options)), scans_(std::move(scans)), pool_(pool) {}

  grpc::ServerUnaryReactor* PlanPath(grpc::CallbackServerContext* ctx,
                                     const v1::PlanPathRequest* req,
                                     v1::PlanPathResponse* resp) override {
    const rpc::UnaryCall call{.method = "PlanPath"};
    if (req->scan_result_id().empty()) {
      return rpc::RefuseUnary(
          ctx, call,
          absl::InvalidArgumentError("scan_result_id: empty; pass ProcessScan's result id"));
    }
    PlanRequest pr;
    pr.scan_result_id = req->scan_result_id();
    pr.recipe = req->recipe();
    if (req->has_recipe_values()) pr.recipe_values = rpc::RecipeFromProto(req->recipe_values());
    const bool include_points = req->include_points();
    return rpc::OffloadUnary(
        ctx, *pool_, call,
        [this, resp, pr = std::move(pr), include_points](std::string* note) -> absl::Status {
          absl::StatusOr<PlanOutcome> out = planning_server::PlanPath(options_, *scans_, pr);
          if (!out.ok()) return out.status();
          *note = absl::StrCat(out->plan_id, out->reused ? " (stored)" : " (computed)");
          return FillResponse(*out, include_points, resp);
        });
  }

 private:
  const PlanStoreOptions options_;
  const std::unique_ptr<const ScanSource> scans_;
  rpc::WorkerPool* pool_;
};

}  // namespace

rpc::MethodRoles PlanningServiceRoles() {
  using rpc::Role;
  return {{"/inkcell.v1.PlanningService/PlanPath", {Role::kOperator, Role::kAdmin}}};
}

absl::StatusOr<std::unique_ptr<grpc::Service>> MakePlanningService(const PlanStoreOptions& options,
                                                                   rpc::WorkerPool* pool) {
  PlanStoreOptions o = options;
  std::error_code ec;
  if (!o.data_dir.empty()) o.data_dir = std::filesystem::absolute(o.data_dir, ec).string();
  if (!o.scan_data_dir.empty()) {
    o.scan_data_dir = std::filesystem::absolute(o.scan_data_dir, ec).string();
  }
  INKCELL_RETURN_IF_ERROR(PreparePlanDataDir(o));
  // The wiring point: in the cell, scans come from the scan service's store.
  auto scans = std::make_unique<const StoredScanSource>(o.scan_data_dir);
  return std::unique_ptr<grpc::Service>(
      new PlanningServiceImpl(std::move(o), std::move(scans), pool));
}

}  // namespace inkcell::planning_server
