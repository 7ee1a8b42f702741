#include "services/motion/server/motion_service.h"

#include <filesystem>
#include <mutex>
#include <optional>
#include <thread>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/allocator_tuning.h"
#include "common/client_text.h"
#include "common/rpc/call_metadata.h"
#include "common/rpc/log.h"
#include "common/rpc/offload_unary.h"
#include "common/rpc/status.h"
#include "common/rpc/stream_limits.h"
#include "common/rpc/transform_proto.h"
#include "common/status_macros.h"
#include "inkcell/v1/motion.grpc.pb.h"
#include "services/motion/core/cell.h"
#include "services/motion/core/motion_planner.h"
#include "services/motion/core/trajectory_plot.h"
#include "services/motion/execution/execution_session.h"
#include "services/motion/execution/operation_ledger.h"
#include "services/motion/execution/trajectory_store.h"
#include "services/motion/server/motion_metrics.h"
#include "services/motion/server/stored_plan_source.h"

namespace inkcell::motion_server {

namespace fs = std::filesystem;
namespace ec = ::inkcell::ethercat;
namespace mx = ::inkcell::motion_exec;

absl::Status MotionServiceOptions::Validate() const {
  if (data_dir.empty()) return absl::InvalidArgumentError("data_dir: empty");
  if (max_execute_streams < 1 || max_execute_streams > 64) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_execute_streams: ", max_execute_streams, " is outside 1–64"));
  }
  INKCELL_RETURN_IF_ERROR(bus.Validate());
  INKCELL_RETURN_IF_ERROR(
      (mx::TrajectoryStoreOptions{
           .dir = data_dir, .cycle_ms = cycle_ms, .max_samples = max_trajectory_samples})
          .Validate());
  mx::SessionOptions so;
  so.cycle_ms = cycle_ms;
  so.progress_period_s = progress_period_s;
  so.rt_priority = rt_priority;
  so.tolerance = tolerance;
  return so.Validate();
}

rpc::MethodRoles MotionServiceRoles() {
  const std::string p = "/inkcell.v1.MotionService/";
  const std::vector<rpc::Role> ops = {rpc::Role::kOperator, rpc::Role::kAdmin};
  return {{p + "PlanTrajectory", ops},
          {p + "Execute", ops},
          {p + "Stop", ops},
          {p + "GetBusStatus", ops},
          {p + "GetTrajectoryPlot", ops}};
}

namespace {

void LogCall(const char* method, const absl::Status& s, absl::string_view op = "",
             std::optional<double> ms = std::nullopt) {
  const std::string code = absl::StatusCodeToString(s.code());
  rpc::LogFields f;
  f.method = method;
  f.job_id = op;
  f.code = code;
  f.ms = ms;
  f.detail = s.message();
  rpc::Log(s.ok() ? rpc::LogLevel::kInfo : rpc::LogLevel::kWarning, method, f);
}

class MotionServiceImpl final : public v1::MotionService::CallbackService {
 public:
  MotionServiceImpl(MotionServiceOptions options, rpc::WorkerPool* pool, motion::Cell cell)
      : options_(std::move(options)),
        plans_(options_.plans != nullptr
                   ? options_.plans
                   : std::make_shared<const StoredPlanSource>(options_.plan_data)),
        pool_(pool),
        cell_(std::move(cell)) {}
  // A running execution is stopped and waited for before anything else goes: the process must
  // not leave drives enabled.
  ~MotionServiceImpl() override { session_.reset(); }

  absl::Status Open() {
    INKCELL_ASSIGN_OR_RETURN(
        store_,
        mx::TrajectoryStore::Open({.dir = (fs::path(options_.data_dir) / "trajectories").string(),
                                   .cycle_ms = options_.cycle_ms,
                                   .max_samples = options_.max_trajectory_samples},
                                  cell_));
    INKCELL_ASSIGN_OR_RETURN(ledger_, mx::OperationLedger::Open({.dir = options_.data_dir}));
    INKCELL_ASSIGN_OR_RETURN(bus_, mx::ExecutionBus::Open(options_.bus));
    mx::SessionOptions so;
    so.cycle_ms = options_.cycle_ms;
    so.progress_period_s = options_.progress_period_s;
    so.rt_priority = options_.rt_priority;
    so.tolerance = options_.tolerance;
    so.keep_bus_up = options_.keep_bus_up;
    so.on_bus_event = [](const std::string& text) {
      rpc::Log(rpc::LogLevel::kWarning, "EtherCAT bus", {.detail = text});
    };
    session_ = std::make_unique<mx::ExecutionSession>(*bus_, cell_, so, ledger_.get());
    if (options_.metrics != nullptr) {
      INKCELL_ASSIGN_OR_RETURN(
          metrics_, MotionMetrics::Create(*options_.metrics, [this] { return session_->state(); }));
    }
    return absl::OkStatus();
  }

  // ---- PlanTrajectory ----

  absl::Status DoPlanTrajectory(const v1::PlanTrajectoryRequest& r,
                                v1::PlanTrajectoryResponse* resp) {
    const mx::TrajectoryRequest request{.plan_id = r.plan_id(),
                                        .ink_speed_mm_s = r.ink_speed_mm_s()};
    INKCELL_RETURN_IF_ERROR(mx::TrajectoryStore::CheckRequest(request));
    // The plan is read even when its trajectory is stored: a plan that is gone is NOT_FOUND.
    INKCELL_ASSIGN_OR_RETURN(const planning::PlanArtifact plan, plans_->Load(r.plan_id()));
    INKCELL_ASSIGN_OR_RETURN(
        mx::StoredTrajectory t,
        store_->GetOrPlan(request, [&]() -> absl::StatusOr<motion::MotionInput> {
          absl::StatusOr<motion::MotionInput> in = motion::MotionInputFromScanFrame(
              cell_, plan.curves, plan.transitions, plan.T_S_B, plan.T_W_S.value_or(cell_.T_W_S));
          if (in.ok()) in->ball_radius_mm = plan.radius_mm;  // the ball's body: the fitted sphere
          return in;
        }));
    resp->set_trajectory_id(t.id);
    resp->set_trajectory_csv_path(t.csv_path);
    resp->set_cycle_time_s(t.cycle_time_s);
    resp->set_samples(t.samples);
    resp->set_cycle_s(t.cycle_s);
    resp->set_park_in_s(t.park_in_s);
    resp->set_park_out_s(t.park_out_s);
    rpc::TransformToProto(motion::BallInCell(cell_, plan.T_W_S.value_or(cell_.T_W_S), plan.T_S_B,
                                             cell_.park[motion::kTurntableAxis]),
                          resp->mutable_t_w_b_photos());
    if (t.plan_ms.has_value()) {
      v1::Metric* metric = resp->add_metrics();
      metric->set_name("plan_ms");
      metric->set_value(*t.plan_ms);
    }
    return absl::OkStatus();
  }

  grpc::ServerUnaryReactor* PlanTrajectory(grpc::CallbackServerContext* ctx,
                                           const v1::PlanTrajectoryRequest* req,
                                           v1::PlanTrajectoryResponse* resp) override {
    return rpc::OffloadUnary(
        ctx, *pool_, {.method = "PlanTrajectory"},
        [this, req, resp]() -> absl::Status { return DoPlanTrajectory(*req, resp); });
  }

  // ---- GetTrajectoryPlot ----

  absl::Status DoGetTrajectoryPlot(const v1::GetTrajectoryPlotRequest& r,
                                   v1::TrajectoryPlot* resp) {
    INKCELL_RETURN_IF_ERROR(mx::TrajectoryStore::CheckId("trajectory_id", r.trajectory_id()));
    INKCELL_ASSIGN_OR_RETURN(const motion::Trajectory traj, store_->Load(r.trajectory_id()));
    INKCELL_ASSIGN_OR_RETURN(std::string png, motion::EncodeTrajectoryPlot(traj, cell_.limits));
    // A line drawing of fixed size compresses to far less; beyond this a client's default
    // message limit would refuse it.
    if (png.size() > kMaxTrajectoryPlotBytes) {
      return absl::InternalError(absl::StrCat(
          "trajectory plot: ", png.size(), " bytes of PNG, more than ", kMaxTrajectoryPlotBytes));
    }
    *resp->mutable_png() = std::move(png);
    return absl::OkStatus();
  }

  grpc::ServerUnaryReactor* GetTrajectoryPlot(grpc::CallbackServerContext* ctx,
                                              const v1::GetTrajectoryPlotRequest* req,
                                              v1::TrajectoryPlot* resp) override {
    // Reading and drawing up to max_trajectory_samples: off the gRPC threads, like planning.
    return rpc::OffloadUnary(
        ctx, *pool_, {.method = "GetTrajectoryPlot"},
        [this, req, resp]() -> absl::Status { return DoGetTrajectoryPlot(*req, resp); });
  }

  // ---- Execute ----

  class ExecuteReactor;
  grpc::ServerWriteReactor<v1::ExecuteProgress>* Execute(grpc::CallbackServerContext* ctx,
                                                         const v1::ExecuteRequest* req) override;

  grpc::ServerUnaryReactor* Stop(grpc::CallbackServerContext* ctx, const v1::StopRequest* req,
                                 v1::StopResponse* resp) override {
    resp->set_was_running(
        session_->Stop(req->reason().empty() ? "Stop requested" : ClientText(req->reason())));
    grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
    reactor->Finish(grpc::Status::OK);
    return reactor;
  }

  grpc::ServerUnaryReactor* GetBusStatus(grpc::CallbackServerContext* ctx,
                                         const v1::GetBusStatusRequest*,
                                         v1::BusStatus* resp) override {
    const mx::BusState s = session_->state();
    resp->set_operational(s.operational);
    resp->set_expected_wkc(s.expected_wkc);
    resp->set_estop_pressed(s.estop_pressed);
    resp->set_last_error(s.last_error);
    resp->set_interface(bus_->name());
    resp->set_holding(s.holding);
    resp->set_bring_ups(s.bring_ups);
    resp->set_last_drop(s.last_drop);
    const std::vector<mx::SimDriveState> drives = bus_->SimDrives();
    for (std::size_t i = 0; i < drives.size(); ++i) {
      v1::DriveStatus* d = resp->add_drives();
      d->set_position(static_cast<std::uint32_t>(i));
      d->set_name(absl::StrCat("q", i + 1));
      d->set_statusword(drives[i].statusword);
      d->set_position_rad(drives[i].position_rad);
    }
    grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
    reactor->Finish(grpc::Status::OK);
    return reactor;
  }

  MotionServiceOptions options_;
  std::shared_ptr<const PlanSource> plans_;  // options_.plans or the planning service's store
  rpc::WorkerPool* pool_;
  motion::Cell cell_;
  // The session after what it uses (the destructor ends it first anyway).
  std::unique_ptr<mx::TrajectoryStore> store_;
  std::unique_ptr<mx::OperationLedger> ledger_;
  std::unique_ptr<mx::ExecutionBus> bus_;
  std::unique_ptr<mx::ExecutionSession> session_;
  std::unique_ptr<MotionMetrics> metrics_;  // null without options.metrics

  rpc::StreamLimiter execute_streams_{"Execute", options_.max_execute_streams,
                                      "--max-execute-streams"};
};

// One execution: a thread runs it through the session, whose progress callbacks post messages;
// writes go out one at a time (latest progress wins while one is in flight; the final message
// always goes). The reactor's mutex only guards the decision what to send next: StartWrite and
// Finish are called after it is released, since a reaction (OnWriteDone, OnDone) may run at
// once and would otherwise need the same mutex, or delete the reactor under it.
class MotionServiceImpl::ExecuteReactor final
    : public grpc::ServerWriteReactor<v1::ExecuteProgress> {
 public:
  // `job_id` and `ball_id`: the call's metadata (empty when the caller sent none), for its log.
  ExecuteReactor(MotionServiceImpl& svc, v1::ExecuteRequest req, rpc::StreamSlot slot,
                 std::string job_id, std::string ball_id)
      : svc_(svc),
        req_(std::move(req)),
        slot_(std::move(slot)),
        job_id_(std::move(job_id)),
        ball_id_(std::move(ball_id)) {
    worker_ = std::thread([this] { Run(); });
  }

  void OnWriteDone(bool ok) override {
    {
      std::lock_guard<std::mutex> l(mu_);
      writing_ = false;
    }
    if (!ok) control_.stop = true;  // the client went away: stop the motion
    Pump();
  }
  void OnCancel() override { control_.stop = true; }
  void OnDone() override {
    // Finish may come from the worker itself (End), and OnDone could then run on it.
    if (worker_.get_id() == std::this_thread::get_id()) {
      worker_.detach();
    } else {
      worker_.join();
    }
    delete this;
  }

 private:
  // Sends the next message or the final status, if nothing is in flight.
  void Pump() {
    enum { kNothing, kWrite, kFinish } action = kNothing;
    grpc::Status status;
    {
      std::lock_guard<std::mutex> l(mu_);
      if (writing_ || finished_) return;
      if (has_pending_) {
        current_ = pending_;
        has_pending_ = false;
        writing_ = true;
        action = kWrite;
      } else if (final_ready_) {
        finished_ = true;
        status = final_status_;
        action = kFinish;
      }
    }
    // current_ is not touched again until OnWriteDone clears writing_.
    if (action == kWrite) StartWrite(&current_);
    if (action == kFinish) Finish(std::move(status));  // may delete this: nothing after it
  }
  void Post(const v1::ExecuteProgress& p) {
    {
      std::lock_guard<std::mutex> l(mu_);
      pending_ = p;
      has_pending_ = true;
    }
    Pump();
  }
  void End(grpc::Status s) {
    {
      std::lock_guard<std::mutex> l(mu_);
      final_status_ = std::move(s);
      final_ready_ = true;
    }
    Pump();
  }

  void Run() {
    const absl::Time start = absl::Now();
    absl::Status s;
    try {
      s = RunExecution();
    } catch (const std::exception& e) {
      rpc::Log(rpc::LogLevel::kError, "execution threw", {.detail = ClientText(e.what())});
      s = absl::InternalError("internal error during the execution (details in the server log)");
    }
    LogExecution(s, absl::ToDoubleMilliseconds(absl::Now() - start));
    End(rpc::ToGrpcStatus(s));
  }

  // One line in words for the execution, the ball first: how it ended, or why it was refused.
  void LogExecution(const absl::Status& s, double ms) const {
    const std::string code = absl::StatusCodeToString(s.code());
    const std::string op = ClientText(req_.operation_id());
    const std::string detail = s.ok() ? absl::StrCat("operation ", op) : std::string(s.message());
    rpc::LogFields f;
    f.method = "Execute";
    f.job_id = job_id_.empty() ? absl::string_view(op) : absl::string_view(job_id_);
    f.ball_id = ball_id_;
    f.code = code;
    f.ms = ms;
    f.detail = detail;
    const bool stopped = s.ok() && absl::StartsWith(outcome_, "execution stopped");
    rpc::Log(s.ok() && !stopped ? rpc::LogLevel::kInfo : rpc::LogLevel::kWarning,
             s.ok() ? outcome_ : "execution refused", f);
  }

  absl::Status RunExecution() {
    INKCELL_RETURN_IF_ERROR(mx::TrajectoryStore::CheckId("trajectory_id", req_.trajectory_id()));
    INKCELL_RETURN_IF_ERROR(mx::OperationLedger::CheckOperationId(req_.operation_id()));
    INKCELL_ASSIGN_OR_RETURN(motion::Trajectory traj, svc_.store_->Load(req_.trajectory_id()));
    const double cycle_s = svc_.options_.cycle_ms / 1000.0;
    INKCELL_ASSIGN_OR_RETURN(
        mx::ExecutionOutcome out,
        svc_.session_->Run({.operation_id = req_.operation_id(),
                            .trajectory_id = req_.trajectory_id(),
                            .dry_run = req_.dry_run(),
                            .move_to_start = req_.move_to_start()},
                           traj, &control_, [this](const mx::ExecutionProgress& p) {
                             v1::ExecuteProgress m;
                             m.set_result(v1::EXECUTION_RESULT_RUNNING);
                             m.set_t_s(p.t_s);
                             m.set_duration_s(p.duration_s);
                             m.set_cycles(static_cast<std::uint64_t>(p.cycles));
                             Post(m);
                           }));
    const ec::ExecutionResult& r = out.result;
    if (svc_.metrics_ != nullptr) {
      svc_.metrics_->Record(r, static_cast<std::int64_t>(svc_.options_.cycle_ms * 1e6));
    }
    v1::ExecuteProgress fin;
    fin.set_duration_s(static_cast<double>(traj.samples.size()) * cycle_s);
    fin.set_t_s(static_cast<double>(r.samples_sent - r.move_samples) * cycle_s);
    fin.set_cycles(static_cast<std::uint64_t>(r.cycles));
    fin.set_wkc_errors(static_cast<std::uint64_t>(r.wkc_errors));
    fin.set_late_cycles(static_cast<std::uint64_t>(r.late_cycles));
    double max_fe = 0;
    for (double e : r.max_following_error_rad) max_fe = std::max(max_fe, e);
    fin.set_max_following_error_rad(max_fe);
    fin.set_bus_time_s(r.bus_time_s);
    fin.set_brought_up(r.brought_up);
    fin.set_bring_up_s(r.bring_up_s);
    fin.set_bring_up_reason(r.bring_up_reason);
    // The in-process simulator unpaced: its clock outruns the wall clock.
    fin.set_bus_virtual_time(svc_.bus_->simulated() && !svc_.options_.bus.sim_paced);
    if (r.dry_run) {
      fin.set_result(r.completed ? v1::EXECUTION_RESULT_DRY_RUN_OK : v1::EXECUTION_RESULT_STOPPED);
    } else {
      fin.set_result(r.completed ? v1::EXECUTION_RESULT_COMPLETED : v1::EXECUTION_RESULT_STOPPED);
      fin.set_feedback_csv_path(out.feedback_csv_path);
    }
    if (!r.completed) fin.set_stop_reason(out.stop_reason);
    outcome_ = absl::StrCat(
        r.dry_run ? "dry run " : "execution ",
        r.completed ? "completed" : "stopped: ", r.completed ? "" : ClientText(out.stop_reason),
        ", ", absl::SixDigits(fin.t_s()), " s of ", absl::SixDigits(fin.duration_s()),
        " s of trajectory, ", r.cycles, " cycles, ", r.wkc_errors, " working-counter errors, ",
        r.late_cycles, " late cycles, max following error ", absl::SixDigits(max_fe), " rad");
    Post(fin);
    return absl::OkStatus();
  }

  MotionServiceImpl& svc_;
  v1::ExecuteRequest req_;
  rpc::StreamSlot slot_;  // one of the service's Execute streams, freed with the reactor
  const std::string job_id_, ball_id_;
  std::string outcome_;  // how the execution ended, in words (set by RunExecution)
  ec::ExecutionControl control_;
  std::thread worker_;
  std::mutex mu_;
  v1::ExecuteProgress current_, pending_;
  bool has_pending_ = false, writing_ = false, final_ready_ = false, finished_ = false;
  grpc::Status final_status_;
};

grpc::ServerWriteReactor<v1::ExecuteProgress>* MotionServiceImpl::Execute(
    grpc::CallbackServerContext* ctx, const v1::ExecuteRequest* req) {
  // Each stream has a thread of its own: capped, and refused before the thread exists.
  absl::StatusOr<rpc::StreamSlot> slot = execute_streams_.Acquire();
  if (!slot.ok()) {
    LogCall("Execute", slot.status(), ClientText(req->operation_id()));
    return rpc::RefuseServerStream<v1::ExecuteProgress>(slot.status());
  }
  return new ExecuteReactor(*this, *req, *std::move(slot),
                            ClientText(rpc::ClientMetadata(*ctx, rpc::kJobIdMetadata)),
                            ClientText(rpc::ClientMetadata(*ctx, rpc::kBallIdMetadata)));
}

}  // namespace

absl::StatusOr<std::unique_ptr<grpc::Service>> MakeMotionService(
    const MotionServiceOptions& options, rpc::WorkerPool* pool) {
  INKCELL_RETURN_IF_ERROR(options.Validate());
  absl::StatusOr<motion::Cell> cell = options.cell_path.empty()
                                          ? absl::StatusOr<motion::Cell>(motion::DefaultCell())
                                          : motion::LoadCell(options.cell_path);
  if (!cell.ok()) return cell.status();
  auto svc = std::make_unique<MotionServiceImpl>(options, pool, *std::move(cell));
  INKCELL_RETURN_IF_ERROR(svc->Open());
  // Each execution allocates and frees a ball's trajectory, feedback and CSV on a thread of its
  // own: without this, every malloc arena an execution lands in keeps them resident for good.
  ReturnLargeFreedBlocksToSystem();
  return std::unique_ptr<grpc::Service>(std::move(svc));
}

}  // namespace inkcell::motion_server
