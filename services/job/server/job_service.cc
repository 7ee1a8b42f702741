#include "services/job/server/job_service.h"

#include <condition_variable>
#include <mutex>
#include <thread>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/client_text.h"
#include "common/ids.h"
#include "common/recipe.h"
#include "common/rpc/log.h"
#include "common/rpc/offload_unary.h"
#include "common/rpc/recipe_proto.h"
#include "common/rpc/status.h"
#include "nlohmann/json.hpp"
#include "services/job/core/job_recipe.h"
#include "services/job/core/scan_path.h"

namespace inkcell::job {

namespace {

constexpr struct {
  JobState core;
  v1::JobState api;
} kStates[] = {
    {JobState::kRegistered, v1::JOB_STATE_REGISTERED},
    {JobState::kScanned, v1::JOB_STATE_SCANNED},
    {JobState::kPlanned, v1::JOB_STATE_PLANNED},
    {JobState::kExecuting, v1::JOB_STATE_EXECUTING},
    {JobState::kExecuted, v1::JOB_STATE_EXECUTED},
    {JobState::kInspected, v1::JOB_STATE_INSPECTED},
    {JobState::kPassed, v1::JOB_STATE_PASSED},
    {JobState::kRejected, v1::JOB_STATE_REJECTED},
    {JobState::kFailed, v1::JOB_STATE_FAILED},
    {JobState::kCancelled, v1::JOB_STATE_CANCELLED},
    {JobState::kInDoubt, v1::JOB_STATE_IN_DOUBT},
};

absl::StatusOr<std::string> UnitsName(v1::Units u) {
  switch (u) {
    case v1::UNITS_MILLIMETRES:
      return std::string("mm");
    case v1::UNITS_METRES:
      return std::string("m");
    case v1::UNITS_AUTO:
      return std::string("auto");
    default:
      return absl::InvalidArgumentError(
          "units: UNITS_UNSPECIFIED; say UNITS_MILLIMETRES, UNITS_METRES or UNITS_AUTO");
  }
}

absl::StatusOr<v1::Recipe> StoredRecipeToProto(const Recipe& stored) {
  absl::StatusOr<inkcell::Recipe> r = RecipeFromJson(stored.json);
  if (!r.ok()) {
    return absl::DataLossError(
        absl::StrCat("recipe '", ClientText(stored.name),
                     "' in the store does not parse: ", ClientText(r.status().message())));
  }
  return rpc::RecipeToProto(*r, stored.version);
}

}  // namespace

v1::JobState ToProto(JobState state) {
  for (const auto& s : kStates) {
    if (s.core == state) return s.api;
  }
  return v1::JOB_STATE_UNSPECIFIED;
}

std::optional<JobState> FromProto(v1::JobState state) {
  for (const auto& s : kStates) {
    if (s.api == state) return s.core;
  }
  return std::nullopt;
}

v1::Job ToProto(const Job& job) {
  v1::Job p;
  p.set_job_id(job.id);
  p.set_request_id(job.request_id);
  p.set_ball_id(job.ball_id);
  p.set_recipe(job.recipe);
  p.set_state(ToProto(job.state));
  p.set_version(job.version);
  p.set_reason(job.reason);
  p.set_created_unix_ms(job.created_ms);
  p.set_updated_unix_ms(job.updated_ms);
  p.set_scan_path(job.scan_path);
  p.set_cell(job.cell);
  p.set_units(job.units == "mm"  ? v1::UNITS_MILLIMETRES
              : job.units == "m" ? v1::UNITS_METRES
                                 : v1::UNITS_AUTO);
  const nlohmann::json m = nlohmann::json::parse(job.metrics_json, nullptr, false);
  if (m.is_object()) {
    auto num = [&](const char* k) {
      return m.contains(k) && m[k].is_number() ? m[k].get<double>() : 0.0;
    };
    auto str = [&](const char* k) {
      return m.contains(k) && m[k].is_string() ? m[k].get<std::string>() : std::string();
    };
    v1::JobMetrics* jm = p.mutable_metrics();
    jm->set_fit_rms_mm(num("fit_rms_mm"));
    jm->set_curves(static_cast<std::uint32_t>(num("curves")));
    jm->set_cycle_time_s(num("cycle_time_s"));
    jm->set_coverage(num("coverage"));
    jm->set_overflow_of_ink(num("overflow_of_ink"));
    jm->set_overflow_of_groove(num("overflow_of_groove"));
    jm->set_plan_coverage(num("plan_coverage"));
    jm->set_planned_cycle_time_s(num("planned_cycle_time_s"));
    jm->set_execution_s(num("execution_s"));
    jm->set_robot_idle_s(num("robot_idle_s"));
    jm->set_execution_bus_s(num("execution_bus_s"));
    jm->set_bring_up_s(num("bring_up_s"));
    jm->set_inking_s(num("inking_s"));
    jm->set_park_in_s(num("park_in_s"));
    jm->set_park_out_s(num("park_out_s"));
    jm->set_robot_time_s(num("robot_time_s"));
    jm->set_overhead_s(num("overhead_s"));
    jm->set_grooves_from(str("grooves_from"));
    jm->set_groove_fit_deg(num("groove_fit_deg"));
    jm->set_groove_fit_mm(num("groove_fit_mm"));
    p.set_preview_png_path(str("preview_png_path"));
    p.set_overlay_png_path(str("overlay_png_path"));
    p.set_feedback_csv_path(str("feedback_csv_path"));
    p.set_trajectory_id(str("trajectory_id"));
    if (m.contains("released_artifacts") && m["released_artifacts"].is_array()) {
      for (const nlohmann::json& a : m["released_artifacts"]) {
        if (!a.is_object()) continue;
        v1::ReleasedArtifact* r = p.add_released_artifacts();
        r->set_kind(a.value("kind", std::string()));
        r->set_name(a.value("name", std::string()));
        r->set_present(a.value("present", false));
      }
    }
  }
  return p;
}

v1::JobEvent ToProto(const JobEvent& e) {
  v1::JobEvent p;
  p.set_seq(e.seq);
  p.set_job_id(e.job_id);
  if (e.from) p.set_from(ToProto(*e.from));
  p.set_to(ToProto(e.to));
  p.set_reason(e.reason);
  p.set_at_unix_ms(e.at_ms);
  p.set_version(e.version);
  return p;
}

v1::AuditRecord ToProto(const AuditRecord& a) {
  v1::AuditRecord p;
  p.set_seq(a.seq);
  p.set_at_unix_ms(a.at_ms);
  p.set_identity(a.identity);
  p.set_role(a.role);
  p.set_peer(a.peer);
  p.set_method(a.method);
  p.set_target(a.target);
  p.set_code(a.code);
  p.set_message(a.message);
  p.set_cell(a.cell);
  return p;
}

std::string AuditedCall::Who() const {
  const AuditRecord& r = record;
  if (r.identity.empty()) return absl::StrCat("from ", r.peer);
  return absl::StrCat("by ", r.identity, " (", r.role, ") from ", r.peer);
}

JobServiceImpl::JobServiceImpl(NotifyingJobStore& store, JobRunner& runner, rpc::WorkerPool& pool,
                               JobServiceOptions options)
    : store_(store), runner_(runner), pool_(pool), options_(options) {}

JobServiceImpl::~JobServiceImpl() { Shutdown(); }

void JobServiceImpl::Shutdown() {
  shutting_down_ = true;
  store_.WakeAll();
}

absl::StatusOr<v1::CreateJobResponse> JobServiceImpl::DoCreateJob(const v1::CreateJobRequest& req,
                                                                  AuditedCall& call) {
  call.record.message = absl::StrCat("create a job for ball ", ClientText(req.ball_id()),
                                     " (request ", ClientText(req.request_id()), ")");
  NewJob nj;
  nj.request_id = req.request_id();
  nj.ball_id = req.ball_id();
  nj.recipe = req.recipe().empty() ? "size5" : req.recipe();
  if (absl::Status s = ValidateRequestId("request_id", nj.request_id); !s.ok()) return s;
  if (absl::Status s = ValidateId("ball_id", nj.ball_id); !s.ok()) return s;
  if (absl::Status s = ValidateId("recipe", nj.recipe); !s.ok()) return s;
  absl::StatusOr<std::string> units = UnitsName(req.units());
  if (!units.ok()) return units.status();
  nj.units = *units;
  // Never an arbitrary host path: beneath the scan root, stored as ROOT/REL (scan_path.h).
  absl::StatusOr<std::string> scan_path = ConfineScanPath(options_.scan_root, req.scan_path());
  if (!scan_path.ok()) return scan_path.status();
  nj.scan_path = *std::move(scan_path);
  nj.audit = call.record;
  nj.audit->message = absl::StrCat("created for ball ", nj.ball_id, ", recipe ", nj.recipe,
                                   " (request ", nj.request_id, ")");
  // A recipe the cell can run: built in, or stored with a built-in base (job_recipe.h).
  absl::StatusOr<JobRecipe> recipe = ResolveJobRecipe(store_, nj.recipe);
  if (!recipe.ok()) {
    if (recipe.status().code() == absl::StatusCode::kNotFound) {
      return absl::InvalidArgumentError(recipe.status().message());
    }
    return recipe.status();
  }
  absl::StatusOr<CreateResult> r = store_.CreateJob(nj);
  if (!r.ok()) return r.status();
  call.written = r->created;
  if (!r->created) {
    call.record.target = r->job.id;
    call.record.message =
        absl::StrCat("replay of request ", nj.request_id, ": the job exists, nothing changed");
  }
  if (r->created) {
    rpc::LogFields f;
    f.method = "CreateJob";
    f.job_id = r->job.id;
    f.ball_id = r->job.ball_id;
    rpc::Log(rpc::LogLevel::kInfo, "job created", f);
  }
  // Also on a replay: a job whose first submit was lost in a crash is queued again (the runner
  // ignores a job it already has, and the orchestrator leaves finished jobs alone).
  if (!IsTerminal(r->job.state) && r->job.state != JobState::kInDoubt) runner_.Submit(r->job.id);
  v1::CreateJobResponse resp;
  *resp.mutable_job() = ToProto(r->job);
  resp.set_created(r->created);
  return resp;
}

absl::StatusOr<v1::Job> JobServiceImpl::DoCancelJob(const v1::CancelJobRequest& req,
                                                    AuditedCall& call) {
  const std::string who = call.Who();
  call.record.message = absl::StrCat("cancel (request ", ClientText(req.request_id()), ")");
  if (absl::Status s = ValidateId("job_id", req.job_id()); !s.ok()) return s;
  if (!req.request_id().empty()) {
    if (absl::Status s = ValidateRequestId("request_id", req.request_id()); !s.ok()) return s;
  }
  for (int attempt = 0; attempt < 5; ++attempt) {
    absl::StatusOr<Job> j = store_.GetJob(req.job_id());
    if (!j.ok()) return j.status();
    if (j->state == JobState::kCancelled) {  // a replay, or cancelled already
      call.record.message = "the job is CANCELLED already: nothing changed";
      return ToProto(*j);
    }
    if (j->state == JobState::kExecuting) {
      return absl::FailedPreconditionError(
          absl::StrCat("job ", j->id,
                       " is EXECUTING: stop the motion (MotionService.Stop) instead; the job "
                       "then ends FAILED"));
    }
    if (IsTerminal(j->state) || j->state == JobState::kInDoubt) {
      return absl::FailedPreconditionError(
          absl::StrCat("job ", j->id, " is ", JobStateName(j->state), " and cannot be cancelled"));
    }
    TransitionRequest t;
    t.job_id = j->id;
    t.expected_version = j->version;
    t.from = j->state;
    t.to = JobState::kCancelled;
    t.reason = absl::StrCat("cancelled (request ", req.request_id(), ")", who.empty() ? "" : " ",
                            who, req.reason().empty() ? "" : ": ", ClientText(req.reason()));
    t.audit = call.record;
    t.audit->message =
        absl::StrCat(JobStateName(t.from), " → CANCELLED (request ", req.request_id(), ")",
                     req.reason().empty() ? "" : ": ", ClientText(req.reason()));
    absl::StatusOr<Job> moved = store_.Transition(t);
    if (moved.ok()) {
      call.written = true;
      return ToProto(*moved);
    }
    if (moved.status().code() != absl::StatusCode::kAborted) return moved.status();
    // The orchestrator moved the job meanwhile: read it again.
  }
  return absl::AbortedError(absl::StrCat("job ", req.job_id(), " keeps changing; try again"));
}

absl::StatusOr<v1::Job> JobServiceImpl::DoResolveInDoubt(const v1::ResolveInDoubtRequest& req,
                                                         AuditedCall& call) {
  const std::string who = call.Who();
  call.record.message = absl::StrCat("resolve as ", req.inked() ? "inked" : "not inked",
                                     " (request ", ClientText(req.request_id()), ")");
  if (absl::Status s = ValidateId("job_id", req.job_id()); !s.ok()) return s;
  if (req.request_id().empty()) return absl::InvalidArgumentError("request_id: empty");
  if (absl::Status s = ValidateRequestId("request_id", req.request_id()); !s.ok()) return s;
  absl::StatusOr<Job> j = store_.GetJob(req.job_id());
  if (!j.ok()) return j.status();
  const std::string tag = absl::StrCat("(request ", req.request_id(), ")");
  if (j->state != JobState::kInDoubt) {
    // A replay of the request that resolved it returns the job as it is now.
    absl::StatusOr<std::vector<JobEvent>> events = store_.Events(j->id, 0, 100000);
    if (events.ok()) {
      for (const JobEvent& e : *events) {
        if (e.from == JobState::kInDoubt && absl::StrContains(e.reason, tag)) {
          call.record.message =
              absl::StrCat("replay of request ", req.request_id(), ": resolved already");
          return ToProto(*j);
        }
      }
    }
    return absl::FailedPreconditionError(
        absl::StrCat("job ", j->id, " is ", JobStateName(j->state), ", not IN_DOUBT"));
  }
  TransitionRequest t;
  t.job_id = j->id;
  t.expected_version = j->version;
  t.from = JobState::kInDoubt;
  t.to = req.inked() ? JobState::kExecuted : JobState::kFailed;
  t.reason = absl::StrCat(
      "operator: ", req.inked() ? "the ball was inked" : "the ball was not inked", " ", tag,
      who.empty() ? "" : " ", who, req.note().empty() ? "" : ": ", ClientText(req.note()));
  t.audit = call.record;
  t.audit->message = absl::StrCat("IN_DOUBT → ", JobStateName(t.to), ": the ball was ",
                                  req.inked() ? "inked" : "not inked", " ", tag,
                                  req.note().empty() ? "" : ": ", ClientText(req.note()));
  absl::StatusOr<Job> moved = store_.Transition(t);
  if (!moved.ok()) return moved.status();
  call.written = true;
  rpc::LogFields f;
  f.method = "ResolveInDoubt";
  f.job_id = moved->id;
  f.ball_id = moved->ball_id;
  f.detail = t.reason;
  rpc::Log(rpc::LogLevel::kInfo, "in-doubt job resolved", f);
  if (req.inked()) runner_.Submit(moved->id);  // on to inspection
  return ToProto(*moved);
}

absl::StatusOr<v1::Recipe> JobServiceImpl::DoCreateRecipe(const v1::CreateRecipeRequest& req,
                                                          AuditedCall& call) {
  call.record.message = absl::StrCat("store recipe (request ", ClientText(req.request_id()), ")");
  // Presence, not zero: an unset min_plan_coverage keeps the default (0.99).
  const inkcell::Recipe r = rpc::RecipeFromProto(req.recipe());
  if (!req.request_id().empty()) {
    if (absl::Status s = ValidateRequestId("request_id", req.request_id()); !s.ok()) return s;
  }
  if (absl::Status s = ValidateId("recipe.name", r.name); !s.ok()) return s;
  if (BuiltinRecipe(r.name).ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("recipe.name: '", r.name, "' is a built-in recipe; choose another name"));
  }
  absl::Status valid = r.Validate();
  if (!valid.ok()) return valid;  // INVALID_ARGUMENT "recipe field '<field>' must be ..."
  AuditRecord audit = call.record;
  audit.target = r.name;
  // The values themselves: what a job naming the recipe from now on is made with.
  audit.message = absl::StrCat(
      "recipe ", r.name, " stored (request ", req.request_id(), "): radius ", r.radius_min_mm, "–",
      r.radius_max_mm, " mm, groove ", r.groove_width_mm, " × ", r.groove_depth_mm, " mm, pen ",
      r.pen_diameter_mm, " mm, ink speed ", r.ink_speed_mm_s, " mm/s, coverage ≥ ", r.min_coverage,
      ", overflow ≤ ", r.max_overflow, ", plan coverage ≥ ", r.min_plan_coverage);
  absl::StatusOr<Recipe> stored = store_.PutRecipe(r.name, RecipeToJson(r), &audit);
  if (!stored.ok()) return stored.status();
  call.written = true;
  return rpc::RecipeToProto(r, stored->version);
}

AuditedCall JobServiceImpl::StartAudit(const grpc::ServerContextBase& ctx, const char* method,
                                       const std::string& target) const {
  AuditedCall call;
  if (options_.caller) {
    const CallerIdentity id = options_.caller(ctx);
    call.record.identity = id.name;
    call.record.role = id.role;
  }
  call.record.peer = ClientText(ctx.peer());
  call.record.method = method;
  call.record.target = ClientText(target, kMaxAuditFieldBytes);
  return call;
}

void JobServiceImpl::FinishAudit(AuditedCall& call, const absl::Status& status) {
  if (call.written) return;
  AuditRecord a = call.record;
  a.code = status.ok() ? "OK" : absl::StatusCodeToString(status.code());
  if (!status.ok()) {
    a.message = absl::StrCat(a.message, a.message.empty() ? "" : ": ", status.message());
  } else if (a.message.empty()) {
    a.message = "nothing changed";
  }
  if (absl::Status s = store_.AppendAudit(a); !s.ok()) {
    rpc::LogFields f;
    f.method = a.method;
    f.job_id = a.target;
    f.code = absl::StatusCodeToString(s.code());
    f.detail = s.message();
    rpc::Log(rpc::LogLevel::kError, "audit record not written", f);
  }
}

grpc::ServerUnaryReactor* JobServiceImpl::Audited(grpc::CallbackServerContext* ctx,
                                                  const char* method, const std::string& target,
                                                  std::function<absl::Status(AuditedCall&)> work) {
  return rpc::OffloadUnary(
      ctx, pool_, {.method = method},
      [this, call = StartAudit(*ctx, method, target), work = std::move(work)]() mutable {
        const absl::Status s = work(call);
        FinishAudit(call, s);
        return s;
      });
}

grpc::ServerUnaryReactor* JobServiceImpl::CreateJob(grpc::CallbackServerContext* ctx,
                                                    const v1::CreateJobRequest* req,
                                                    v1::CreateJobResponse* resp) {
  return Audited(ctx, "CreateJob", "", [this, req, resp](AuditedCall& call) -> absl::Status {
    absl::StatusOr<v1::CreateJobResponse> r = DoCreateJob(*req, call);
    if (!r.ok()) return r.status();
    *resp = *std::move(r);
    return absl::OkStatus();
  });
}

grpc::ServerUnaryReactor* JobServiceImpl::GetJob(grpc::CallbackServerContext* ctx,
                                                 const v1::GetJobRequest* req, v1::Job* resp) {
  return rpc::OffloadUnary(ctx, pool_, {.method = "GetJob", .polled = true},
                           [this, req, resp]() -> absl::Status {
                             if (absl::Status s = ValidateId("job_id", req->job_id()); !s.ok())
                               return s;
                             absl::StatusOr<Job> j = store_.GetJob(req->job_id());
                             if (!j.ok()) return j.status();
                             *resp = ToProto(*j);
                             return absl::OkStatus();
                           });
}

grpc::ServerUnaryReactor* JobServiceImpl::ListJobs(grpc::CallbackServerContext* ctx,
                                                   const v1::ListJobsRequest* req,
                                                   v1::ListJobsResponse* resp) {
  return List(ctx, req, resp, /*all_cells=*/false);
}

grpc::ServerUnaryReactor* JobServiceImpl::ListPlantJobs(grpc::CallbackServerContext* ctx,
                                                        const v1::ListJobsRequest* req,
                                                        v1::ListJobsResponse* resp) {
  return List(ctx, req, resp, /*all_cells=*/true);
}

grpc::ServerUnaryReactor* JobServiceImpl::List(grpc::CallbackServerContext* ctx,
                                               const v1::ListJobsRequest* req,
                                               v1::ListJobsResponse* resp, bool all_cells) {
  return rpc::OffloadUnary(
      ctx, pool_, {.method = all_cells ? "ListPlantJobs" : "ListJobs", .polled = true},
      [this, req, resp, all_cells]() -> absl::Status {
        JobFilter f;
        f.all_cells = all_cells;
        if (req->state() != v1::JOB_STATE_UNSPECIFIED) {
          f.state = FromProto(req->state());
          if (!f.state) {
            return absl::InvalidArgumentError(absl::StrCat("state: ", req->state(), " is unknown"));
          }
        }
        if (!req->ball_id().empty()) {
          if (absl::Status s = ValidateId("ball_id", req->ball_id()); !s.ok()) return s;
        }
        f.ball_id = req->ball_id();
        f.page_size = req->page_size() == 0 ? 100 : req->page_size();
        f.page_token = req->page_token();
        absl::StatusOr<JobPage> page = store_.ListJobs(f);
        if (!page.ok()) return page.status();
        for (const Job& j : page->jobs) *resp->add_jobs() = ToProto(j);
        resp->set_next_page_token(page->next_page_token);
        return absl::OkStatus();
      });
}

absl::StatusOr<v1::Job> JobServiceImpl::DoReleaseArtifacts(const v1::ReleaseArtifactsRequest& req,
                                                           AuditedCall& call) {
  const std::string who = call.Who();
  call.record.message =
      absl::StrCat("release held artifacts (request ", ClientText(req.request_id()), ")");
  if (absl::Status s = ValidateId("job_id", req.job_id()); !s.ok()) return s;
  if (req.request_id().empty()) return absl::InvalidArgumentError("request_id: empty");
  if (absl::Status s = ValidateRequestId("request_id", req.request_id()); !s.ok()) return s;
  if (options_.hold_dirs.empty()) {
    return absl::FailedPreconditionError(
        "this job service holds no artifacts (inkcell-jobd --hold-dirs is empty)");
  }
  const std::string tag = absl::StrCat("(request ", req.request_id(), ")");
  for (int attempt = 0; attempt < 5; ++attempt) {
    absl::StatusOr<Job> j = store_.GetJob(req.job_id());
    if (!j.ok()) return j.status();
    if (!IsTerminal(j->state)) {
      return absl::FailedPreconditionError(absl::StrCat(
          "job ", j->id, " is ", JobStateName(j->state),
          j->state == JobState::kInDoubt ? ": resolve it first (ResolveInDoubt)"
                                         : ": its artifacts are in use until it ends"));
    }
    absl::StatusOr<std::vector<JobEvent>> events = store_.Events(j->id, 0, 100000);
    if (!events.ok()) return events.status();
    for (const JobEvent& e : *events) {
      if (e.from == e.to && absl::StrContains(e.reason, tag)) {  // a replay
        call.record.message =
            absl::StrCat("replay of request ", req.request_id(), ": released already");
        return ToProto(*j);
      }
    }
    absl::StatusOr<std::vector<ReleasedArtifact>> released =
        ReleaseJobArtifacts(options_.hold_dirs, store_, *j);
    if (!released.ok()) return released.status();
    TransitionRequest t;
    t.job_id = j->id;
    t.expected_version = j->version;
    t.from = t.to = j->state;
    t.note = true;
    t.reason = absl::StrCat("artifacts released ", tag, who.empty() ? "" : " ", who,
                            req.note().empty() ? "" : ": ", ClientText(req.note()), " [",
                            ReleasedArtifactsText(*released), "]");
    t.metrics_json =
        absl::StrCat(R"({"released_artifacts":)", ReleasedArtifactsJson(*released), "}");
    t.audit = call.record;
    t.audit->message =
        absl::StrCat("artifacts released ", tag, req.note().empty() ? "" : ": ",
                     ClientText(req.note()), " [", ReleasedArtifactsText(*released), "]");
    absl::StatusOr<Job> noted = store_.Transition(t);
    if (noted.ok()) {
      call.written = true;
      rpc::LogFields f;
      f.method = "ReleaseArtifacts";
      f.job_id = noted->id;
      f.ball_id = noted->ball_id;
      f.detail = t.reason;
      rpc::Log(rpc::LogLevel::kInfo, "held artifacts released", f);
      return ToProto(*noted);
    }
    if (noted.status().code() != absl::StatusCode::kAborted) return noted.status();
  }
  return absl::AbortedError(absl::StrCat("job ", req.job_id(), " keeps changing; try again"));
}

grpc::ServerUnaryReactor* JobServiceImpl::ReleaseArtifacts(grpc::CallbackServerContext* ctx,
                                                           const v1::ReleaseArtifactsRequest* req,
                                                           v1::Job* resp) {
  return Audited(ctx, "ReleaseArtifacts", req->job_id(),
                 [this, req, resp](AuditedCall& call) -> absl::Status {
                   absl::StatusOr<v1::Job> j = DoReleaseArtifacts(*req, call);
                   if (!j.ok()) return j.status();
                   *resp = *std::move(j);
                   return absl::OkStatus();
                 });
}

absl::StatusOr<v1::ListJobEventsResponse> JobServiceImpl::DoListJobEvents(
    const v1::ListJobEventsRequest& req) {
  if (absl::Status s = ValidateId("job_id", req.job_id()); !s.ok()) return s;
  if (req.page_size() < 0 || req.page_size() > 1000) {
    return absl::InvalidArgumentError(
        absl::StrCat("page_size: ", req.page_size(), " is outside 1–1000 (0 = 1000)"));
  }
  if (req.after_seq() < 0) {
    return absl::InvalidArgumentError(absl::StrCat("after_seq: ", req.after_seq(), " < 0"));
  }
  const std::int64_t limit = req.page_size() == 0 ? 1000 : req.page_size();
  if (absl::StatusOr<Job> j = store_.GetJob(req.job_id()); !j.ok()) return j.status();
  absl::StatusOr<std::vector<JobEvent>> events =
      store_.Events(req.job_id(), req.after_seq(), limit);
  if (!events.ok()) return events.status();
  v1::ListJobEventsResponse resp;
  for (const JobEvent& e : *events) *resp.add_events() = ToProto(e);
  if (static_cast<std::int64_t>(events->size()) == limit) {
    resp.set_next_after_seq(events->back().seq);
  }
  return resp;
}

grpc::ServerUnaryReactor* JobServiceImpl::ListJobEvents(grpc::CallbackServerContext* ctx,
                                                        const v1::ListJobEventsRequest* req,
                                                        v1::ListJobEventsResponse* resp) {
  return rpc::OffloadUnary(ctx, pool_, {.method = "ListJobEvents", .polled = true},
                           [this, req, resp]() -> absl::Status {
                             absl::StatusOr<v1::ListJobEventsResponse> r = DoListJobEvents(*req);
                             if (!r.ok()) return r.status();
                             *resp = *std::move(r);
                             return absl::OkStatus();
                           });
}

grpc::ServerUnaryReactor* JobServiceImpl::CancelJob(grpc::CallbackServerContext* ctx,
                                                    const v1::CancelJobRequest* req,
                                                    v1::Job* resp) {
  return Audited(ctx, "CancelJob", req->job_id(),
                 [this, req, resp](AuditedCall& call) -> absl::Status {
                   absl::StatusOr<v1::Job> j = DoCancelJob(*req, call);
                   if (!j.ok()) return j.status();
                   *resp = *std::move(j);
                   return absl::OkStatus();
                 });
}

grpc::ServerUnaryReactor* JobServiceImpl::ResolveInDoubt(grpc::CallbackServerContext* ctx,
                                                         const v1::ResolveInDoubtRequest* req,
                                                         v1::Job* resp) {
  return Audited(ctx, "ResolveInDoubt", req->job_id(),
                 [this, req, resp](AuditedCall& call) -> absl::Status {
                   absl::StatusOr<v1::Job> j = DoResolveInDoubt(*req, call);
                   if (!j.ok()) return j.status();
                   *resp = *std::move(j);
                   return absl::OkStatus();
                 });
}

grpc::ServerUnaryReactor* JobServiceImpl::CreateRecipe(grpc::CallbackServerContext* ctx,
                                                       const v1::CreateRecipeRequest* req,
                                                       v1::Recipe* resp) {
  return Audited(ctx, "CreateRecipe", req->recipe().name(),
                 [this, req, resp](AuditedCall& call) -> absl::Status {
                   absl::StatusOr<v1::Recipe> r = DoCreateRecipe(*req, call);
                   if (!r.ok()) return r.status();
                   *resp = *std::move(r);
                   return absl::OkStatus();
                 });
}

grpc::ServerUnaryReactor* JobServiceImpl::GetRecipe(grpc::CallbackServerContext* ctx,
                                                    const v1::GetRecipeRequest* req,
                                                    v1::Recipe* resp) {
  return rpc::OffloadUnary(ctx, pool_, {.method = "GetRecipe", .polled = true},
                           [this, req, resp]() -> absl::Status {
                             if (absl::Status s = ValidateId("name", req->name()); !s.ok())
                               return s;
                             absl::StatusOr<inkcell::Recipe> builtin = BuiltinRecipe(req->name());
                             if (builtin.ok()) {
                               *resp = rpc::RecipeToProto(*builtin, 0);
                               return absl::OkStatus();
                             }
                             absl::StatusOr<Recipe> stored = store_.GetRecipe(req->name());
                             if (!stored.ok()) return stored.status();
                             absl::StatusOr<v1::Recipe> p = StoredRecipeToProto(*stored);
                             if (!p.ok()) return p.status();
                             *resp = *std::move(p);
                             return absl::OkStatus();
                           });
}

grpc::ServerUnaryReactor* JobServiceImpl::ListRecipes(grpc::CallbackServerContext* ctx,
                                                      const v1::ListRecipesRequest*,
                                                      v1::ListRecipesResponse* resp) {
  return rpc::OffloadUnary(ctx, pool_, {.method = "ListRecipes", .polled = true},
                           [this, resp]() -> absl::Status {
                             for (const char* name : {"size5", "size6", "size7"}) {
                               *resp->add_recipes() = rpc::RecipeToProto(*BuiltinRecipe(name), 0);
                             }
                             absl::StatusOr<std::vector<Recipe>> stored = store_.ListRecipes();
                             if (!stored.ok()) return stored.status();
                             for (const Recipe& r : *stored) {
                               absl::StatusOr<v1::Recipe> p = StoredRecipeToProto(r);
                               if (!p.ok()) return p.status();
                               *resp->add_recipes() = *std::move(p);
                             }
                             return absl::OkStatus();
                           });
}

absl::StatusOr<v1::ListAuditResponse> JobServiceImpl::DoListAudit(const v1::ListAuditRequest& req) {
  AuditFilter f;
  if (!req.target().empty()) {
    if (absl::Status s = ValidateId("target", req.target()); !s.ok()) return s;
  }
  if (req.page_size() < 0 || req.page_size() > 1000) {
    return absl::InvalidArgumentError(
        absl::StrCat("page_size: ", req.page_size(), " is outside 1–1000 (0 = 100)"));
  }
  if (req.cursor() < 0) {
    return absl::InvalidArgumentError(absl::StrCat("cursor: ", req.cursor(), " < 0"));
  }
  f.target = req.target();
  f.newest_first = !req.oldest_first();
  f.cursor = req.cursor();
  f.page_size = req.page_size() == 0 ? 100 : req.page_size();
  f.since_ms = req.since_unix_ms();
  f.until_ms = req.until_unix_ms();
  absl::StatusOr<AuditPage> page = store_.ListAudit(f);  // checks the window
  if (!page.ok()) return page.status();
  v1::ListAuditResponse resp;
  for (const AuditRecord& a : page->records) *resp.add_records() = ToProto(a);
  resp.set_next_cursor(page->next_cursor);
  return resp;
}

grpc::ServerUnaryReactor* JobServiceImpl::ListAudit(grpc::CallbackServerContext* ctx,
                                                    const v1::ListAuditRequest* req,
                                                    v1::ListAuditResponse* resp) {
  return rpc::OffloadUnary(ctx, pool_, {.method = "ListAudit", .polled = true},
                           [this, req, resp]() -> absl::Status {
                             absl::StatusOr<v1::ListAuditResponse> r = DoListAudit(*req);
                             if (!r.ok()) return r.status();
                             *resp = *std::move(r);
                             return absl::OkStatus();
                           });
}

// One thread per stream: it waits on the store's change notifications (never on a reactor
// thread) and writes one event at a time, waiting for each OnWriteDone.
class JobServiceImpl::WatchReactor final : public grpc::ServerWriteReactor<v1::JobEvent> {
 public:
  WatchReactor(JobServiceImpl& service, std::string job_id, std::int64_t after_seq)
      : service_(service), job_id_(std::move(job_id)), after_seq_(after_seq) {
    thread_ = std::thread([this] { Run(); });
  }

  void OnWriteDone(bool ok) override {
    std::lock_guard<std::mutex> lock(mu_);
    writing_ = false;
    if (!ok) broken_ = true;
    cv_.notify_all();
  }
  void OnCancel() override {
    {
      std::lock_guard<std::mutex> lock(mu_);
      broken_ = true;
      cv_.notify_all();
    }
    // Wakes this stream's wait only: the others re-check their own flag and keep waiting.
    cancelled_ = true;
    service_.store_.Interrupt();
  }
  void OnDone() override {
    thread_.join();
    --service_.watchers_;
    delete this;
  }

 private:
  bool Broken() {
    std::lock_guard<std::mutex> lock(mu_);
    return broken_;
  }

  void Run() {
    grpc::Status final_status = grpc::Status::OK;
    std::uint64_t gen = service_.store_.generation();
    if (absl::StatusOr<Job> j = service_.store_.GetJob(job_id_); !j.ok()) {
      Finish(rpc::ToGrpcStatus(j.status()));  // unknown job: NOT_FOUND
      return;
    }
    while (true) {
      if (Broken()) break;
      if (service_.shutting_down_) {
        final_status = grpc::Status(grpc::StatusCode::UNAVAILABLE, "job service shutting down");
        break;
      }
      absl::StatusOr<std::vector<JobEvent>> events =
          service_.store_.Events(job_id_, after_seq_, 100);
      if (!events.ok()) {
        final_status = rpc::ToGrpcStatus(events.status());
        break;
      }
      bool terminal = false;
      for (const JobEvent& e : *events) {
        event_ = ToProto(e);
        {
          std::lock_guard<std::mutex> lock(mu_);
          if (broken_) break;
          writing_ = true;
        }
        StartWrite(&event_);  // not under mu_: OnWriteDone takes it
        {
          std::unique_lock<std::mutex> lock(mu_);
          cv_.wait(lock, [&] { return !writing_; });
          if (broken_) break;
        }
        after_seq_ = e.seq;
        terminal = IsTerminal(e.to);
      }
      if (terminal) break;
      if (events->size() == 100) continue;  // more are waiting
      gen = service_.store_.WaitForChange(gen, service_.options_.watch_poll, &cancelled_);
    }
    Finish(final_status);
  }

  JobServiceImpl& service_;
  std::string job_id_;
  std::int64_t after_seq_;
  v1::JobEvent event_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool writing_ = false;
  bool broken_ = false;
  std::atomic<bool> cancelled_{false};  // set by OnCancel, read by the store's wait
  std::thread thread_;
};

grpc::ServerWriteReactor<v1::JobEvent>* JobServiceImpl::WatchJob(grpc::CallbackServerContext*,
                                                                 const v1::WatchJobRequest* req) {
  auto refuse = [](grpc::Status s) {
    class Refused final : public grpc::ServerWriteReactor<v1::JobEvent> {
     public:
      explicit Refused(grpc::Status s) { Finish(std::move(s)); }
      void OnDone() override { delete this; }
    };
    return new Refused(std::move(s));
  };
  if (absl::Status s = ValidateId("job_id", req->job_id()); !s.ok()) {
    return refuse(rpc::ToGrpcStatus(s));
  }
  if (++watchers_ > options_.max_watchers) {
    --watchers_;
    return refuse(grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                               absl::StrCat("more than ", options_.max_watchers,
                                            " WatchJob streams are open; close one")));
  }
  return new WatchReactor(*this, req->job_id(), req->after_seq());
}

}  // namespace inkcell::job
