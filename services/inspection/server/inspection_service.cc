#include "services/inspection/server/inspection_service.h"

#include <filesystem>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/time/clock.h"
#include "common/client_text.h"
#include "common/file_root.h"
#include "common/raster.h"
#include "common/recipe.h"
#include "common/rpc/offload_unary.h"
#include "common/rpc/status.h"
#include "common/rpc/transform_proto.h"
#include "common/status_macros.h"
#include "inkcell/v1/inspection.grpc.pb.h"
#include "services/inspection/core/image_io.h"
#include "services/inspection/core/inspection.h"

namespace inkcell::inspection_server {

namespace {

// Image, recipe and overlay paths are the client's: opened beneath the file root only.
absl::StatusOr<FileRoot> OpenRoot(const InspectionServiceOptions& o) {
  absl::StatusOr<FileRoot> root = FileRoot::Open(o.EffectiveFileRoot());
  if (!root.ok()) return absl::InternalError(absl::StrCat("file root: ", root.status().message()));
  return root;
}

absl::StatusOr<inspection::Photo> ReadImage(const std::string& field, const v1::Image& image,
                                            const FileRoot& root) {
  const inspection::PhotoReadOptions limits;
  switch (image.source_case()) {
    case v1::Image::kPath: {
      const std::string f = absl::StrCat(field, ".path");
      absl::StatusOr<std::string> bytes =
          root.ReadFile(f, image.path(), static_cast<std::size_t>(limits.max_file_bytes));
      if (!bytes.ok()) return bytes.status();
      return inspection::DecodePhoto(*bytes, absl::StrCat(f, " '", ClientText(image.path()), "'"),
                                     limits);
    }
    case v1::Image::kData:
      return inspection::DecodePhoto(image.data(), absl::StrCat(field, ".data"), limits);
    default:
      return absl::InvalidArgumentError(absl::StrCat(field, ": neither path nor data is set"));
  }
}

// A groove or camera model file beneath the file root; INVALID_ARGUMENT naming the field.
template <typename Model>
absl::StatusOr<Model> ReadModel(const char* field, const std::string& path, const FileRoot& root,
                                std::size_t max_bytes,
                                absl::StatusOr<Model> (*parse)(absl::string_view)) {
  absl::StatusOr<std::string> json = root.ReadFile(field, path, max_bytes);
  if (!json.ok()) return json.status();
  absl::StatusOr<Model> m = parse(*json);
  if (!m.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, " '", ClientText(path), "': ", m.status().message()));
  }
  return m;
}

// The scan's grooves a request carries: by path (the groove and camera model files beneath the
// root) or the cell's way (the model inline and the ball's pose in W, for the service's
// calibration); none, or INVALID_ARGUMENT naming the field.
struct RequestGrooves {
  std::optional<inspection::GrooveModel> model;
  std::optional<inspection::CameraModel> camera;  // by path
  std::optional<Eigen::Isometry3d> T_W_B;         // inline
};

absl::StatusOr<RequestGrooves> ReadRequestGrooves(const v1::InspectRequest& req,
                                                  const FileRoot& root) {
  RequestGrooves g;
  if (req.groove_model_path().empty() != req.camera_model_path().empty()) {
    return absl::InvalidArgumentError(
        "groove_model_path and camera_model_path go together (the scan's grooves are seen "
        "through the camera)");
  }
  if (!req.groove_model_path().empty()) {
    INKCELL_ASSIGN_OR_RETURN(g.model, ReadModel<inspection::GrooveModel>(
                                          "groove_model_path", req.groove_model_path(), root,
                                          std::size_t{64} << 20, inspection::ParseGrooveModel));
    INKCELL_ASSIGN_OR_RETURN(g.camera, ReadModel<inspection::CameraModel>(
                                           "camera_model_path", req.camera_model_path(), root,
                                           std::size_t{1} << 20, inspection::ParseCameraModel));
  }
  if (req.groove_model_json().empty() && !req.has_t_w_b()) return g;
  if (req.groove_model_json().empty() || !req.has_t_w_b()) {
    return absl::InvalidArgumentError(
        "groove_model_json and t_w_b go together (the scan's grooves, and where the ball is "
        "in the cell when photographed)");
  }
  if (!req.groove_model_path().empty()) {
    return absl::InvalidArgumentError(
        "groove_model_json and groove_model_path: send the scan's grooves one way, not both");
  }
  if (req.groove_model_json().size() > (std::size_t{4} << 20)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "groove_model_json: ", req.groove_model_json().size(), " bytes, more than 4 MiB"));
  }
  absl::StatusOr<inspection::GrooveModel> model =
      inspection::ParseGrooveModel(req.groove_model_json());
  if (!model.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("groove_model_json: ", model.status().message()));
  }
  g.model = *std::move(model);
  INKCELL_ASSIGN_OR_RETURN(g.T_W_B, rpc::TransformFromProto(req.t_w_b(), "t_w_b"));
  return g;
}

// A built-in recipe name, or a JSON recipe file beneath the file root (at most 1 MiB).
absl::StatusOr<Recipe> ResolveRecipe(const std::string& name, const FileRoot& root) {
  if (name.empty()) return BuiltinRecipe("size5");
  if (absl::StatusOr<Recipe> builtin = BuiltinRecipe(name); builtin.ok()) return builtin;
  absl::StatusOr<std::string> json = root.ReadFile("recipe", name, std::size_t{1} << 20);
  if (!json.ok()) {
    if (json.status().code() != absl::StatusCode::kNotFound) return json.status();
    return absl::InvalidArgumentError(
        absl::StrCat("recipe: '", ClientText(name),
                     "' is neither a built-in recipe (size5, size6, size7) nor a file beneath the "
                     "file root"));
  }
  absl::StatusOr<Recipe> r = RecipeFromJson(*json);
  if (!r.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("recipe '", ClientText(name), "': ", r.status().message()));
  }
  return r;
}

}  // namespace

absl::Status PrepareFileRoot(const InspectionServiceOptions& options) {
  if (options.file_root.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(kDefaultFileRoot, ec);
    if (ec) {
      return absl::PermissionDeniedError(
          absl::StrCat("--file-root: cannot create ", kDefaultFileRoot, ": ", ec.message()));
    }
  }
  absl::StatusOr<FileRoot> root = FileRoot::Open(options.EffectiveFileRoot());
  if (!root.ok()) {
    return absl::Status(root.status().code(),
                        absl::StrCat("--file-root: ", root.status().message()));
  }
  return absl::OkStatus();
}

rpc::MethodRoles InspectionServiceRoles() {
  return {{"/inkcell.v1.InspectionService/Inspect", {rpc::Role::kOperator, rpc::Role::kAdmin}}};
}

absl::StatusOr<v1::InspectionReport> RunInspect(const v1::InspectRequest& req,
                                                const InspectionServiceOptions& o) {
  const absl::Time start = absl::Now();
  INKCELL_ASSIGN_OR_RETURN(const FileRoot root, OpenRoot(o));
  INKCELL_ASSIGN_OR_RETURN(const Recipe recipe, ResolveRecipe(req.recipe(), root));
  if (!req.overlay_png_path().empty()) {
    // Refused before the work, not after it.
    absl::StatusOr<std::string> rel = root.Relative("overlay_png_path", req.overlay_png_path());
    if (!rel.ok()) return rel.status();
  }
  // The scan's grooves are read and checked before the images are decoded: a bad request is
  // refused before the work.
  INKCELL_ASSIGN_OR_RETURN(RequestGrooves grooves, ReadRequestGrooves(req, root));
  absl::StatusOr<inspection::Photo> before = ReadImage("before", req.before(), root);
  if (!before.ok()) return before.status();
  absl::StatusOr<inspection::Photo> after = ReadImage("after", req.after(), root);
  if (!after.ok()) return after.status();
  inspection::InspectionOptions options = inspection::InspectionOptions::ForRecipe(recipe);
  options.model_path = o.model_path;
  std::optional<bool> groove_model_used;
  if (grooves.camera) {  // by path
    options.groove_model = *std::move(grooves.model);
    options.camera = *std::move(grooves.camera);
    options.model_path.clear();  // the scan's grooves go with the classical segmentation
  } else if (grooves.T_W_B) {    // the cell's way: placed by the service's calibration
    groove_model_used = o.camera_calibration.has_value();
    if (o.camera_calibration) {
      const inspection::CameraCalibration& cal = *o.camera_calibration;
      if (before->width != cal.width || before->height != cal.height) {
        return absl::FailedPreconditionError(
            absl::StrCat("the images are ", before->width, " x ", before->height,
                         " px, the camera calibration's ", cal.width, " x ", cal.height,
                         ": they are not this station camera's (or its calibration is another's)"));
      }
      absl::StatusOr<inspection::CameraModel> camera = cal.ModelFor(*grooves.T_W_B);
      if (!camera.ok()) {
        return absl::InvalidArgumentError(absl::StrCat("t_w_b: ", camera.status().message()));
      }
      options.groove_model = *std::move(grooves.model);
      options.camera = *camera;
      options.model_path.clear();
    }
  }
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
    INKCELL_ASSIGN_OR_RETURN(const std::string png, EncodePng(overlay));
    INKCELL_RETURN_IF_ERROR(root.WriteFileAtomic("overlay_png_path", req.overlay_png_path(), png));
    rep.set_overlay_png_path(req.overlay_png_path());
  }
  if (groove_model_used) {
    v1::Metric* metric = rep.add_metrics();
    metric->set_name("groove_model_used");
    metric->set_value(*groove_model_used ? 1 : 0);
  }
  if (r->groove_pose) {
    for (const auto& [name, value] :
         {std::pair<const char*, double>{"groove_model_rotation_deg", r->groove_pose->rotation_deg},
          {"groove_model_shift_mm", r->groove_pose->shift_mm},
          {"groove_model_rms_px", r->groove_pose->rms_px},
          {"groove_model_samples", r->groove_pose->samples}}) {
      v1::Metric* metric = rep.add_metrics();
      metric->set_name(name);
      metric->set_value(value);
    }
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
    return rpc::OffloadUnary(ctx, *pool_, {.method = "Inspect", .ball_id = req->ball_id()},
                             [this, req, resp](std::string* note) -> absl::Status {
                               absl::StatusOr<v1::InspectionReport> r = RunInspect(*req, options_);
                               if (!r.ok()) return r.status();
                               *resp = *std::move(r);
                               // The verdict in words on the call's log line.
                               *note = absl::StrFormat(
                                   "%s: coverage %.2f %%, overflow %.2f %% of the ink",
                                   resp->pass() ? "passed" : "not passed", 100 * resp->coverage(),
                                   100 * resp->overflow_of_ink());
                               return absl::OkStatus();
                             });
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
