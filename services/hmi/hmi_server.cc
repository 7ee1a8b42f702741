#include "services/hmi/hmi_server.h"

#include <openssl/rand.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include "absl/strings/ascii.h"
#include "absl/strings/escaping.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "common/client_text.h"
#include "common/file_root.h"
#include "common/ids.h"
#include "common/rpc/call_metadata.h"
#include "common/rpc/client.h"
#include "common/rpc/log.h"
#include "common/rpc/server_options.h"
#include "google/protobuf/util/json_util.h"
#include "grpcpp/grpcpp.h"
#include "httplib.h"
#include "inkcell/v1/job.grpc.pb.h"
#include "inkcell/v1/motion.grpc.pb.h"
#include "nlohmann/json.hpp"
#include "services/hmi/page.h"

namespace inkcell::hmi {

namespace {

using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

constexpr char kCookie[] = "inkcell_hmi";
constexpr std::size_t kShownJobs = 100;
constexpr auto kFullListEvery = std::chrono::seconds(60);
constexpr v1::JobState kLiveStates[] = {v1::JOB_STATE_REGISTERED, v1::JOB_STATE_SCANNED,
                                        v1::JOB_STATE_PLANNED,    v1::JOB_STATE_EXECUTING,
                                        v1::JOB_STATE_EXECUTED,   v1::JOB_STATE_INSPECTED,
                                        v1::JOB_STATE_IN_DOUBT};

bool IsLive(v1::JobState s) {
  return std::find(std::begin(kLiveStates), std::end(kLiveStates), s) != std::end(kLiveStates);
}
constexpr std::size_t kMaxImageBytes = 32 << 20;
constexpr absl::string_view kPngSignature = "\x89PNG\r\n\x1a\n";

std::string RandomHex(int bytes) {
  std::string raw(static_cast<std::size_t>(bytes), '\0');
  if (RAND_bytes(reinterpret_cast<unsigned char*>(raw.data()), bytes) != 1) std::abort();
  return absl::BytesToHexString(raw);
}

std::string StateName(v1::JobState s) {
  const std::string n = v1::JobState_Name(s);
  return absl::StartsWith(n, "JOB_STATE_") ? n.substr(10) : n;
}

json JobJson(const v1::Job& j) {
  const v1::JobMetrics& m = j.metrics();
  return {{"job_id", j.job_id()},
          {"ball_id", j.ball_id()},
          {"recipe", j.recipe()},
          {"state", StateName(j.state())},
          {"reason", j.reason()},
          {"created_ms", j.created_unix_ms()},
          {"updated_ms", j.updated_unix_ms()},
          {"has_preview", !j.preview_png_path().empty()},
          {"has_overlay", !j.overlay_png_path().empty()},
          {"metrics",
           {{"fit_rms_mm", m.fit_rms_mm()},
            {"curves", m.curves()},
            {"cycle_time_s", m.cycle_time_s()},
            {"coverage", m.coverage()},
            {"overflow_of_ink", m.overflow_of_ink()},
            {"plan_coverage", m.plan_coverage()},
            {"inking_s", m.inking_s()},
            {"park_in_s", m.park_in_s()},
            {"park_out_s", m.park_out_s()},
            {"robot_time_s", m.robot_time_s()},
            {"overhead_s", m.overhead_s()}}}};
}

int HttpStatusFor(grpc::StatusCode c) {
  switch (c) {
    case grpc::StatusCode::INVALID_ARGUMENT:
      return 400;
    case grpc::StatusCode::UNAUTHENTICATED:
      return 401;
    case grpc::StatusCode::PERMISSION_DENIED:
      return 403;
    case grpc::StatusCode::NOT_FOUND:
      return 404;
    case grpc::StatusCode::FAILED_PRECONDITION:
    case grpc::StatusCode::ABORTED:
    case grpc::StatusCode::ALREADY_EXISTS:
      return 409;
    default:
      return 502;
  }
}

void SendJson(httplib::Response& res, int status, const json& body) {
  res.status = status;
  res.set_content(body.dump(), "application/json");
}

void SendError(httplib::Response& res, const grpc::Status& s) {
  SendJson(res, HttpStatusFor(s.error_code()),
           {{"error", ClientText(s.error_message())},
            {"code", absl::StatusCodeToString(static_cast<absl::StatusCode>(s.error_code()))}});
}

// One log line in words for a request that acts (log.h: the ball first when known): what it did
// or why it was refused, and from which browser. The token is never logged.
void LogRequest(const char* method, const grpc::Status& s, absl::string_view done,
                absl::string_view refused, const httplib::Request& req,
                absl::string_view job_id = "", absl::string_view ball_id = "") {
  const std::string code = absl::StatusCodeToString(static_cast<absl::StatusCode>(s.error_code()));
  const std::string detail =
      s.ok() ? absl::StrCat("from ", req.remote_addr)
             : absl::StrCat("from ", req.remote_addr, ": ", ClientText(s.error_message()));
  rpc::LogFields f;
  f.method = method;
  f.job_id = job_id;
  f.ball_id = ball_id;
  f.code = code;
  f.detail = detail;
  rpc::Log(s.ok() ? rpc::LogLevel::kInfo : rpc::LogLevel::kWarning, s.ok() ? done : refused, f);
}

}  // namespace

// One login: the operator's token never leaves the server after the login request.
struct HmiSession {
  std::string token, csrf;
  std::chrono::steady_clock::time_point expires;
};

// What one session's page was last shown, so that a poll asks only for the jobs that can still
// change: the live ones (not terminal) by state, and each one that left them. A full listing
// runs at the first poll and then every kFullListEvery (a job made and ended between two polls
// is seen then).
struct CellView {
  std::map<std::string, v1::Job> live;             // by id: REGISTERED … INSPECTED and IN_DOUBT
  std::deque<v1::Job> history;                     // the newest terminal jobs, newest first
  std::chrono::steady_clock::time_point listed{};  // the last full listing; {} = never
};

absl::Status HmiOptions::Validate() const {
  std::string host;
  int port = 0;
  if (absl::Status s = rpc::SplitHostPort(listen, &host, &port); !s.ok()) return s;
  if (tls_cert.empty() != tls_key.empty()) {
    return absl::InvalidArgumentError("--tls-cert and --tls-key go together");
  }
  if (tls_cert.empty() && !rpc::IsLoopbackHost(host)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--listen: plain HTTP only on loopback; give --tls-cert and --tls-key to "
                     "serve on ",
                     host));
  }
  if (job_target.empty()) return absl::InvalidArgumentError("--job: required");
  if (!image_root.empty() && image_root[0] != '/') {
    return absl::InvalidArgumentError("--image-root: must be an absolute directory");
  }
  if (!(session_ttl_s >= 60 && session_ttl_s <= 7 * 24 * 3600)) {
    return absl::InvalidArgumentError("--session-ttl-s: must be 60..604800");
  }
  return absl::OkStatus();
}

struct HmiServer::Impl {
  HmiOptions options;
  std::string host;
  int port = 0;
  bool tls = false;
  std::unique_ptr<httplib::Server> http;
  std::shared_ptr<grpc::Channel> job_channel, motion_channel;
  std::unique_ptr<v1::JobService::Stub> jobs;
  std::unique_ptr<v1::MotionService::Stub> motion;
  std::optional<FileRoot> images;
  std::mutex mu;
  std::map<std::string, HmiSession> sessions;
  std::map<std::string, CellView> views;  // by session id
  std::thread thread;

  // A call context with the session's token (on TLS channels: gRPC drops call credentials on
  // insecure ones, whose servers run without tokens) and a deadline.
  void Prepare(grpc::ClientContext& ctx, const std::string& token, bool tls) const {
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    if (tls) ctx.set_credentials(grpc::AccessTokenCredentials(token));
  }
  void ForJobs(grpc::ClientContext& ctx, const std::string& token) const {
    Prepare(ctx, token, !options.job_tls_ca.empty());
  }

  std::optional<HmiSession> SessionOf(const httplib::Request& req) {
    const std::string cookies = req.get_header_value("Cookie");
    for (absl::string_view part : absl::StrSplit(cookies, ';')) {
      part = absl::StripAsciiWhitespace(part);
      if (!absl::ConsumePrefix(&part, kCookie) || !absl::ConsumePrefix(&part, "=")) continue;
      std::lock_guard<std::mutex> lock(mu);
      auto it = sessions.find(std::string(part));
      if (it == sessions.end()) return std::nullopt;
      if (Clock::now() >= it->second.expires) {
        sessions.erase(it);
        return std::nullopt;
      }
      return it->second;
    }
    return std::nullopt;
  }

  std::string SessionIdOf(const httplib::Request& req) {
    for (absl::string_view part : absl::StrSplit(req.get_header_value("Cookie"), ';')) {
      part = absl::StripAsciiWhitespace(part);
      if (absl::ConsumePrefix(&part, kCookie) && absl::ConsumePrefix(&part, "=")) {
        return std::string(part);
      }
    }
    return "";
  }

  // The session of a GET, or a 401 answered.
  std::optional<HmiSession> Reader(const httplib::Request& req, httplib::Response& res) {
    std::optional<HmiSession> s = SessionOf(req);
    if (!s) SendJson(res, 401, {{"error", "not logged in"}, {"code", "UNAUTHENTICATED"}});
    return s;
  }

  // The session of a state-changing request: logged in, the CSRF token in X-CSRF-Token, and the
  // browser's Origin (when sent) this page's. Otherwise 401/403 answered.
  std::optional<HmiSession> Writer(const httplib::Request& req, httplib::Response& res) {
    std::optional<HmiSession> s = Reader(req, res);
    if (!s) return s;
    const std::string origin = req.get_header_value("Origin");
    const std::string host = req.get_header_value("Host");
    if (!origin.empty() && origin != absl::StrCat(tls ? "https://" : "http://", host)) {
      LogRequest(req.path.c_str(), grpc::Status(grpc::PERMISSION_DENIED, "cross-origin request"),
                 "", "request refused", req);
      SendJson(res, 403, {{"error", "cross-origin request refused"}, {"code", "CSRF"}});
      return std::nullopt;
    }
    if (req.get_header_value("X-CSRF-Token") != s->csrf) {
      LogRequest(req.path.c_str(),
                 grpc::Status(grpc::PERMISSION_DENIED, "missing or wrong CSRF token"), "",
                 "request refused", req);
      SendJson(res, 403, {{"error", "missing or wrong CSRF token"}, {"code", "CSRF"}});
      return std::nullopt;
    }
    return s;
  }

  static std::optional<json> Body(const httplib::Request& req, httplib::Response& res) {
    json body = json::parse(req.body, nullptr, false);
    if (!body.is_object()) {
      SendJson(res, 400,
               {{"error", "the body is not a JSON object"}, {"code", "INVALID_ARGUMENT"}});
      return std::nullopt;
    }
    return body;
  }

  // Every job of the cell, oldest first (a full listing), or the gRPC error.
  grpc::Status ListAll(const std::string& token, std::vector<v1::Job>* all);
  // `view` brought up to date: a full listing when due, else the live jobs by state and a
  // GetJob of each that left them.
  grpc::Status UpdateView(const std::string& token, CellView* view);

  void Routes();
  void Login(const httplib::Request& req, httplib::Response& res);
  void Cell(const httplib::Request& req, httplib::Response& res);
  void Audit(const httplib::Request& req, httplib::Response& res);
  void Recipes(const httplib::Request& req, httplib::Response& res);
  void SaveRecipe(const httplib::Request& req, httplib::Response& res);
  void JobDetail(const httplib::Request& req, httplib::Response& res);
  void Image(const httplib::Request& req, httplib::Response& res);
  void SendTrajectoryPlot(const v1::Job& job, const std::string& token, httplib::Response& res);
  void Cancel(const httplib::Request& req, httplib::Response& res);
  void Resolve(const httplib::Request& req, httplib::Response& res);
};

void HmiServer::Impl::Login(const httplib::Request& req, httplib::Response& res) {
  std::optional<json> body = Body(req, res);
  if (!body) return;
  const std::string token = body->contains("token") && (*body)["token"].is_string()
                                ? (*body)["token"].get<std::string>()
                                : "";
  if (token.empty() || token.size() > 4096) {
    SendJson(res, 400, {{"error", "token: 1-4096 characters"}, {"code", "INVALID_ARGUMENT"}});
    return;
  }
  // The job service judges the token: a read every role may make.
  grpc::ClientContext ctx;
  ForJobs(ctx, token);
  v1::ListJobsRequest probe;
  probe.set_page_size(1);
  v1::ListJobsResponse out;
  const grpc::Status s = jobs->ListJobs(&ctx, probe, &out);
  LogRequest("login", s, "logged in", "login refused", req);
  if (!s.ok()) return SendError(res, s);
  HmiSession session{token, RandomHex(16),
                     Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                        std::chrono::duration<double>(options.session_ttl_s))};
  const std::string id = RandomHex(32);
  {
    std::lock_guard<std::mutex> lock(mu);
    for (auto it = sessions.begin(); it != sessions.end();) {
      if (Clock::now() < it->second.expires) {
        ++it;
        continue;
      }
      views.erase(it->first);
      it = sessions.erase(it);
    }
    sessions[id] = session;
  }
  res.set_header("Set-Cookie", absl::StrCat(kCookie, "=", id, "; Path=/; HttpOnly; SameSite=Strict",
                                            tls ? "; Secure" : ""));
  SendJson(res, 200, {{"csrf", session.csrf}});
}

grpc::Status HmiServer::Impl::ListAll(const std::string& token, std::vector<v1::Job>* all) {
  std::string page_token;
  do {  // oldest first; a cell's recent history fits in a few pages
    grpc::ClientContext ctx;
    ForJobs(ctx, token);
    v1::ListJobsRequest lr;
    lr.set_page_size(1000);
    lr.set_page_token(page_token);
    v1::ListJobsResponse out;
    if (grpc::Status s = jobs->ListJobs(&ctx, lr, &out); !s.ok()) return s;
    for (const v1::Job& j : out.jobs()) all->push_back(j);
    page_token = out.next_page_token();
  } while (!page_token.empty() && all->size() < 10000);
  return grpc::Status::OK;
}

grpc::Status HmiServer::Impl::UpdateView(const std::string& token, CellView* view) {
  if (view->listed == Clock::time_point{} || Clock::now() - view->listed >= kFullListEvery) {
    std::vector<v1::Job> all;
    if (grpc::Status s = ListAll(token, &all); !s.ok()) return s;
    view->live.clear();
    view->history.clear();
    for (auto it = all.rbegin(); it != all.rend(); ++it) {
      if (IsLive(it->state())) {
        view->live[it->job_id()] = *it;
      } else if (view->history.size() < kShownJobs) {
        view->history.push_back(*it);
      }
    }
    view->listed = Clock::now();
    return grpc::Status::OK;
  }
  std::map<std::string, v1::Job> live;
  for (v1::JobState state : kLiveStates) {
    grpc::ClientContext ctx;
    ForJobs(ctx, token);
    v1::ListJobsRequest lr;
    lr.set_state(state);
    lr.set_page_size(1000);
    v1::ListJobsResponse out;
    if (grpc::Status s = jobs->ListJobs(&ctx, lr, &out); !s.ok()) return s;
    for (const v1::Job& j : out.jobs()) live[j.job_id()] = j;
  }
  for (const auto& [id, was] : view->live) {
    if (live.contains(id)) continue;
    // It left the live states between the two listings: it ended (or was changed meanwhile).
    grpc::ClientContext ctx;
    ForJobs(ctx, token);
    v1::GetJobRequest gr;
    gr.set_job_id(id);
    v1::Job now;
    if (grpc::Status s = jobs->GetJob(&ctx, gr, &now); !s.ok()) return s;
    if (IsLive(now.state())) {
      live[id] = now;
    } else {
      view->history.push_front(now);
    }
  }
  while (view->history.size() > kShownJobs) view->history.pop_back();
  view->live = std::move(live);
  return grpc::Status::OK;
}

void HmiServer::Impl::Cell(const httplib::Request& req, httplib::Response& res) {
  std::optional<HmiSession> session = Reader(req, res);
  if (!session) return;
  const std::string sid = SessionIdOf(req);
  CellView view;
  {
    std::lock_guard<std::mutex> lock(mu);
    view = views[sid];
  }
  if (grpc::Status s = UpdateView(session->token, &view); !s.ok()) return SendError(res, s);
  json jobs_json = json::array(), queue = json::array(), current = nullptr;
  std::vector<const v1::Job*> shown;  // the live jobs and the history, newest first
  for (const auto& [id, j] : view.live) shown.push_back(&j);
  for (const v1::Job& j : view.history) shown.push_back(&j);
  std::sort(shown.begin(), shown.end(), [](const v1::Job* a, const v1::Job* b) {
    return a->created_unix_ms() != b->created_unix_ms()
               ? a->created_unix_ms() > b->created_unix_ms()
               : a->job_id() > b->job_id();
  });
  for (auto it = shown.rbegin(); it != shown.rend(); ++it) {  // oldest first
    const v1::JobState st = (*it)->state();
    if (st == v1::JOB_STATE_REGISTERED) queue.push_back(JobJson(**it));
    if (IsLive(st) && st != v1::JOB_STATE_REGISTERED && st != v1::JOB_STATE_IN_DOUBT &&
        current.is_null()) {
      current = JobJson(**it);
    }
  }
  for (std::size_t i = 0; i < shown.size() && i < kShownJobs; ++i) {
    jobs_json.push_back(JobJson(*shown[i]));
  }
  {
    std::lock_guard<std::mutex> lock(mu);
    if (sessions.contains(sid)) views[sid] = std::move(view);
  }
  json bus = nullptr;
  if (motion != nullptr) {
    grpc::ClientContext ctx;
    Prepare(ctx, session->token, !options.motion_tls_ca.empty());
    v1::BusStatus b;
    const grpc::Status s = motion->GetBusStatus(&ctx, v1::GetBusStatusRequest(), &b);
    if (s.ok()) {
      json drives = json::array();
      for (const v1::DriveStatus& d : b.drives()) {
        drives.push_back(
            {{"name", d.name()}, {"state", d.cia402_state()}, {"position_rad", d.position_rad()}});
      }
      bus = {{"interface", b.interface()},       {"operational", b.operational()},
             {"expected_wkc", b.expected_wkc()}, {"estop_pressed", b.estop_pressed()},
             {"last_error", b.last_error()},     {"drives", drives}};
    } else {
      bus = {{"error", ClientText(s.error_message())}};
    }
  }
  SendJson(res, 200, {{"current", current}, {"queue", queue}, {"jobs", jobs_json}, {"bus", bus}});
}

void HmiServer::Impl::JobDetail(const httplib::Request& req, httplib::Response& res) {
  std::optional<HmiSession> session = Reader(req, res);
  if (!session) return;
  const std::string id = req.get_param_value("id");
  grpc::ClientContext ctx;
  ForJobs(ctx, session->token);
  v1::GetJobRequest gr;
  gr.set_job_id(id);
  v1::Job job;
  if (grpc::Status s = jobs->GetJob(&ctx, gr, &job); !s.ok()) return SendError(res, s);
  json events = json::array();
  std::int64_t after = 0;
  do {
    grpc::ClientContext ectx;
    ForJobs(ectx, session->token);
    v1::ListJobEventsRequest er;
    er.set_job_id(id);
    er.set_after_seq(after);
    v1::ListJobEventsResponse out;
    if (grpc::Status s = jobs->ListJobEvents(&ectx, er, &out); !s.ok()) return SendError(res, s);
    for (const v1::JobEvent& e : out.events()) {
      events.push_back({{"seq", e.seq()},
                        {"from", e.from() == v1::JOB_STATE_UNSPECIFIED ? "" : StateName(e.from())},
                        {"to", StateName(e.to())},
                        {"reason", e.reason()},
                        {"at_ms", e.at_unix_ms()}});
    }
    after = out.next_after_seq();
  } while (after != 0 && events.size() < 100000);
  json recipe = nullptr;  // the limits the ball is judged against
  {
    grpc::ClientContext rctx;
    ForJobs(rctx, session->token);
    v1::GetRecipeRequest rr;
    rr.set_name(job.recipe());
    v1::Recipe r;
    if (jobs->GetRecipe(&rctx, rr, &r).ok()) {
      recipe = {{"name", r.name()},
                {"min_coverage", r.min_coverage()},
                {"max_overflow", r.max_overflow()}};
    }
  }
  json job_json = JobJson(job);
  // The trajectory plot comes from the motion service (GetTrajectoryPlot), when there is one.
  job_json["has_trajectory"] = motion != nullptr && !job.trajectory_id().empty();
  SendJson(res, 200, {{"job", job_json}, {"events", events}, {"recipe", recipe}});
}

void HmiServer::Impl::Image(const httplib::Request& req, httplib::Response& res) {
  std::optional<HmiSession> session = Reader(req, res);
  if (!session) return;
  const std::string kind = req.get_param_value("kind");
  if (kind != "preview" && kind != "overlay" && kind != "trajectory") {
    return SendJson(
        res, 400,
        {{"error", "kind: preview, overlay or trajectory"}, {"code", "INVALID_ARGUMENT"}});
  }
  grpc::ClientContext ctx;
  ForJobs(ctx, session->token);
  v1::GetJobRequest gr;
  gr.set_job_id(req.get_param_value("id"));
  v1::Job job;
  if (grpc::Status s = jobs->GetJob(&ctx, gr, &job); !s.ok()) return SendError(res, s);
  if (kind == "trajectory") return SendTrajectoryPlot(job, session->token, res);
  const std::string& path = kind == "preview" ? job.preview_png_path() : job.overlay_png_path();
  if (path.empty() || !images.has_value()) {
    return SendJson(res, 404, {{"error", "no such image"}, {"code", "NOT_FOUND"}});
  }
  absl::StatusOr<std::string> bytes = images->ReadFile("image", path, kMaxImageBytes);
  if (!bytes.ok() || !absl::StartsWith(*bytes, kPngSignature)) {
    return SendJson(res, 404,
                    {{"error", bytes.ok() ? "not a PNG" : ClientText(bytes.status().message())},
                     {"code", "NOT_FOUND"}});
  }
  res.set_content(*std::move(bytes), "image/png");
}

// The plot of the trajectory the job names, drawn by the motion service with the operator's
// token: the page never reads the motion service's directory.
void HmiServer::Impl::SendTrajectoryPlot(const v1::Job& job, const std::string& token,
                                         httplib::Response& res) {
  if (motion == nullptr || job.trajectory_id().empty()) {
    return SendJson(res, 404, {{"error", "no trajectory plot"}, {"code", "NOT_FOUND"}});
  }
  grpc::ClientContext ctx;
  Prepare(ctx, token, !options.motion_tls_ca.empty());
  v1::GetTrajectoryPlotRequest pr;
  pr.set_trajectory_id(job.trajectory_id());
  v1::TrajectoryPlot plot;
  if (grpc::Status s = motion->GetTrajectoryPlot(&ctx, pr, &plot); !s.ok()) {
    return SendError(res, s);
  }
  if (!absl::StartsWith(plot.png(), kPngSignature)) {
    return SendJson(res, 502,
                    {{"error", "the motion service's plot is not a PNG"}, {"code", "UNAVAILABLE"}});
  }
  res.set_content(std::move(*plot.mutable_png()), "image/png");
}

void HmiServer::Impl::Cancel(const httplib::Request& req, httplib::Response& res) {
  std::optional<HmiSession> session = Writer(req, res);
  if (!session) return;
  std::optional<json> body = Body(req, res);
  if (!body) return;
  v1::CancelJobRequest cr;
  cr.set_job_id(body->value("job_id", ""));
  cr.set_request_id("hmi-" + RandomHex(8));
  cr.set_reason(
      absl::StrCat("via inkcell-hmi from ", req.remote_addr, ": ", body->value("reason", "")));
  grpc::ClientContext ctx;
  ForJobs(ctx, session->token);
  // The job, for the audit record of a refusal by the token check (which sees no request).
  if (ValidateId("job_id", cr.job_id()).ok()) ctx.AddMetadata(rpc::kJobIdMetadata, cr.job_id());
  v1::Job job;
  const grpc::Status s = jobs->CancelJob(&ctx, cr, &job);
  LogRequest("CancelJob", s, "cancelled on the page", "cancel refused", req,
             ClientText(cr.job_id()), job.ball_id());
  if (!s.ok()) return SendError(res, s);
  SendJson(res, 200, {{"job", JobJson(job)}});
}

void HmiServer::Impl::Resolve(const httplib::Request& req, httplib::Response& res) {
  std::optional<HmiSession> session = Writer(req, res);
  if (!session) return;
  std::optional<json> body = Body(req, res);
  if (!body) return;
  if (!body->contains("inked") || !(*body)["inked"].is_boolean()) {
    return SendJson(res, 400, {{"error", "inked: true or false"}, {"code", "INVALID_ARGUMENT"}});
  }
  v1::ResolveInDoubtRequest rr;
  rr.set_job_id(body->value("job_id", ""));
  rr.set_request_id("hmi-" + RandomHex(8));
  rr.set_inked((*body)["inked"].get<bool>());
  rr.set_note(
      absl::StrCat("via inkcell-hmi from ", req.remote_addr, ": ", body->value("note", "")));
  grpc::ClientContext ctx;
  ForJobs(ctx, session->token);
  // The job, for the audit record of a refusal by the token check (which sees no request).
  if (ValidateId("job_id", rr.job_id()).ok()) ctx.AddMetadata(rpc::kJobIdMetadata, rr.job_id());
  v1::Job job;
  const grpc::Status s = jobs->ResolveInDoubt(&ctx, rr, &job);
  LogRequest("ResolveInDoubt", s,
             absl::StrCat("resolved on the page as ", rr.inked() ? "inked" : "not inked", ", now ",
                          StateName(job.state())),
             "resolve refused", req, ClientText(rr.job_id()), job.ball_id());
  if (!s.ok()) return SendError(res, s);
  SendJson(res, 200, {{"job", JobJson(job)}});
}

void HmiServer::Impl::Audit(const httplib::Request& req, httplib::Response& res) {
  std::optional<HmiSession> session = Reader(req, res);
  if (!session) return;
  grpc::ClientContext ctx;
  ForJobs(ctx, session->token);
  v1::ListAuditRequest ar;
  ar.set_target(req.get_param_value("job"));
  ar.set_page_size(50);
  // The last N minutes by this server's clock (the panel's may be off): 1 minute to 30 days.
  if (const std::string m = req.get_param_value("minutes"); !m.empty()) {
    int minutes = 0;
    if (!absl::SimpleAtoi(m, &minutes) || minutes < 1 || minutes > 43200) {
      return SendJson(res, 400,
                      {{"error", "minutes: a whole number 1–43200"}, {"code", "INVALID_ARGUMENT"}});
    }
    const std::int64_t now_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                                    std::chrono::system_clock::now().time_since_epoch())
                                    .count();
    ar.set_since_unix_ms(now_ms - std::int64_t{minutes} * 60'000);
  }
  v1::ListAuditResponse out;
  if (grpc::Status s = jobs->ListAudit(&ctx, ar, &out); !s.ok()) return SendError(res, s);
  json records = json::array();
  for (const v1::AuditRecord& a : out.records()) {
    records.push_back({{"seq", a.seq()},
                       {"at_ms", a.at_unix_ms()},
                       {"identity", a.identity()},
                       {"role", a.role()},
                       {"peer", a.peer()},
                       {"method", a.method()},
                       {"target", a.target()},
                       {"code", a.code()},
                       {"message", a.message()}});
  }
  SendJson(res, 200, {{"records", records}});
}

void HmiServer::Impl::Recipes(const httplib::Request& req, httplib::Response& res) {
  std::optional<HmiSession> session = Reader(req, res);
  if (!session) return;
  grpc::ClientContext ctx;
  ForJobs(ctx, session->token);
  v1::ListRecipesResponse out;
  if (grpc::Status s = jobs->ListRecipes(&ctx, v1::ListRecipesRequest(), &out); !s.ok()) {
    return SendError(res, s);
  }
  json recipes = json::array();
  google::protobuf::util::JsonPrintOptions po;
  po.preserve_proto_field_names = true;
  po.always_print_primitive_fields = true;
  for (const v1::Recipe& r : out.recipes()) {
    std::string text;
    if (!google::protobuf::util::MessageToJsonString(r, &text, po).ok()) continue;
    recipes.push_back(json::parse(text, nullptr, false));
  }
  SendJson(res, 200, {{"recipes", recipes}});
}

// Admin: creates or replaces a stored recipe. The job service checks the role (admin), every
// bound and the name, and records the call in its audit trail.
void HmiServer::Impl::SaveRecipe(const httplib::Request& req, httplib::Response& res) {
  std::optional<HmiSession> session = Writer(req, res);
  if (!session) return;
  std::optional<json> body = Body(req, res);
  if (!body) return;
  if (!body->contains("recipe") || !(*body)["recipe"].is_object()) {
    return SendJson(res, 400, {{"error", "recipe: an object"}, {"code", "INVALID_ARGUMENT"}});
  }
  v1::CreateRecipeRequest cr;
  google::protobuf::util::JsonParseOptions jo;
  jo.ignore_unknown_fields = false;
  if (auto st = google::protobuf::util::JsonStringToMessage((*body)["recipe"].dump(),
                                                            cr.mutable_recipe(), jo);
      !st.ok()) {
    return SendJson(res, 400,
                    {{"error", ClientText(absl::StrCat("recipe: ", st.message().as_string()))},
                     {"code", "INVALID_ARGUMENT"}});
  }
  cr.mutable_recipe()->set_version(0);
  cr.set_request_id("hmi-" + RandomHex(8));
  grpc::ClientContext ctx;
  ForJobs(ctx, session->token);
  v1::Recipe out;
  const grpc::Status s = jobs->CreateRecipe(&ctx, cr, &out);
  LogRequest("CreateRecipe", s,
             absl::StrCat("recipe ", out.name(), " saved as version ", out.version()),
             absl::StrCat("saving recipe ", ClientText(cr.recipe().name(), 64), " refused"), req);
  if (!s.ok()) return SendError(res, s);
  SendJson(res, 200, {{"recipe", {{"name", out.name()}, {"version", out.version()}}}});
}

void HmiServer::Impl::Routes() {
  httplib::Server& srv = *http;
  srv.set_default_headers({{"Cache-Control", "no-store"},
                           {"X-Content-Type-Options", "nosniff"},
                           {"X-Frame-Options", "DENY"},
                           {"Referrer-Policy", "no-referrer"},
                           {"Content-Security-Policy",
                            "default-src 'self'; img-src 'self'; style-src 'self'; "
                            "script-src 'self'; frame-ancestors 'none'; form-action 'self'"}});
  srv.Get("/", [](const httplib::Request&, httplib::Response& res) {
    res.set_content(std::string(PageHtml()), "text/html; charset=utf-8");
  });
  srv.Get("/app.js", [](const httplib::Request&, httplib::Response& res) {
    res.set_content(std::string(PageJs()), "text/javascript; charset=utf-8");
  });
  srv.Get("/app.css", [](const httplib::Request&, httplib::Response& res) {
    res.set_content(std::string(PageCss()), "text/css; charset=utf-8");
  });
  srv.Post("/api/login", [this](const httplib::Request& q, httplib::Response& r) { Login(q, r); });
  srv.Post("/api/logout", [this](const httplib::Request& q, httplib::Response& r) {
    if (!Writer(q, r)) return;
    LogRequest("logout", grpc::Status::OK, "logged out", "", q);
    std::lock_guard<std::mutex> lock(mu);
    sessions.erase(SessionIdOf(q));
    views.erase(SessionIdOf(q));
    SendJson(r, 200, json::object());
  });
  srv.Get("/api/session", [this](const httplib::Request& q, httplib::Response& r) {
    if (std::optional<HmiSession> s = Reader(q, r)) SendJson(r, 200, {{"csrf", s->csrf}});
  });
  srv.Get("/api/cell", [this](const httplib::Request& q, httplib::Response& r) { Cell(q, r); });
  srv.Get("/api/job", [this](const httplib::Request& q, httplib::Response& r) { JobDetail(q, r); });
  srv.Get("/api/image", [this](const httplib::Request& q, httplib::Response& r) { Image(q, r); });
  srv.Post("/api/cancel",
           [this](const httplib::Request& q, httplib::Response& r) { Cancel(q, r); });
  srv.Post("/api/resolve",
           [this](const httplib::Request& q, httplib::Response& r) { Resolve(q, r); });
  srv.Get("/api/audit", [this](const httplib::Request& q, httplib::Response& r) { Audit(q, r); });
  srv.Get("/api/recipes",
          [this](const httplib::Request& q, httplib::Response& r) { Recipes(q, r); });
  srv.Post("/api/recipe",
           [this](const httplib::Request& q, httplib::Response& r) { SaveRecipe(q, r); });
}

HmiServer::HmiServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

HmiServer::~HmiServer() {
  if (impl_->http) impl_->http->stop();
  if (impl_->thread.joinable()) impl_->thread.join();
}

int HmiServer::port() const { return impl_->port; }

std::string HmiServer::address() const {
  const bool v6 = impl_->host.find(':') != std::string::npos;
  return v6 ? absl::StrCat("[", impl_->host, "]:", impl_->port)
            : absl::StrCat(impl_->host, ":", impl_->port);
}

absl::StatusOr<std::unique_ptr<HmiServer>> HmiServer::Start(const HmiOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  int port = 0;
  if (absl::Status s = rpc::SplitHostPort(options.listen, &impl->host, &port); !s.ok()) return s;
  auto channel = [&](const std::string& target, const std::string& ca) {
    rpc::ChannelOptions co;
    co.target = target;
    co.tls_ca = ca;
    co.server_name = options.peer_server_name;
    return rpc::MakeChannel(co);
  };
  absl::StatusOr<std::shared_ptr<grpc::Channel>> job =
      channel(options.job_target, options.job_tls_ca);
  if (!job.ok())
    return absl::Status(job.status().code(), absl::StrCat("--job: ", job.status().message()));
  impl->job_channel = *job;
  impl->jobs = v1::JobService::NewStub(impl->job_channel);
  if (!options.motion_target.empty()) {
    absl::StatusOr<std::shared_ptr<grpc::Channel>> m =
        channel(options.motion_target, options.motion_tls_ca);
    if (!m.ok())
      return absl::Status(m.status().code(), absl::StrCat("--motion: ", m.status().message()));
    impl->motion_channel = *m;
    impl->motion = v1::MotionService::NewStub(impl->motion_channel);
  }
  if (!options.image_root.empty()) {
    absl::StatusOr<FileRoot> root = FileRoot::Open(options.image_root);
    if (!root.ok()) {
      return absl::Status(root.status().code(),
                          absl::StrCat("--image-root: ", root.status().message()));
    }
    impl->images = *std::move(root);
  }
  if (!options.tls_cert.empty()) {
    for (const std::string* f : {&options.tls_cert, &options.tls_key}) {
      if (::access(f->c_str(), R_OK) != 0) {
        return absl::NotFoundError(absl::StrCat("cannot read ", ClientText(*f)));
      }
    }
    auto ssl =
        std::make_unique<httplib::SSLServer>(options.tls_cert.c_str(), options.tls_key.c_str());
    if (!ssl->is_valid()) {
      return absl::InvalidArgumentError("--tls-cert/--tls-key: not a valid certificate and key");
    }
    impl->http = std::move(ssl);
    impl->tls = true;
  } else {
    impl->http = std::make_unique<httplib::Server>();
  }
  impl->http->new_task_queue = [] { return new httplib::ThreadPool(4); };
  impl->http->set_read_timeout(10, 0);
  impl->http->set_write_timeout(10, 0);
  impl->http->set_payload_max_length(64 << 10);
  impl->http->set_socket_options([](socket_t sock) {
    int yes = 1;
    setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
  });
  impl->Routes();
  impl->port = port == 0 ? impl->http->bind_to_any_port(impl->host)
                         : (impl->http->bind_to_port(impl->host, port) ? port : -1);
  if (impl->port <= 0) {
    return absl::UnavailableError(
        absl::StrCat("cannot listen on ", options.listen, " (address in use or not local?)"));
  }
  Impl* raw = impl.get();
  impl->thread = std::thread([raw] { raw->http->listen_after_bind(); });
  for (int i = 0; i < 5000 && !raw->http->is_running(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return std::unique_ptr<HmiServer>(new HmiServer(std::move(impl)));
}

}  // namespace inkcell::hmi
