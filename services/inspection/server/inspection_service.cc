#include "services/inspection/server/inspection_service.h"

#include <filesystem>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/raster.h"
#include "common/recipe.h"
#include "common/rpc/call_metadata.h"
#include "common/rpc/log.h"
#include "common/rpc/status.h"
#include "inkcell/v1/inspection.grpc.pb.h"
#include "services/inspection/core/image_io.h"
#include "services/inspection/core/inspection.h"

namespace inkcell::inspection_server {

namespace {

absl::Status CheckPath(const std::string& field, const std::string& path,
                       const InspectionServiceOptions& o) {
  if (path.empty()) return absl::InvalidArgumentError(absl::StrCat(field, ": empty"));
  if (o.file_root.empty()) return absl::OkStatus();
  const std::filesystem::path p = std::filesystem::weakly_canonical(path);
  const std::filesystem::path root = std::filesystem::weakly_canonical(o.file_root);
  const auto rel = p.lexically_relative(root);
  if (rel.empty() || *rel.begin() == "..") {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ": '", path, "' is outside the allowed directory ", o.file_root));
  }
  return absl::OkStatus();
}

absl::StatusOr<inspection::Photo> ReadImage(const std::string& field, const v1::Image& image,
                                            const InspectionServiceOptions& o) {
  switch (image.source_case()) {
    case v1::Image::kPath: {
      absl::Status ok = CheckPath(absl::StrCat(field, ".path"), image.path(), o);
      if (!ok.ok()) return ok;
      absl::StatusOr<inspection::Photo> p = inspection::ReadPhoto(image.path());
      if (!p.ok()) {
        return absl::Status(p.status().code(),
                            absl::StrCat(field, ".path: ", p.status().message()));
      }
      return p;
    }
    case v1::Image::kData: {
      absl::StatusOr<inspection::Photo> p =
          inspection::DecodePhoto(image.data(), absl::StrCat(field, ".data"));
      return p;
    }
    default:
      return absl::InvalidArgumentError(absl::StrCat(field, ": neither path nor data is set"));
  }
}

}  // namespace

rpc::MethodRoles InspectionServiceRoles() {
  return {{"/inkcell.v1.InspectionService/Inspect", {rpc::Role::kOperator, rpc::Role::kAdmin}}};
}

absl::StatusOr<v1::InspectionReport> RunInspect(const v1::InspectRequest& req,
                                                const InspectionServiceOptions& o) {
  const absl::Time start = absl::Now();
  absl::StatusOr<Recipe> recipe = LoadRecipe(req.recipe().empty() ? "size5" : req.recipe());
  if (!recipe.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("recipe: ", recipe.status().message()));
  }
  if (!req.overlay_png_path().empty()) {
    absl::Status ok = CheckPath("overlay_png_path", req.overlay_png_path(), o);
    if (!ok.ok()) return ok;
  }
  absl::StatusOr<inspection::Photo> before = ReadImage("before", req.before(), o);
  if (!before.ok()) return before.status();
  absl::StatusOr<inspection::Photo> after = ReadImage("after", req.after(), o);
  if (!after.ok()) return after.status();
  inspection::InspectionOptions options = inspection::InspectionOptions::ForRecipe(*recipe);
  options.model_path = o.model_path;
  absl::StatusOr<inspection::InspectionResult> r = inspection::Inspect(*before, *after, options);
  if (!r.ok()) return r.status();
  v1::InspectionReport rep;
  const inspection::InspectionMetrics& m = r->metrics;
  rep.set_coverage(m.all.coverage);
  rep.set_overflow_of_ink(m.all.overflow_of_ink);
  rep.set_overflow_of_groove(m.all.overflow_of_groove);
  rep.set_pass(m.pass);
  v1::Registration* reg = rep.mutable_registration();
  reg->set_ok(true);
  reg->set_method(r->registration.method);
  reg->set_residual(r->registration.residual);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j)
      reg->mutable_homography()->add_m(r->registration.H_after_before(i, j));
  }
  if (m.has_regions) {
    for (auto [name, region] :
         {std::pair{"poles", &m.polar}, std::pair{"elsewhere", &m.elsewhere}}) {
      v1::RegionMetrics* rm = rep.add_regions();
      rm->set_region(name);
      rm->set_coverage(region->coverage);
      rm->set_overflow_of_ink(region->overflow_of_ink);
    }
  }
  if (!req.overlay_png_path().empty()) {
    const Image overlay =
        inspection::RenderOverlay(inspection::ToGrey(*before), r->groove, r->ink, r->inspected, m);
    absl::Status w = WritePng(req.overlay_png_path(), overlay);
    if (!w.ok()) {
      return absl::Status(w.code(), absl::StrCat("overlay_png_path: ", w.message()));
    }
    rep.set_overlay_png_path(req.overlay_png_path());
  }
  for (const auto& [step, ms] : r->timings_ms) {
    v1::Metric* metric = rep.add_metrics();
    metric->set_name(absl::StrCat(step, "_ms"));
    metric->set_value(ms);
  }
  v1::Metric* total = rep.add_metrics();
  total->set_name("total_ms");
  total->set_value(absl::ToDoubleMilliseconds(absl::Now() - start));
  return rep;
}

namespace {

class InspectionServiceImpl final : public v1::InspectionService::CallbackService {
 public:
  InspectionServiceImpl(InspectionServiceOptions options, rpc::WorkerPool* pool)
      : options_(std::move(options)), pool_(pool) {}

  grpc::ServerUnaryReactor* Inspect(grpc::CallbackServerContext* ctx, const v1::InspectRequest* req,
                                    v1::InspectionReport* resp) override {
    grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
    const absl::Time start = absl::Now();
    const std::string job = rpc::ClientMetadata(*ctx, rpc::kJobIdMetadata);
    absl::Status queued = pool_->Submit([this, ctx, req, resp, reactor, start, job] {
      if (ctx->IsCancelled()) {
        reactor->Finish(grpc::Status(grpc::StatusCode::CANCELLED, "cancelled before it ran"));
        return;
      }
      absl::StatusOr<v1::InspectionReport> r = RunInspect(*req, options_);
      absl::Status s = r.status();
      if (r.ok()) *resp = *std::move(r);
      const std::string code = absl::StatusCodeToString(s.code());
      rpc::LogFields f;
      f.method = "Inspect";
      f.job_id = job;
      f.ball_id = req->ball_id();
      f.code = code;
      f.ms = absl::ToDoubleMilliseconds(absl::Now() - start);
      f.detail = s.message();
      rpc::Log(s.ok() ? rpc::LogLevel::kInfo : rpc::LogLevel::kWarning, "inspect", f);
      reactor->Finish(rpc::ToGrpcStatus(s));
    });
    if (!queued.ok()) {
      reactor->Finish(rpc::ToGrpcStatus(absl::ResourceExhaustedError(
          absl::StrCat("inspection service busy: ", queued.message()))));
    }
    return reactor;
  }

 private:
  InspectionServiceOptions options_;
  rpc::WorkerPool* pool_;
};

}  // namespace

std::unique_ptr<grpc::Service> MakeInspectionService(const InspectionServiceOptions& options,
                                                     rpc::WorkerPool* pool) {
  return std::make_unique<InspectionServiceImpl>(options, pool);
}

}  // namespace inkcell::inspection_server
