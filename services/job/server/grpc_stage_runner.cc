#include "services/job/server/grpc_stage_runner.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <optional>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/client_text.h"
#include "common/ids.h"
#include "common/rpc/call_metadata.h"
#include "common/rpc/log.h"
#include "common/rpc/recipe_proto.h"
#include "common/rpc/status.h"
#include "common/status_macros.h"
#include "google/protobuf/util/json_util.h"
#include "grpcpp/channel.h"
#include "grpcpp/client_context.h"
#include "inkcell/v1/inspection.grpc.pb.h"
#include "inkcell/v1/motion.grpc.pb.h"
#include "inkcell/v1/planning.grpc.pb.h"
#include "inkcell/v1/scan.grpc.pb.h"
#include "nlohmann/json.hpp"
#include "services/inspection/core/groove_model.h"
#include "services/job/core/job_recipe.h"
#include "services/job/core/scan_path.h"

namespace inkcell::job {

namespace v1 = ::inkcell::v1;

struct GrpcStageRunner::Stubs {
  std::unique_ptr<v1::ScanService::Stub> scan;
  std::unique_ptr<v1::PlanningService::Stub> planning;
  std::unique_ptr<v1::MotionService::Stub> motion;
  std::unique_ptr<v1::InspectionService::Stub> inspection;
  std::shared_ptr<grpc::Channel> motion_channel;
};

// The calls in flight, so that CancelCalls can end them (shutdown).
struct GrpcStageRunner::Calls {
  std::mutex mu;
  std::set<grpc::ClientContext*> active;
  bool cancelled = false;
};

// Registers a call's context for its lifetime; `status()` is CANCELLED once CancelCalls ran.
class GrpcStageRunner::CallScope {
 public:
  CallScope(GrpcStageRunner& runner, grpc::ClientContext& ctx) : calls_(*runner.calls_), ctx_(ctx) {
    std::lock_guard<std::mutex> lock(calls_.mu);
    if (calls_.cancelled) {
      status_ = absl::CancelledError("the job service is stopping; the stage was not called");
    } else {
      calls_.active.insert(&ctx_);
    }
  }
  ~CallScope() {
    std::lock_guard<std::mutex> lock(calls_.mu);
    calls_.active.erase(&ctx_);
  }
  const absl::Status& status() const { return status_; }

 private:
  Calls& calls_;
  grpc::ClientContext& ctx_;
  absl::Status status_;
};

namespace {

// The call's status, same code, with the stage named in front of the message (one line,
// bounded: the reason of a job quotes it).
absl::Status FromGrpc(const grpc::Status& s, absl::string_view what) {
  const absl::Status st = rpc::FromGrpcStatus(s);
  if (st.ok()) return st;
  return absl::Status(st.code(), absl::StrCat(what, ": ", ClientText(st.message(), 1000)));
}

// Deadline, and the job and ball the call works for (the stage services log them).
void Prepare(grpc::ClientContext& ctx, absl::Duration d, const Job& job) {
  ctx.set_deadline(std::chrono::system_clock::now() + absl::ToChronoMilliseconds(d));
  ctx.AddMetadata(rpc::kJobIdMetadata, job.id);
  ctx.AddMetadata(rpc::kBallIdMetadata, job.ball_id);
}

// Waits until `channel` is connected (READY: only then does a call's request leave), at most
// `wait`, looking at `cancelled` every 100 ms. FAILED_PRECONDITION when it did not connect or the
// job service is stopping: nothing was sent.
absl::Status AwaitConnected(grpc::Channel& channel, absl::Duration wait,
                            const std::atomic<bool>& cancelled) {
  const absl::Time until = absl::Now() + wait;
  for (;;) {
    const grpc_connectivity_state state = channel.GetState(/*try_to_connect=*/true);
    if (state == GRPC_CHANNEL_READY) return absl::OkStatus();
    if (cancelled.load()) {
      return absl::FailedPreconditionError(
          "execution not started: the job service is stopping; nothing was sent");
    }
    const absl::Time now = absl::Now();
    if (now >= until) {
      return absl::FailedPreconditionError(absl::StrCat(
          "execution not started: the motion service was not reachable for ",
          absl::FormatDuration(wait), " (channel ",
          state == GRPC_CHANNEL_TRANSIENT_FAILURE ? "failing to connect" : "not connected",
          "); nothing was sent"));
    }
    (void)channel.WaitForStateChange(
        state, absl::ToChronoTime(std::min(until, now + absl::Milliseconds(100))));
  }
}

std::string ToJson(const google::protobuf::Message& m) {
  std::string out;
  google::protobuf::util::JsonPrintOptions o;
  o.preserve_proto_field_names = true;
  (void)google::protobuf::util::MessageToJsonString(m, &out, o);
  return out;
}

template <typename T>
absl::StatusOr<T> FromJsonArtifact(JobStore& store, const Job& job, const std::string& kind) {
  absl::StatusOr<std::string> text = store.GetArtifact(job.id, kind);
  if (!text.ok()) {
    return absl::FailedPreconditionError(
        absl::StrCat("job ", job.id, " has no '", kind, "' result: ", text.status().message()));
  }
  T m;
  if (!google::protobuf::util::JsonStringToMessage(*text, &m).ok()) {
    return absl::DataLossError(
        absl::StrCat("job ", job.id, ": the stored '", kind, "' result does not parse"));
  }
  return m;
}

v1::Units UnitsOf(const Job& job) {
  if (job.units == "mm") return v1::UNITS_MILLIMETRES;
  if (job.units == "m") return v1::UNITS_METRES;
  return v1::UNITS_AUTO;
}

double MetricValue(const google::protobuf::RepeatedPtrField<v1::Metric>& ms, absl::string_view name,
                   double fallback) {
  for (const v1::Metric& m : ms) {
    if (m.name() == name) return m.value();
  }
  return fallback;
}

}  // namespace

GrpcStageRunner::GrpcStageRunner(JobStore& store, StagePeers peers, StageDeadlines deadlines,
                                 Camera& camera)
    : store_(store),
      stubs_(std::make_unique<Stubs>()),
      calls_(std::make_unique<Calls>()),
      deadlines_(std::move(deadlines)),
      camera_(camera) {
  stubs_->scan = v1::ScanService::NewStub(peers.scan);
  stubs_->planning = v1::PlanningService::NewStub(peers.planning);
  stubs_->motion = v1::MotionService::NewStub(peers.motion);
  stubs_->motion_channel = peers.motion;
  stubs_->inspection = v1::InspectionService::NewStub(peers.inspection);
}

GrpcStageRunner::~GrpcStageRunner() = default;

void GrpcStageRunner::CancelCalls() {
  std::lock_guard<std::mutex> lock(calls_->mu);
  calls_->cancelled = true;
  cancelled_ = true;
  for (grpc::ClientContext* ctx : calls_->active) ctx->TryCancel();
}

void GrpcStageRunner::ResumeCalls() {
  std::lock_guard<std::mutex> lock(calls_->mu);
  calls_->cancelled = false;
  cancelled_ = false;
}

absl::StatusOr<JobRecipe> GrpcStageRunner::RecipeOf(const Job& job) {
  // Pinned when the job was scanned; resolved by name before that.
  absl::StatusOr<std::string> pinned = store_.GetArtifact(job.id, "recipe");
  if (pinned.ok()) {
    absl::StatusOr<inkcell::Recipe> values = RecipeFromJson(*pinned);
    if (!values.ok()) {
      return absl::DataLossError(absl::StrCat(
          "job ", job.id,
          ": its recipe artifact does not parse: ", ClientText(values.status().message())));
    }
    return JobRecipeFromValues(*values);
  }
  if (pinned.status().code() != absl::StatusCode::kNotFound) return pinned.status();
  absl::StatusOr<JobRecipe> r = ResolveJobRecipe(store_, job.recipe);
  if (!r.ok() && r.status().code() == absl::StatusCode::kNotFound) {
    // The recipe was there when the job was made: a job that cannot be done, not a retry.
    return absl::FailedPreconditionError(r.status().message());
  }
  return r;
}

absl::StatusOr<StepResult> GrpcStageRunner::Run(Stage stage, const Job& job,
                                                const std::string& operation_id) {
  // Jobs come from the store, which may hold rows older than the id rules: a ball id is a file
  // name component for the camera and must never be a path.
  if (absl::Status s = ValidateId("ball_id", job.ball_id); !s.ok()) return s;
  if (absl::Status s = ValidateId("recipe", job.recipe); !s.ok()) return s;
  switch (stage) {
    case Stage::kScan:
      return Scan(job);
    case Stage::kPlan:
      return Plan(job);
    case Stage::kExecute:
      return Execute(job, operation_id);
    case Stage::kInspect:
      return Inspect(job);
  }
  return absl::InternalError("unknown stage");
}

absl::StatusOr<StepResult> GrpcStageRunner::Scan(const Job& job) {
  if (job.scan_path.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("job ", job.id, ": scan_path is empty"));
  }
  std::string scan_path = job.scan_path;
  if (!deadlines_.scan_root.empty()) {
    absl::StatusOr<std::string> confined = ConfineScanPath(deadlines_.scan_root, job.scan_path);
    if (!confined.ok()) return confined.status();
    scan_path = *confined;
  }
  absl::StatusOr<JobRecipe> recipe = RecipeOf(job);
  if (!recipe.ok()) return recipe.status();
  v1::ProcessScanRequest req;
  req.set_file_path(scan_path);
  req.set_recipe(recipe->base);
  req.set_units(UnitsOf(job));
  req.set_ball_id(job.ball_id);
  v1::ProcessScanResponse resp;
  grpc::ClientContext ctx;
  Prepare(ctx, deadlines_.scan, job);
  CallScope scope(*this, ctx);
  if (!scope.status().ok()) return scope.status();
  const grpc::Status s = stubs_->scan->ProcessScan(&ctx, req, &resp);
  if (!s.ok()) return FromGrpc(s, "scan service");
  const inkcell::Recipe& v = recipe->values;
  const double radius = resp.sphere().radius_mm();
  if (recipe->stored && !(radius >= v.radius_min_mm && radius <= v.radius_max_mm)) {
    // The scan service fitted within the base's range; the job's recipe may be narrower.
    return absl::FailedPreconditionError(
        absl::StrCat("scan: the fitted radius ", radius, " mm is outside recipe '", v.name, "' (",
                     v.radius_min_mm, "–", v.radius_max_mm, " mm)"));
  }
  StepResult r;
  r.metrics_json = nlohmann::json{{"fit_rms_mm", resp.sphere().rms_mm()},
                                  {"radius_mm", resp.sphere().radius_mm()},
                                  {"groove_points", resp.groove_points()}}
                       .dump();
  r.artifacts.push_back({"scan", ToJson(resp)});
  r.artifacts.push_back({"recipe", RecipeToJson(v)});
  return r;
}

namespace {

// The inspection's groove model (services/inspection/core/groove_model.h) of a plan returned with
// its points: the curves' pen contact points (frame B), the ball's fitted radius and the recipe's
// groove width. nullopt when the plan has no points (a planning service that ignores
// include_points) or they make no model (logged with why): the ball is then inspected from its
// images alone, which its record says (grooves_from "image").
std::optional<std::string> GrooveModelOfPlan(const Job& job, const v1::PlanPathResponse& plan,
                                             double radius_mm, double groove_width_mm) {
  std::vector<std::vector<Eigen::Vector3d>> points;
  std::vector<bool> closed;
  for (const v1::InkCurve& c : plan.curves()) {
    std::vector<Eigen::Vector3d>& line = points.emplace_back();
    line.reserve(c.points_size());
    for (const v1::ToolPoint& p : c.points()) {
      line.emplace_back(p.position_mm().x(), p.position_mm().y(), p.position_mm().z());
    }
    closed.push_back(c.closed());
  }
  if (std::all_of(points.begin(), points.end(), [](const auto& l) { return l.empty(); })) {
    return std::nullopt;  // a planning service that sends no points
  }
  absl::StatusOr<inspection::GrooveModel> m =
      inspection::GrooveModelFromCurves(points, closed, radius_mm, groove_width_mm);
  if (!m.ok()) {
    rpc::LogFields f;
    f.method = "PlanPath";
    f.job_id = job.id;
    f.ball_id = job.ball_id;
    f.detail = m.status().message();
    rpc::Log(rpc::LogLevel::kWarning,
             "the plan's curves make no groove model: the ball is inspected from its images", f);
    return std::nullopt;
  }
  return inspection::GrooveModelJson(*m);
}

}  // namespace

absl::StatusOr<StepResult> GrpcStageRunner::Plan(const Job& job) {
  absl::StatusOr<v1::ProcessScanResponse> scan =
      FromJsonArtifact<v1::ProcessScanResponse>(store_, job, "scan");
  if (!scan.ok()) return scan.status();
  absl::StatusOr<JobRecipe> recipe = RecipeOf(job);
  if (!recipe.ok()) return recipe.status();
  v1::PlanPathRequest preq;
  preq.set_scan_result_id(scan->scan_result_id());
  preq.set_recipe(recipe->base);
  preq.set_include_points(true);  // the scan's grooves for the inspection (below)
  *preq.mutable_recipe_values() = rpc::RecipeToProto(recipe->values, 0);
  v1::PlanPathResponse plan;
  {
    grpc::ClientContext ctx;
    Prepare(ctx, deadlines_.plan, job);
    CallScope scope(*this, ctx);
    if (!scope.status().ok()) return scope.status();
    const grpc::Status s = stubs_->planning->PlanPath(&ctx, preq, &plan);
    if (!s.ok()) return FromGrpc(s, "planning service");
  }
  v1::PlanTrajectoryRequest treq;
  treq.set_plan_id(plan.plan_id());
  treq.set_ink_speed_mm_s(deadlines_.ink_speed_mm_s > 0 ? deadlines_.ink_speed_mm_s
                                                        : recipe->values.ink_speed_mm_s);
  v1::PlanTrajectoryResponse traj;
  {
    grpc::ClientContext ctx;
    Prepare(ctx, deadlines_.plan, job);
    CallScope scope(*this, ctx);
    if (!scope.status().ok()) return scope.status();
    const grpc::Status s = stubs_->motion->PlanTrajectory(&ctx, treq, &traj);
    if (!s.ok()) return FromGrpc(s, "motion service (trajectory)");
  }
  // The planned curves are the scan's groove centrelines: the inspection judges the ink against
  // them, seen through its calibrated camera. The points stay out of the stored plan.
  std::optional<std::string> grooves =
      GrooveModelOfPlan(job, plan, scan->sphere().radius_mm(), recipe->values.groove_width_mm);
  for (v1::InkCurve& c : *plan.mutable_curves()) c.clear_points();
  StepResult r;
  r.metrics_json =
      nlohmann::json{{"curves", plan.curves_size()},
                     {"inked_length_mm", plan.inked_length_mm()},
                     {"plan_coverage", MetricValue(plan.metrics(), "plan_coverage", 0)},
                     {"planned_cycle_time_s", traj.cycle_time_s()},
                     // The trajectory's park moves, and the path's own time without them.
                     {"park_in_s", traj.park_in_s()},
                     {"park_out_s", traj.park_out_s()},
                     {"inking_s", traj.cycle_time_s() - traj.park_in_s() - traj.park_out_s()},
                     {"preview_png_path", plan.preview_png_path()},
                     {"trajectory_id", traj.trajectory_id()}}
          .dump();
  r.artifacts.push_back({"plan", ToJson(plan)});
  r.artifacts.push_back({"trajectory", ToJson(traj)});
  if (grooves) r.artifacts.push_back({"groove_model", *std::move(grooves)});
  return r;
}

absl::StatusOr<StepResult> GrpcStageRunner::Execute(const Job& job,
                                                    const std::string& operation_id) {
  absl::StatusOr<v1::PlanTrajectoryResponse> traj =
      FromJsonArtifact<v1::PlanTrajectoryResponse>(store_, job, "trajectory");
  if (!traj.ok()) return traj.status();
  v1::ExecuteRequest req;
  req.set_trajectory_id(traj->trajectory_id());
  req.set_operation_id(operation_id);
  req.set_move_to_start(true);
  grpc::ClientContext ctx;
  // The trajectory's own duration is bounded by the motion service (sample count); a stored
  // value that is not a duration falls back to the margin alone.
  const double cycle_s = traj->cycle_time_s();
  Prepare(ctx,
          (std::isfinite(cycle_s) && cycle_s > 0 && cycle_s < 86400 ? absl::Seconds(cycle_s)
                                                                    : absl::ZeroDuration()) +
              deadlines_.execute_margin,
          job);
  CallScope scope(*this, ctx);
  if (!scope.status().ok()) {
    // The job is EXECUTING already, but the motion service was never called: nothing moved.
    return absl::FailedPreconditionError(
        "execution not started: the job service is stopping; nothing moved");
  }
  // A motion service being restarted refuses connections for a second or two; a call on a
  // channel that is not connected would fail UNAVAILABLE and leave the job IN_DOUBT.
  if (stubs_->motion_channel != nullptr) {
    INKCELL_RETURN_IF_ERROR(
        AwaitConnected(*stubs_->motion_channel, deadlines_.motion_connect_wait, cancelled_));
  }
  std::unique_ptr<grpc::ClientReader<v1::ExecuteProgress>> reader =
      stubs_->motion->Execute(&ctx, req);
  v1::ExecuteProgress last, p;
  bool got_final = false;
  while (reader->Read(&p)) {
    last = p;
    if (p.result() != v1::EXECUTION_RESULT_RUNNING) got_final = true;
  }
  const grpc::Status s = reader->Finish();
  if (!s.ok()) return FromGrpc(s, "motion service (execute)");
  if (!got_final) {
    return absl::UnavailableError(
        "motion service (execute): the progress stream ended without a result");
  }
  if (last.result() == v1::EXECUTION_RESULT_STOPPED) {
    return absl::AbortedError(absl::StrCat("execution stopped: ", last.stop_reason()));
  }
  if (last.result() != v1::EXECUTION_RESULT_COMPLETED) {
    return absl::FailedPreconditionError(absl::StrCat(
        "execution ended with ", v1::ExecutionResult_Name(last.result()), ", not COMPLETED"));
  }
  StepResult r;
  r.metrics_json = nlohmann::json{{"cycle_time_s", last.duration_s()},
                                  {"bus_cycles", last.cycles()},
                                  {"wkc_errors", last.wkc_errors()},
                                  {"max_following_error_rad", last.max_following_error_rad()},
                                  {"execution_bus_s", last.bus_time_s()},
                                  {"bring_up_s", last.bring_up_s()},
                                  {"bus_virtual_time", last.bus_virtual_time()},
                                  {"feedback_csv_path", last.feedback_csv_path()}}
                       .dump();
  r.artifacts.push_back({"execution", ToJson(last)});
  return r;
}

absl::StatusOr<StepResult> GrpcStageRunner::Inspect(const Job& job) {
  absl::StatusOr<JobRecipe> recipe = RecipeOf(job);
  if (!recipe.ok()) return recipe.status();
  absl::StatusOr<std::string> execution = store_.GetArtifact(job.id, "execution");
  absl::StatusOr<ImagePair> images =
      camera_.Capture(job, execution.ok() ? *execution : std::string("{}"), cancelled_);
  if (!images.ok()) return images.status();
  v1::InspectRequest req;
  req.mutable_before()->set_path(images->before_path);
  req.mutable_after()->set_path(images->after_path);
  req.set_recipe(recipe->base);
  req.set_ball_id(job.ball_id);
  req.set_overlay_png_path(images->overlay_path);
  // The scan's grooves and where the ball is when photographed, when the plan left them (a job
  // planned by an older build did not: judged from the images alone).
  if (absl::StatusOr<std::string> grooves = store_.GetArtifact(job.id, "groove_model");
      grooves.ok()) {
    absl::StatusOr<v1::PlanTrajectoryResponse> traj =
        FromJsonArtifact<v1::PlanTrajectoryResponse>(store_, job, "trajectory");
    if (traj.ok() && traj->has_t_w_b_photos()) {
      req.set_groove_model_json(*std::move(grooves));
      *req.mutable_t_w_b() = traj->t_w_b_photos();
    }
  }
  v1::InspectionReport rep;
  grpc::ClientContext ctx;
  Prepare(ctx, deadlines_.inspect, job);
  CallScope scope(*this, ctx);
  if (!scope.status().ok()) return scope.status();
  const grpc::Status s = stubs_->inspection->Inspect(&ctx, req, &rep);
  if (!s.ok()) return FromGrpc(s, "inspection service");
  StepResult r;
  // A stored recipe's thresholds are the job's own (the service judged against the base's).
  r.pass = recipe->stored ? PassesInspection(recipe->values, rep.coverage(), rep.overflow_of_ink())
                          : rep.pass();
  r.metrics_json = nlohmann::json{
      {"coverage", rep.coverage()},
      {"overflow_of_ink", rep.overflow_of_ink()},
      {"overflow_of_groove", rep.overflow_of_groove()},
      {"overlay_png_path", rep.overlay_png_path()},
      {"inspect_ms", MetricValue(rep.metrics(), "total_ms", 0)},
      // Where the groove came from: the scan through the calibrated
      // camera, or the before image alone.
      {"grooves_from", MetricValue(rep.metrics(), "groove_model_used", 0) > 0 ? "scan" : "image"},
      // How far the image moved the ball from where the cell
      // said it was (0 when the image alone was used).
      {"groove_fit_deg", MetricValue(rep.metrics(), "groove_model_rotation_deg", 0)},
      {"groove_fit_mm",
       MetricValue(rep.metrics(), "groove_model_shift_mm",
                   0)}}.dump();
  r.artifacts.push_back({"inspection", ToJson(rep)});
  return r;
}

}  // namespace inkcell::job
