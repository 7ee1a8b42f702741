#include "services/motion/server/motion_service.h"

#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <mutex>
#include <optional>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/time/clock.h"
#include "common/client_text.h"
#include "common/file_util.h"
#include "common/rpc/call_metadata.h"
#include "common/rpc/log.h"
#include "common/rpc/status.h"
#include "common/rpc/stream_limits.h"
#include "common/sha256.h"
#include "common/status_macros.h"
#include "inkcell/v1/motion.grpc.pb.h"
#include "nlohmann/json.hpp"
#include "services/motion/core/cell.h"
#include "services/motion/core/motion_planner.h"
#include "services/motion/core/trajectory.h"
#include "services/motion/ethercat/executor.h"
#include "services/motion/ethercat/master.h"
#include "services/motion/ethercat/transport.h"
#include "tools/ecat_sim/in_process_bus.h"
#include "tools/inkcell/plan_reader.h"

namespace inkcell::motion_server {

namespace fs = std::filesystem;
namespace ec = ::inkcell::ethercat;

namespace {

std::int64_t NowMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// Fastest ink speed a request may ask for (mm/s); the planner itself accepts up to
// motion::kMaxInkSpeedMmS.
constexpr double kMaxRequestInkSpeedMmS = 1000;

// Ids we hand out and accept as path components.
absl::Status CheckId(const char* field, const std::string& id) {
  if (id.empty() || id.size() > 128) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": must be 1–128 characters"));
  }
  for (char c : id) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '-' || c == '_' || c == '.';
    if (!ok || id == "." || id == "..") {
      return absl::InvalidArgumentError(
          absl::StrCat(field, ": '", ClientText(id), "' has a character outside [A-Za-z0-9._-]"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status MotionServiceOptions::Validate() const {
  if (data_dir.empty()) return absl::InvalidArgumentError("data_dir: empty");
  if (!(cycle_ms >= 0.125 && cycle_ms <= 100)) {
    return absl::InvalidArgumentError(
        absl::StrCat("cycle_ms: ", cycle_ms, " is outside 0.125–100"));
  }
  if (!(progress_period_s >= 0.01 && progress_period_s <= 10)) {
    return absl::InvalidArgumentError(
        absl::StrCat("progress_period_s: ", progress_period_s, " is outside 0.01–10"));
  }
  if (max_execute_streams < 1 || max_execute_streams > 64) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_execute_streams: ", max_execute_streams, " is outside 1–64"));
  }
  if (max_trajectory_samples < 1000 || max_trajectory_samples > 50'000'000) {
    return absl::InvalidArgumentError(absl::StrCat(
        "max_trajectory_samples: ", max_trajectory_samples, " is outside 1000–50000000"));
  }
  if (!sim_faults.empty() && !interface.empty()) {
    return absl::InvalidArgumentError(
        "sim_faults: only for the in-process simulator (no interface)");
  }
  return absl::OkStatus();
}

rpc::MethodRoles MotionServiceRoles() {
  const std::string p = "/inkcell.v1.MotionService/";
  const std::vector<rpc::Role> ops = {rpc::Role::kOperator, rpc::Role::kAdmin};
  return {{p + "PlanTrajectory", ops},
          {p + "Execute", ops},
          {p + "Stop", ops},
          {p + "GetBusStatus", ops}};
}

namespace {

class MotionServiceImpl final : public v1::MotionService::CallbackService {
 public:
  MotionServiceImpl(MotionServiceOptions options, rpc::WorkerPool* pool, motion::Cell cell)
      : options_(std::move(options)), pool_(pool), cell_(std::move(cell)) {}

  ~MotionServiceImpl() override {
    // A running execution is stopped and waited for: the process must not leave drives enabled.
    {
      std::lock_guard<std::mutex> l(mu_);
      if (control_ != nullptr) control_->stop = true;
    }
    std::unique_lock<std::mutex> l(mu_);
    idle_cv_.wait(l, [&] { return !busy_; });
  }

  absl::Status OpenBus() {
    if (options_.interface.empty()) {
      ecat_sim::SimOptions so;
      for (absl::string_view f : absl::StrSplit(options_.sim_faults, ';', absl::SkipWhitespace())) {
        absl::StatusOr<ecat_sim::FaultSpec> spec = ecat_sim::ParseFaultSpec(f);
        if (!spec.ok()) return spec.status();
        so.faults.push_back(*spec);
      }
      // Virtual time: an execution runs as fast as the CPU allows, its feedback the same as on
      // the wall clock, and a busy host cannot make a cycle late.
      absl::StatusOr<std::unique_ptr<ecat_sim::InProcessBus>> bus = ecat_sim::InProcessBus::Start(
          so, options_.sim_paced ? ecat_sim::SimTime::kVirtualPaced : ecat_sim::SimTime::kVirtual);
      if (!bus.ok()) return bus.status();
      sim_ = *std::move(bus);
      transport_ = &sim_->transport();
      bus_name_ = "in-memory";
    } else {
      absl::StatusOr<std::unique_ptr<ec::FrameTransport>> t = ec::OpenRawSocket(options_.interface);
      if (!t.ok()) return t.status();
      raw_ = *std::move(t);
      transport_ = raw_.get();
      bus_name_ = options_.interface;
    }
    return absl::OkStatus();
  }

  // ---- PlanTrajectory ----

  absl::StatusOr<v1::PlanTrajectoryResponse> DoPlanTrajectory(const v1::PlanTrajectoryRequest& r) {
    INKCELL_RETURN_IF_ERROR(CheckId("plan_id", r.plan_id()));
    // 0 = the default; otherwise a real pen speed. NaN and ±inf fail both comparisons.
    if (r.ink_speed_mm_s() != 0 && !(r.ink_speed_mm_s() >= motion::kMinInkSpeedMmS &&
                                     r.ink_speed_mm_s() <= kMaxRequestInkSpeedMmS)) {
      return absl::InvalidArgumentError(absl::StrCat(
          "ink_speed_mm_s: ", r.ink_speed_mm_s(), " mm/s is outside ", motion::kMinInkSpeedMmS, "–",
          kMaxRequestInkSpeedMmS, " mm/s (0 = the default, ",
          motion::MotionOptions().ink_speed_mm_s, " mm/s)"));
    }
    const fs::path plan_path = fs::path(options_.plan_data) / "plans" / r.plan_id() / "plan.json";
    std::error_code ec_;
    if (!fs::is_regular_file(plan_path, ec_)) {
      return absl::NotFoundError(
          absl::StrCat("plan_id: no plan '", ClientText(r.plan_id()), "' in ", options_.plan_data));
    }
    motion::MotionOptions mo;
    mo.max_samples = options_.max_trajectory_samples;
    if (r.ink_speed_mm_s() > 0) mo.ink_speed_mm_s = r.ink_speed_mm_s();
    const std::string id =
        absl::StrCat("T-", Sha256Hex(absl::StrCat(r.plan_id(), "|", mo.ink_speed_mm_s, "|",
                                                  cell_.name, "|", options_.cycle_ms))
                               .substr(0, 16));
    const fs::path dir = fs::path(options_.data_dir) / "trajectories" / id;
    const fs::path report_path = dir / "report.json";
    v1::PlanTrajectoryResponse resp;
    resp.set_trajectory_id(id);
    resp.set_trajectory_csv_path((dir / "traj.csv").string());
    if (fs::is_regular_file(report_path, ec_)) {  // planned before: the same answer
      absl::StatusOr<std::string> text = ReadFileToString(report_path.string());
      const nlohmann::json j =
          text.ok() ? nlohmann::json::parse(*text, nullptr, false) : nlohmann::json();
      if (j.is_object()) {
        resp.set_cycle_time_s(j.value("cycle_time_s", 0.0));
        resp.set_samples(j.value("samples", std::uint64_t{0}));
        resp.set_cycle_s(j.value("cycle_s", 0.0));
        return resp;
      }
    }
    absl::StatusOr<cli::PlanFile> plan = cli::ReadPlanFile(plan_path.string());
    if (!plan.ok()) return plan.status();
    absl::StatusOr<motion::MotionInput> input = motion::MotionInputFromScanFrame(
        cell_, plan->curves, plan->transitions, plan->T_S_B, plan->T_W_S.value_or(cell_.T_W_S));
    if (!input.ok()) return input.status();
    const absl::Time t0 = absl::Now();
    absl::StatusOr<motion::MotionResult> m = motion::PlanMotion(cell_, *input, mo);
    if (!m.ok()) return m.status();
    fs::create_directories(dir, ec_);
    INKCELL_RETURN_IF_ERROR(motion::WriteTrajectoryCsv((dir / "traj.csv").string(), m->trajectory));
    const nlohmann::json report = {{"cycle_time_s", m->report.cycle_time_s},
                                   {"lower_bound_s", m->report.lower_bound_s},
                                   {"samples", m->trajectory.samples.size()},
                                   {"cycle_s", m->trajectory.cycle_s},
                                   {"inked_length_mm", m->report.inked_length_mm},
                                   {"plan_id", r.plan_id()},
                                   {"plan_ms", absl::ToDoubleMilliseconds(absl::Now() - t0)}};
    INKCELL_RETURN_IF_ERROR(WriteFileAtomic(report_path.string(), report.dump(2) + "\n"));
    resp.set_cycle_time_s(m->report.cycle_time_s);
    resp.set_samples(m->trajectory.samples.size());
    resp.set_cycle_s(m->trajectory.cycle_s);
    v1::Metric* metric = resp.add_metrics();
    metric->set_name("plan_ms");
    metric->set_value(report["plan_ms"].get<double>());
    return resp;
  }

  grpc::ServerUnaryReactor* PlanTrajectory(grpc::CallbackServerContext* ctx,
                                           const v1::PlanTrajectoryRequest* req,
                                           v1::PlanTrajectoryResponse* resp) override {
    grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
    const std::string job = rpc::ClientMetadata(*ctx, rpc::kJobIdMetadata);
    const absl::Time start = absl::Now();
    auto finish = [this, reactor, job, start](const absl::Status& s) {
      LogCall("PlanTrajectory", s, job, absl::ToDoubleMilliseconds(absl::Now() - start));
      reactor->Finish(rpc::ToGrpcStatus(s));
    };
    absl::Status q = pool_->Submit(
        [this, req, resp, finish] {
          absl::StatusOr<v1::PlanTrajectoryResponse> r = DoPlanTrajectory(*req);
          if (r.ok()) *resp = *std::move(r);
          finish(r.status());  // last: a throw before it leaves the call to on_exception
        },
        finish);
    if (!q.ok()) {
      reactor->Finish(rpc::ToGrpcStatus(
          absl::ResourceExhaustedError(absl::StrCat("motion service busy: ", q.message()))));
    }
    return reactor;
  }

  // ---- Execute ----

  class ExecuteReactor;
  grpc::ServerWriteReactor<v1::ExecuteProgress>* Execute(grpc::CallbackServerContext* ctx,
                                                         const v1::ExecuteRequest* req) override;

  grpc::ServerUnaryReactor* Stop(grpc::CallbackServerContext* ctx, const v1::StopRequest* req,
                                 v1::StopResponse* resp) override {
    {
      std::lock_guard<std::mutex> l(mu_);
      resp->set_was_running(control_ != nullptr);
      if (control_ != nullptr) {
        control_->stop = true;
        stop_reason_ = req->reason().empty() ? "Stop requested" : ClientText(req->reason());
      }
    }
    grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
    reactor->Finish(grpc::Status::OK);
    return reactor;
  }

  grpc::ServerUnaryReactor* GetBusStatus(grpc::CallbackServerContext* ctx,
                                         const v1::GetBusStatusRequest*,
                                         v1::BusStatus* resp) override {
    {
      std::lock_guard<std::mutex> l(mu_);
      *resp = status_;
      resp->set_interface(bus_name_);
    }
    if (sim_ != nullptr) {
      const ecat_sim::SimStats s = sim_->Stats();
      resp->clear_drives();
      for (std::size_t i = 0; i < s.drives.size(); ++i) {
        v1::DriveStatus* d = resp->add_drives();
        d->set_position(static_cast<std::uint32_t>(i));
        d->set_name(absl::StrCat("q", i + 1));
        d->set_statusword(s.drives[i].statusword);
        d->set_position_rad(s.drives[i].position_rad);
      }
    }
    grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
    reactor->Finish(grpc::Status::OK);
    return reactor;
  }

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

  MotionServiceOptions options_;
  rpc::WorkerPool* pool_;
  motion::Cell cell_;
  std::unique_ptr<ecat_sim::InProcessBus> sim_;
  std::unique_ptr<ec::FrameTransport> raw_;
  ec::FrameTransport* transport_ = nullptr;
  std::string bus_name_;

  rpc::StreamLimiter execute_streams_{"Execute", options_.max_execute_streams,
                                      "--max-execute-streams"};
  std::mutex mu_;
  std::condition_variable idle_cv_;
  bool busy_ = false;
  ec::ExecutionControl* control_ = nullptr;  // the running execution's, under mu_
  std::string stop_reason_;
  v1::BusStatus status_;
};

// One execution: a thread runs the cyclic executor, a second one posts progress; writes go out
// one at a time (latest progress wins while one is in flight; the final message always goes).
// The reactor's mutex only guards the decision what to send next: StartWrite and Finish are
// called after it is released, since a reaction (OnWriteDone, OnDone) may run at once and
// would otherwise need the same mutex, or delete the reactor under it.
class MotionServiceImpl::ExecuteReactor final
    : public grpc::ServerWriteReactor<v1::ExecuteProgress> {
 public:
  ExecuteReactor(MotionServiceImpl& svc, v1::ExecuteRequest req, rpc::StreamSlot slot)
      : svc_(svc), req_(std::move(req)), slot_(std::move(slot)) {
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
    if (!s.ok()) {
      svc_.LogCall("Execute", s, ClientText(req_.operation_id()),
                   absl::ToDoubleMilliseconds(absl::Now() - start));
    }
    End(rpc::ToGrpcStatus(s));
  }

  absl::Status RunExecution() {
    INKCELL_RETURN_IF_ERROR(CheckId("trajectory_id", req_.trajectory_id()));
    if (req_.operation_id().empty() || req_.operation_id().size() > 256) {
      return absl::InvalidArgumentError("operation_id: must be 1–256 characters");
    }
    const fs::path traj_path =
        fs::path(svc_.options_.data_dir) / "trajectories" / req_.trajectory_id() / "traj.csv";
    absl::StatusOr<motion::Trajectory> traj = motion::ReadTrajectoryCsv(
        traj_path.string(), {.max_rows = svc_.options_.max_trajectory_samples});
    if (!traj.ok()) {
      if (traj.status().code() == absl::StatusCode::kNotFound) {
        return absl::NotFoundError(
            absl::StrCat("trajectory_id: no trajectory '", ClientText(req_.trajectory_id()), "'"));
      }
      return traj.status();
    }
    {
      std::lock_guard<std::mutex> l(svc_.mu_);
      if (svc_.busy_) {
        return absl::FailedPreconditionError("another execution is running; wait or Stop it");
      }
      svc_.busy_ = true;
      svc_.control_ = &control_;
      svc_.stop_reason_.clear();
    }
    absl::Status s;
    try {
      s = RunLocked(*traj);
    } catch (const std::exception& e) {
      // Never leave the service busy (and the thread must not end in std::terminate).
      rpc::Log(rpc::LogLevel::kError, "execution threw", {.detail = ClientText(e.what())});
      s = absl::InternalError("internal error during the execution (details in the server log)");
    }
    {
      std::lock_guard<std::mutex> l(svc_.mu_);
      svc_.busy_ = false;
      svc_.control_ = nullptr;
      svc_.idle_cv_.notify_all();
    }
    return s;
  }

  absl::Status RunLocked(const motion::Trajectory& traj) {
    const absl::Time run_start = absl::Now();
    const std::string op_hash = Sha256Hex(req_.operation_id()).substr(0, 32);
    const fs::path op_path = fs::path(svc_.options_.data_dir) / "ops" / (op_hash + ".json");
    const bool dry = req_.dry_run();
    nlohmann::json record = {{"operation_id", req_.operation_id()},
                             {"trajectory_id", req_.trajectory_id()},
                             {"state", "started"},
                             {"started_unix_ms", NowMs()}};
    if (!dry) {
      std::error_code e;
      if (fs::exists(op_path, e)) {
        absl::StatusOr<std::string> prev = ReadFileToString(op_path.string());
        const nlohmann::json p =
            prev.ok() ? nlohmann::json::parse(*prev, nullptr, false) : nlohmann::json();
        return absl::AlreadyExistsError(absl::StrCat(
            "operation_id: '", ClientText(req_.operation_id()), "' already ran (",
            p.is_object() ? p.value("state", std::string("unknown")) : std::string("unknown"),
            "); a new execution needs a new operation id"));
      }
      // Durable before anything moves: a crash from here on leaves "started" behind.
      INKCELL_RETURN_IF_ERROR(WriteFileAtomic(op_path.string(), record.dump() + "\n"));
    }
    ec::ExecutorOptions o;
    o.cycle_s = svc_.options_.cycle_ms / 1000.0;
    o.dry_run = dry;
    o.move_to_start = req_.move_to_start();
    o.reply_timeout_cycles = svc_.options_.reply_timeout_cycles;
    // On virtual time the cycle thread never sleeps: SCHED_FIFO would only starve the host.
    o.rt_priority = svc_.sim_ != nullptr ? 0 : svc_.options_.rt_priority;
    o.wkc_error_tolerance = svc_.options_.wkc_error_tolerance;
    if (svc_.options_.overrun_stop_cycles > 0) {
      o.overrun_stop_cycles = svc_.options_.overrun_stop_cycles;
    }
    // The in-process simulator's clock for the executor and the master; a wire keeps the wall.
    o.clock = svc_.sim_ != nullptr ? &svc_.sim_->clock() : nullptr;
    ec::MasterOptions mo;
    mo.clock = o.clock;
    ec::Master master(*svc_.transport_, mo);
    std::atomic<bool> done{false};
    std::thread progress([&] {
      const auto period = std::chrono::duration<double>(svc_.options_.progress_period_s);
      auto last = std::chrono::steady_clock::now();
      while (!done.load()) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        if (std::chrono::steady_clock::now() - last < period) continue;
        last = std::chrono::steady_clock::now();
        v1::ExecuteProgress p;
        p.set_result(v1::EXECUTION_RESULT_RUNNING);
        p.set_t_s(static_cast<double>(control_.sample.load()) * o.cycle_s);
        p.set_duration_s(static_cast<double>(traj.samples.size()) * o.cycle_s);
        p.set_cycles(static_cast<std::uint64_t>(control_.cycle.load()));
        Post(p);
      }
    });
    absl::StatusOr<ec::ExecutionResult> r = ec::Execute(master, traj, svc_.cell_, o, &control_);
    done = true;
    progress.join();
    if (!r.ok()) {
      if (!dry) {
        record["state"] = "refused";
        record["reason"] = std::string(r.status().message());
        (void)WriteFileAtomic(op_path.string(), record.dump() + "\n");
      }
      return r.status();  // nothing moved
    }
    v1::ExecuteProgress fin;
    fin.set_duration_s(static_cast<double>(traj.samples.size()) * o.cycle_s);
    fin.set_t_s(static_cast<double>(r->samples_sent - r->move_samples) * o.cycle_s);
    fin.set_cycles(static_cast<std::uint64_t>(r->cycles));
    fin.set_wkc_errors(static_cast<std::uint64_t>(r->wkc_errors));
    fin.set_late_cycles(static_cast<std::uint64_t>(r->late_cycles));
    double max_fe = 0;
    for (double e : r->max_following_error_rad) max_fe = std::max(max_fe, e);
    fin.set_max_following_error_rad(max_fe);
    if (dry) {
      fin.set_result(r->completed ? v1::EXECUTION_RESULT_DRY_RUN_OK : v1::EXECUTION_RESULT_STOPPED);
    } else {
      fin.set_result(r->completed ? v1::EXECUTION_RESULT_COMPLETED : v1::EXECUTION_RESULT_STOPPED);
      const fs::path fb_dir = fs::path(svc_.options_.data_dir) / "executions" / op_hash;
      std::error_code e;
      fs::create_directories(fb_dir, e);
      const std::string fb = (fb_dir / "feedback.csv").string();
      if (ec::WriteFeedbackCsv(fb, *r).ok()) fin.set_feedback_csv_path(fb);
      record["state"] = r->completed ? "completed" : "stopped";
      record["reason"] = r->reason_text;
      record["feedback_csv_path"] = fin.feedback_csv_path();
      record["finished_unix_ms"] = NowMs();
      (void)WriteFileAtomic(op_path.string(), record.dump() + "\n");
    }
    if (!r->completed) {
      std::string why = r->reason_text;
      {
        std::lock_guard<std::mutex> l(svc_.mu_);
        if (r->reason == ec::StopReason::kClientStop && !svc_.stop_reason_.empty()) {
          why = absl::StrCat(svc_.stop_reason_, " (", r->reason_text, ")");
        }
      }
      fin.set_stop_reason(why);
    }
    {
      std::lock_guard<std::mutex> l(svc_.mu_);
      svc_.status_.set_operational(r->completed);
      svc_.status_.set_expected_wkc(r->expected_wkc);
      svc_.status_.set_estop_pressed(r->reason == ec::StopReason::kEstop);
      svc_.status_.set_last_error(r->completed ? "" : r->reason_text);
    }
    Post(fin);
    svc_.LogCall("Execute", absl::OkStatus(), ClientText(req_.operation_id()),
                 absl::ToDoubleMilliseconds(absl::Now() - run_start));
    return absl::OkStatus();
  }

  MotionServiceImpl& svc_;
  v1::ExecuteRequest req_;
  rpc::StreamSlot slot_;  // one of the service's Execute streams, freed with the reactor
  ec::ExecutionControl control_;
  std::thread worker_;
  std::mutex mu_;
  v1::ExecuteProgress current_, pending_;
  bool has_pending_ = false, writing_ = false, final_ready_ = false, finished_ = false;
  grpc::Status final_status_;
};

grpc::ServerWriteReactor<v1::ExecuteProgress>* MotionServiceImpl::Execute(
    grpc::CallbackServerContext*, const v1::ExecuteRequest* req) {
  // Each stream has a thread of its own: capped, and refused before the thread exists.
  absl::StatusOr<rpc::StreamSlot> slot = execute_streams_.Acquire();
  if (!slot.ok()) {
    LogCall("Execute", slot.status(), ClientText(req->operation_id()));
    return rpc::RefuseServerStream<v1::ExecuteProgress>(slot.status());
  }
  return new ExecuteReactor(*this, *req, *std::move(slot));
}

}  // namespace

absl::StatusOr<std::unique_ptr<grpc::Service>> MakeMotionService(
    const MotionServiceOptions& options, rpc::WorkerPool* pool) {
  INKCELL_RETURN_IF_ERROR(options.Validate());
  absl::StatusOr<motion::Cell> cell = options.cell_path.empty()
                                          ? absl::StatusOr<motion::Cell>(motion::DefaultCell())
                                          : motion::LoadCell(options.cell_path);
  if (!cell.ok()) return cell.status();
  std::error_code e;
  for (const char* sub : {"trajectories", "ops", "executions"}) {
    fs::create_directories(fs::path(options.data_dir) / sub, e);
    if (e) {
      return absl::PermissionDeniedError(absl::StrCat("data_dir: cannot create ",
                                                      (fs::path(options.data_dir) / sub).string(),
                                                      ": ", e.message()));
    }
  }
  auto svc = std::make_unique<MotionServiceImpl>(options, pool, *std::move(cell));
  INKCELL_RETURN_IF_ERROR(svc->OpenBus());
  return std::unique_ptr<grpc::Service>(std::move(svc));
}

}  // namespace inkcell::motion_server
