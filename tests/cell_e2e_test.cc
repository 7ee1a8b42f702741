// The whole cell as processes (issue 7, "What it must show"): the five daemons on loopback, the
// EtherCAT slave simulator inside the motion service on virtual time (a ball's motion takes
// well under a second of wall time, with the feedback it would have on the wall clock; the
// wall-clock bus over a veth pair is ecat_veth_test's), the SQLite job store in a work dir, the
// simulated camera — and a client that submits generated balls the way a plant's MES would.
//
// - CppClient: 5 balls (paper, 8-panel, 12-panel in turn) → all PASSED with their metrics in
//   the store; one request id sent 100 times (from 4 threads) → one job. Then every daemon's
//   Prometheus endpoint (--metrics-listen) is scraped: the exposition passes an independent
//   parser (python3-prometheus-client, tests/python/metrics_check.py) and the values agree with
//   what happened (calls per method and code, jobs per state, the coverage histogram's sum
//   against the jobs' coverage, executions, cycles, following error per axis).
// - PythonClient: the same flow from a Python client built from the same protos with Debian's
//   python3-grpcio (skipped when /usr/bin/python3 lacks grpc).
// - CrashSafety: a 10-ball run during which inkcell-jobd is killed with SIGKILL 20 times (aimed
//   at seeded random moments inside the scan, plan, execute and inspect stages) and restarted;
//   the client keeps going on the new address and re-sends its CreateJobs. Checked: no job lost
//   or duplicated (after every crash, on the store as the crash left it, and at the end), every
//   store passes PRAGMA integrity_check, no ball executed twice (the motion service's operation
//   records), exactly the balls caught EXECUTING are IN_DOUBT; an operator then resolves them.
//
// Every test prints its timings (per ball and stage) and, for the crash test, where each kill
// landed.
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/cloud_io.h"
#include "common/file_util.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "httplib.h"
#include "inkcell/v1/job.grpc.pb.h"
#include "nlohmann/json.hpp"
#include "services/job/core/job_store.h"
#include "sim/cell/sim_camera.h"
#include "sim/cell/simulated_cell.h"
#include "sim/scan/scan_simulator.h"

namespace inkcell::cell {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// Pen speed on the curves. The recipe's 100 mm/s makes one ball's motion ≈ 29 s; at this speed
// it is 15–29 s and the robot stays within its limits. On virtual time that motion takes
// 0.15–0.3 s of wall time; a ball ≈ 5.5 s, most of it the camera and the inspection.
constexpr double kInkSpeedMmS = 300;
// How long inspection waits for the camera's images (the camera renders within ~2 s).
constexpr double kCameraWaitS = 30;
// The camera: the C++ client's run and the veth ball take the full 1296 x 972 image (the
// camera's own size, half the paper's); the Python client's run and the crash test judge the
// protocol and crash safety, not the images, and take 648 x 486 as the soak does: a quarter of
// the pixels to render and inspect, the same stages and checks (coverage, overflow, verdict).
constexpr int kFullCameraWidth = 1296, kSmallCameraWidth = 648;

double Since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

std::chrono::system_clock::time_point In(double s) {
  return std::chrono::system_clock::now() +
         std::chrono::duration_cast<std::chrono::system_clock::duration>(
             std::chrono::duration<double>(s));
}

bool Resting(v1::JobState s) {
  return s == v1::JOB_STATE_PASSED || s == v1::JOB_STATE_REJECTED || s == v1::JOB_STATE_FAILED ||
         s == v1::JOB_STATE_CANCELLED || s == v1::JOB_STATE_IN_DOUBT;
}

std::string Name(v1::JobState s) {
  const std::string n = v1::JobState_Name(s);
  return absl::StartsWith(n, "JOB_STATE_") ? n.substr(10) : n;
}

std::string SelfDir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string(".") : exe.parent_path().string();
}

std::string RunShell(const std::string& cmd, int* rc) {
  std::string out;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (p == nullptr) {
    *rc = -1;
    return out;
  }
  char buf[4096];
  while (std::fgets(buf, sizeof buf, p)) out += buf;
  const int status = ::pclose(p);
  *rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return out;
}

// The last few warning and error lines of every daemon log in `dir`, cut to a readable width.
void PrintLastComplaints(const fs::path& dir) {
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    std::ifstream in(e.path());
    std::deque<std::string> last;
    for (std::string line; std::getline(in, line);) {
      // --log-format text ("Z warning ") or json ("level":"warning").
      const bool complaint = absl::StrContains(line, "Z warning ") ||
                             absl::StrContains(line, "Z error ") ||
                             absl::StrContains(line, "\"level\":\"warning\"") ||
                             absl::StrContains(line, "\"level\":\"error\"");
      if (!complaint) continue;
      last.push_back(line.substr(0, 400));
      if (last.size() > 6) last.pop_front();
    }
    if (last.empty()) continue;
    std::printf("last warnings of %s:\n", e.path().filename().c_str());
    for (const std::string& l : last) std::printf("  %s\n", l.c_str());
  }
}

// A fresh work dir per test, removed when the test passed (kept with the logs otherwise).
class WorkDir {
 public:
  explicit WorkDir(const std::string& name)
      : path_(fs::path(::testing::TempDir()) /
              absl::StrCat("inkcell-cell-e2e-", ::getpid(), "-", name)) {
    fs::remove_all(path_);
    fs::create_directories(path_ / "balls");
  }
  ~WorkDir() {
    if (::testing::Test::HasFailure()) {
      // CI shows only the end of a failed test's output: the daemons' last warnings and errors
      // go there, so a failure on a machine nobody can log into still says why.
      PrintLastComplaints(path_ / "logs");
      std::printf("work dir kept (logs in %s/logs)\n", path_.c_str());
    } else {
      std::error_code ec;
      fs::remove_all(path_, ec);
    }
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

struct Ball {
  std::string id, scan_path, pattern;
  std::size_t points = 0;
};

// Generated balls on the default cell's holder in random orientations, patterns in turn; each
// written as PLY + the simulator's truth (which the camera renders from).
std::vector<Ball> MakeBalls(const fs::path& dir, int n, std::uint64_t seed,
                            const std::string& prefix) {
  std::vector<Ball> balls;
  for (int i = 0; i < n; ++i) {
    const sim::ScanSimOptions so = sim::CellBallScanOptions(seed, i);
    absl::StatusOr<sim::SimulatedScan> scan = sim::SimulateScan(so);
    EXPECT_TRUE(scan.ok()) << scan.status();
    if (!scan.ok()) return {};
    Ball b;
    b.id = absl::StrCat(prefix, "-", i + 1);
    const std::string p = (dir / b.id).string();
    b.scan_path = p + ".ply";
    b.pattern = std::string(sim::GroovePatternName(so.pattern));
    b.points = scan->cloud.size();
    EXPECT_TRUE(WritePly(b.scan_path, scan->cloud, {}).ok());
    EXPECT_TRUE(WriteFileAtomic(p + ".truth.json", sim::TruthToJson(scan->truth)).ok());
    balls.push_back(b);
  }
  return balls;
}

v1::CreateJobRequest CreateRequest(const Ball& b, const std::string& request_prefix) {
  v1::CreateJobRequest req;
  req.set_request_id(absl::StrCat(request_prefix, b.id));
  req.set_ball_id(b.id);
  req.set_recipe("size5");
  req.set_scan_path(b.scan_path);
  req.set_units(v1::UNITS_MILLIMETRES);
  return req;
}

// The cell and its camera, started for one test.
struct CellRun {
  std::unique_ptr<SimulatedCell> cell;
  std::unique_ptr<SimCamera> camera;
  fs::path workdir;

  std::shared_ptr<grpc::Channel> JobChannel() const {
    return grpc::CreateChannel(cell->job_address(), grpc::InsecureChannelCredentials());
  }
  std::string motion_data() const { return (workdir / "data" / "motion").string(); }
};

// `bus`: "in-memory" (the simulator inside the motion service, virtual time) or "veth" (the
// simulator as a process on a veth pair, the wall clock).
// `camera_width`: the simulated camera's image width, px (height 3/4 of it).
// `station_camera`: a calibrated camera fixed in the cell (each ball judged against its scan's
// grooves); false: the camera placed relative to each ball's own frame, judged from the images.
std::unique_ptr<CellRun> StartCell(const fs::path& workdir, const std::string& bus = "in-memory",
                                   int camera_width = kFullCameraWidth,
                                   bool station_camera = false) {
  absl::StatusOr<CellBinaries> bins = FindCellBinaries(SelfDir());
  EXPECT_TRUE(bins.ok()) << bins.status();
  if (!bins.ok()) return nullptr;
  CellOptions o;
  o.workdir = workdir.string();
  o.bins = *bins;
  o.ink_speed_mm_s = kInkSpeedMmS;
  o.camera_wait_s = kCameraWaitS;
  o.bus = bus;
  o.metrics = true;
  // A calibrated station camera: each ball is judged against its scan's grooves.
  if (station_camera) {
    o.camera_calibration = DefaultStationCamera(camera_width, camera_width * 3 / 4);
  }
  const auto t0 = Clock::now();
  absl::StatusOr<std::unique_ptr<SimulatedCell>> cell = SimulatedCell::Start(o);
  EXPECT_TRUE(cell.ok()) << cell.status();
  if (!cell.ok()) return nullptr;
  auto run = std::make_unique<CellRun>();
  run->cell = *std::move(cell);
  run->workdir = workdir;
  SimCameraOptions co;
  co.dir = run->cell->camera_dir();
  co.motion_data_dir = run->motion_data();
  co.width = camera_width;
  co.height = camera_width * 3 / 4;
  co.calibration = o.camera_calibration;
  co.calibration_error_deg = 0.5;  // the real camera a little off its calibration
  co.calibration_error_mm = 1.5;
  run->camera = std::make_unique<SimCamera>(run->JobChannel(), co);
  run->camera->Start();
  std::printf("cell up in %.1f s; job service %s; bus: %s\n", Since(t0),
              run->cell->job_address().c_str(), run->cell->bus_description().c_str());
  std::fflush(stdout);
  return run;
}

// Polls GetJob until every job rests (or `timeout_s`), printing each state change.
std::map<std::string, v1::Job> FollowJobs(v1::JobService::Stub& stub,
                                          const std::vector<std::string>& job_ids,
                                          double timeout_s) {
  std::map<std::string, v1::Job> last;
  const auto t0 = Clock::now();
  while (Since(t0) < timeout_s) {
    bool all = true;
    for (const std::string& id : job_ids) {
      grpc::ClientContext ctx;
      ctx.set_deadline(In(5));
      v1::GetJobRequest g;
      g.set_job_id(id);
      v1::Job j;
      if (!stub.GetJob(&ctx, g, &j).ok()) {
        all = false;
        continue;
      }
      auto it = last.find(id);
      if (it == last.end() || it->second.state() != j.state()) {
        std::printf("  [%6.1f s] %s %s\n", Since(t0), j.ball_id().c_str(), Name(j.state()).c_str());
        std::fflush(stdout);
      }
      last[id] = j;
      if (!Resting(j.state())) all = false;
    }
    if (all) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  return last;
}

// The motion service's operation records: job id → its operation ids (with their states).
struct Op {
  std::string id, state, reason;
};
std::map<std::string, std::vector<Op>> OpsByJob(const std::string& motion_data) {
  std::map<std::string, std::vector<Op>> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(fs::path(motion_data) / "ops", ec)) {
    // The records (HASH.json), not a temporary copy a killed motion service left beside them.
    if (e.path().extension() != ".json") continue;
    absl::StatusOr<std::string> text = ReadFileToString(e.path().string());
    if (!text.ok()) continue;
    const nlohmann::json j = nlohmann::json::parse(*text, nullptr, false);
    EXPECT_TRUE(j.is_object()) << e.path();
    if (!j.is_object()) continue;
    const std::string op = j.value("operation_id", std::string());
    out[op.substr(0, op.find('/'))].push_back(
        {op, j.value("state", std::string()), j.value("reason", std::string())});
  }
  return out;
}

// Per-stage times of the jobs from their events (in processing order, one robot): a job's scan
// starts when it was created or when the previous job first came to rest, whichever is later;
// its execution ends with the first of EXECUTED, FAILED or IN_DOUBT (the latter includes the
// time the job service was down); inspection runs from EXECUTED to the verdict. "-" = did not
// happen. An IN_DOUBT job resolved later has its inspection after the resolution.
void PrintBallTimes(job::JobStore& store, const std::vector<job::Job>& jobs) {
  std::int64_t prev_end = 0;
  double total = 0;
  int counted = 0;
  std::printf("  %-16s %-9s %6s %6s %6s %6s %7s\n", "ball", "state", "scan", "plan", "exec", "insp",
              "total s");
  for (const job::Job& j : jobs) {
    absl::StatusOr<std::vector<job::JobEvent>> ev = store.Events(j.id, 0, 1000);
    ASSERT_TRUE(ev.ok()) << ev.status();
    std::map<job::JobState, std::int64_t> at;  // first time the job reached each state
    std::int64_t rest = 0, exec_end = 0, verdict = 0;
    for (const job::JobEvent& e : *ev) {
      at.try_emplace(e.to, e.at_ms);
      const bool resting = job::IsTerminal(e.to) || e.to == job::JobState::kInDoubt;
      if (resting && rest == 0) rest = e.at_ms;
      if (exec_end == 0 && at.count(job::JobState::kExecuting) &&
          (e.to == job::JobState::kExecuted || e.to == job::JobState::kFailed ||
           e.to == job::JobState::kInDoubt)) {
        exec_end = e.at_ms;
      }
      if (e.to == job::JobState::kPassed || e.to == job::JobState::kRejected) verdict = e.at_ms;
    }
    const std::int64_t start = std::max(j.created_ms, prev_end);
    auto span = [](std::int64_t a, std::int64_t b) {
      return a > 0 && b > 0 ? absl::StrFormat("%6.2f", (b - a) / 1000.0) : std::string("     -");
    };
    auto when = [&](job::JobState s) { return at.count(s) ? at[s] : std::int64_t{0}; };
    std::printf("  %-16s %-9s %s %s %s %s %s\n", j.ball_id.c_str(), job::JobStateName(j.state),
                span(start, when(job::JobState::kScanned)).c_str(),
                span(when(job::JobState::kScanned), when(job::JobState::kPlanned)).c_str(),
                span(when(job::JobState::kExecuting), exec_end).c_str(),
                span(when(job::JobState::kExecuted), verdict).c_str(), span(start, rest).c_str());
    if (rest > 0) {
      total += (rest - start) / 1000.0;
      ++counted;
      prev_end = std::max(prev_end, rest);
    }
  }
  std::printf("  mean %.2f s per ball (to its first rest)\n", counted ? total / counted : 0.0);
}

// GET http://ADDRESS/metrics ("" when it fails).
std::string ScrapeMetrics(const std::string& address) {
  const std::size_t colon = address.rfind(':');
  httplib::Client client(address.substr(0, colon), std::stoi(address.substr(colon + 1)));
  client.set_read_timeout(10, 0);
  auto res = client.Get("/metrics");
  EXPECT_TRUE(res) << address;
  if (!res) return "";
  EXPECT_EQ(res->status, 200);
  EXPECT_EQ(res->get_header_value("Content-Type"), "text/plain; version=0.0.4; charset=utf-8");
  return res->body;
}

// The value of one series (`name{labels}` exactly as rendered), NaN when absent.
double MetricValue(const std::string& text, const std::string& series) {
  const std::string key = "\n" + series + " ";
  const std::size_t at = ("\n" + text).find(key);
  if (at == std::string::npos) return std::nan("");
  return std::stod(text.substr(at + key.size() - 1));
}

// Scrapes every daemon after a happy run of `jobs` (all PASSED) made by `create_calls` CreateJob
// calls, checks the exposition with the independent parser and the values against the run.
void CheckMetricsAfterHappyRun(const CellRun& run, const std::map<std::string, v1::Job>& jobs,
                               int create_calls) {
  const auto& addresses = run.cell->metrics_addresses();
  ASSERT_EQ(addresses.size(), 5u);
  std::map<std::string, std::string> text;
  std::string files;
  for (const auto& [name, address] : addresses) {
    ASSERT_FALSE(address.empty()) << name;
    text[name] = ScrapeMetrics(address);
    const std::string file = (run.workdir / (name + ".prom")).string();
    ASSERT_TRUE(WriteFileAtomic(file, text[name]).ok());
    absl::StrAppend(&files, " ", file);
    // Every daemon: the pool and the call metrics.
    EXPECT_GE(MetricValue(text[name], "inkcell_pool_capacity{kind=\"threads\"}"), 1) << name;
    EXPECT_EQ(MetricValue(text[name], "inkcell_pool_stuck"), 0) << name;
    EXPECT_NE(text[name].find("# TYPE inkcell_grpc_server_handling_seconds histogram\n"),
              std::string::npos)
        << name;
  }
  int rc = 0;
  const std::string parsed =
      RunShell(absl::StrCat("/usr/bin/python3 ", INKCELL_SOURCE_DIR,
                            "/tests/python/metrics_check.py", files, " 2>&1"),
               &rc);
  EXPECT_EQ(rc, 0) << parsed;
  for (absl::string_view line : absl::StrSplit(parsed, '\n', absl::SkipEmpty())) {
    const nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
    if (j.is_object()) {
      std::printf("  metrics %s: %d families, %d samples, parsed by prometheus_client\n",
                  fs::path(j.value("file", "")).stem().c_str(), j.value("families", 0),
                  j.value("samples", 0));
    }
  }

  // What the values must say follows from the jobs as they ended.
  const int n = static_cast<int>(jobs.size());
  int passed = 0, inspected = 0;
  for (const auto& [id, j] : jobs) {
    passed += j.state() == v1::JOB_STATE_PASSED;
    inspected += j.state() == v1::JOB_STATE_PASSED || j.state() == v1::JOB_STATE_REJECTED;
  }
  const std::string job = text["inkcell-jobd"];
  EXPECT_EQ(MetricValue(job,
                        "inkcell_grpc_server_handled_total{grpc_service=\"inkcell.v1."
                        "JobService\",grpc_method=\"CreateJob\",grpc_type=\"unary\","
                        "grpc_code=\"OK\"}"),
            create_calls);
  EXPECT_EQ(MetricValue(job,
                        "inkcell_grpc_server_handling_seconds_count{grpc_service=\"inkcell."
                        "v1.JobService\",grpc_method=\"CreateJob\",grpc_code=\"OK\"}"),
            create_calls);
  EXPECT_EQ(MetricValue(job, "inkcell_jobs{state=\"PASSED\"}"), passed);
  EXPECT_EQ(MetricValue(job, "inkcell_jobs{state=\"IN_DOUBT\"}"), 0);
  EXPECT_EQ(MetricValue(job, "inkcell_job_balls_finished_total{result=\"PASSED\"}"), passed);
  EXPECT_EQ(MetricValue(job, "inkcell_job_transitions_total{to=\"EXECUTING\"}"), n);
  EXPECT_EQ(MetricValue(job, "inkcell_job_balls_per_hour"), inspected);
  double coverage = 0, overflow = 0;
  for (const auto& [id, j] : jobs) {
    if (j.state() != v1::JOB_STATE_PASSED && j.state() != v1::JOB_STATE_REJECTED) continue;
    coverage += j.metrics().coverage();
    overflow += j.metrics().overflow_of_ink();
  }
  EXPECT_EQ(MetricValue(job, "inkcell_job_coverage_ratio_count{recipe=\"size5\"}"), inspected);
  EXPECT_NEAR(MetricValue(job, "inkcell_job_coverage_ratio_sum{recipe=\"size5\"}"), coverage, 1e-9);
  EXPECT_NEAR(MetricValue(job, "inkcell_job_overflow_ratio_sum{recipe=\"size5\"}"), overflow, 1e-9);
  // The stage services saw one call per ball (no stage failed and was retried); inspection
  // answered OK for the balls that got a verdict.
  const struct {
    const char* daemon;
    const char* series;
  } stage_calls[] = {
      {"inkcell-scand",
       "grpc_service=\"inkcell.v1.ScanService\",grpc_method=\"ProcessScan\",grpc_type=\"unary\""},
      {"inkcell-pland",
       "grpc_service=\"inkcell.v1.PlanningService\",grpc_method=\"PlanPath\",grpc_type=\"unary\""},
      {"inkcell-motiond-sim",
       "grpc_service=\"inkcell.v1.MotionService\",grpc_method=\"Execute\",grpc_type=\"server_"
       "stream\""},
      {"inkcell-inspectd",
       "grpc_service=\"inkcell.v1.InspectionService\",grpc_method=\"Inspect\",grpc_type=\"unary\""},
  };
  for (const auto& c : stage_calls) {
    EXPECT_EQ(MetricValue(text[c.daemon], absl::StrCat("inkcell_grpc_server_handled_total{",
                                                       c.series, ",grpc_code=\"OK\"}")),
              std::string(c.daemon) == "inkcell-inspectd" ? inspected : n)
        << c.daemon;
  }
  const std::string motion = text["inkcell-motiond-sim"];
  EXPECT_EQ(MetricValue(motion, "inkcell_motion_executions_total{result=\"completed\"}"), n);
  EXPECT_EQ(MetricValue(motion, "inkcell_motion_wkc_errors_total"), 0);
  EXPECT_EQ(MetricValue(motion, "inkcell_motion_lost_frames_total"), 0);
  const double cycles = MetricValue(motion, "inkcell_motion_cycles_total");
  EXPECT_GT(cycles, 1000 * n);  // ≥ 1 s of motion per ball at 1 ms
  // One jitter observation per cycle period (wake-ups - 1 per execution).
  EXPECT_EQ(MetricValue(motion, "inkcell_motion_cycle_jitter_seconds_count"), cycles - n);
  for (int axis = 1; axis <= 7; ++axis) {
    const std::string a = absl::StrCat("{axis=\"q", axis, "\"}");
    EXPECT_EQ(MetricValue(motion, "inkcell_motion_following_error_radians_count" + a), n) << a;
    const double last = MetricValue(motion, "inkcell_motion_last_following_error_radians" + a);
    EXPECT_GE(last, 0) << a;
    EXPECT_LT(last, 0.03) << a;  // within the following-error window, or the run had stopped
  }
}

// The master's stop text when its cycle thread woke later than its overrun limit.
constexpr char kHostStall[] = "cycle thread woke ";

// Checks the finished store of a happy run: `balls` jobs, all PASSED, with their metrics and
// artifacts; prints the per-ball numbers. `stalled`: balls whose execution the master's own
// watchdog stopped because the host did not run its cycle thread (see the veth test); they must be
// FAILED for exactly that and are not counted as happy.
// `station_camera`: the run's camera was the calibrated station camera, so every ball must have
// been judged against its scan's grooves.
void CheckStoreAfterHappyRun(const std::string& store_path, const std::vector<Ball>& balls,
                             const std::set<std::string>& stalled = {},
                             bool station_camera = false) {
  absl::StatusOr<std::unique_ptr<job::JobStore>> store = job::OpenSqliteJobStore(store_path, {});
  ASSERT_TRUE(store.ok()) << store.status();
  job::JobFilter f;
  f.page_size = 1000;
  absl::StatusOr<job::JobPage> page = (*store)->ListJobs(f);
  ASSERT_TRUE(page.ok()) << page.status();
  ASSERT_EQ(page->jobs.size(), balls.size());
  std::set<std::string> ids;
  std::printf("  %-22s %-9s %8s %6s %8s %9s %9s\n", "ball", "pattern", "fit mm", "curves",
              "cycle s", "coverage", "overflow");
  for (std::size_t i = 0; i < page->jobs.size(); ++i) {
    const job::Job& j = page->jobs[i];
    ids.insert(j.ball_id);
    if (stalled.count(j.ball_id)) {
      EXPECT_EQ(j.state, job::JobState::kFailed) << j.ball_id;
      EXPECT_TRUE(absl::StrContains(j.reason, kHostStall)) << j.ball_id << ": " << j.reason;
      continue;
    }
    EXPECT_EQ(j.state, job::JobState::kPassed) << j.ball_id << ": " << j.reason;
    const nlohmann::json m = nlohmann::json::parse(j.metrics_json, nullptr, false);
    ASSERT_TRUE(m.is_object()) << j.metrics_json;
    const double coverage = m.value("coverage", -1.0), overflow = m.value("overflow_of_ink", 1.0);
    const double fit = m.value("fit_rms_mm", 0.0), cycle = m.value("cycle_time_s", 0.0);
    const int curves = m.value("curves", 0);
    EXPECT_GE(coverage, 0.95) << j.ball_id;
    EXPECT_LE(overflow, 0.05) << j.ball_id;
    EXPECT_GT(fit, 0) << j.ball_id;
    EXPECT_GE(curves, 3) << j.ball_id;
    EXPECT_GT(cycle, 0) << j.ball_id;
    EXPECT_TRUE(m.value("pass", false)) << j.ball_id;
    // Judged against the scan's grooves through the calibrated camera, not the image alone, and
    // held to the simulated camera's truth of the pair (the fixed camera sees some balls'
    // grooves mostly near the limb, where the coverage reads up to 2.8 pp low).
    EXPECT_EQ(m.value("grooves_from", std::string()), station_camera ? "scan" : "image")
        << j.ball_id;
    absl::StatusOr<std::string> truth_text = ReadFileToString(
        (fs::path(store_path).parent_path() / "camera" / j.ball_id / "truth.json").string());
    ASSERT_TRUE(truth_text.ok()) << truth_text.status();
    const nlohmann::json truth = nlohmann::json::parse(*truth_text, nullptr, false);
    EXPECT_NEAR(coverage, truth.value("coverage", -1.0), 0.03) << j.ball_id;
    EXPECT_NEAR(overflow, truth.value("overflow_of_ink", -1.0), 0.01) << j.ball_id;
    std::printf(
        "  %-22s truth: coverage %.2f %%, overflow %.2f %%; pose corrected %.2f deg, "
        "%.1f mm\n",
        j.ball_id.c_str(), 100 * truth.value("coverage", -1.0),
        100 * truth.value("overflow_of_ink", -1.0), m.value("groove_fit_deg", -1.0),
        m.value("groove_fit_mm", -1.0));
    for (const char* kind :
         {"scan", "plan", "trajectory", "groove_model", "execution", "inspection"}) {
      EXPECT_TRUE((*store)->GetArtifact(j.id, kind).ok()) << j.ball_id << " has no " << kind;
    }
    const std::string pattern = i < balls.size() ? balls[i].pattern : "?";
    std::printf("  %-22s %-9s %8.3f %6d %8.1f %8.2f%% %8.2f%%\n", j.ball_id.c_str(),
                pattern.c_str(), fit, curves, cycle, 100 * coverage, 100 * overflow);
  }
  EXPECT_EQ(ids.size(), balls.size()) << "a ball has more than one job";
  PrintBallTimes(**store, page->jobs);
}

// PRAGMA integrity_check and the jobs (id, request id, ball, state; in creation order) of a
// store as it is on disk, opened read-only.
struct StoreSnapshot {
  std::string integrity;
  struct Row {
    std::string id, request_id, ball_id, state, reason;
  };
  std::vector<Row> jobs;
  std::map<std::string, int> created_audit;  // job id → audit records of its creation
};
StoreSnapshot ReadStoreReadOnly(const std::string& path) {
  StoreSnapshot snap;
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
    snap.integrity = absl::StrCat("open: ", db ? sqlite3_errmsg(db) : "out of memory");
    sqlite3_close(db);
    return snap;
  }
  sqlite3_busy_timeout(db, 5000);
  auto query = [&](const char* sql, auto&& row) {
    sqlite3_stmt* st = nullptr;
    if (sqlite3_prepare_v2(db, sql, -1, &st, nullptr) != SQLITE_OK) {
      snap.integrity = absl::StrCat(sql, ": ", sqlite3_errmsg(db));
      return;
    }
    while (sqlite3_step(st) == SQLITE_ROW) row(st);
    sqlite3_finalize(st);
  };
  auto text = [](sqlite3_stmt* st, int c) {
    const unsigned char* t = sqlite3_column_text(st, c);
    return t ? std::string(reinterpret_cast<const char*>(t)) : std::string();
  };
  std::vector<std::string> check;
  query("PRAGMA integrity_check", [&](sqlite3_stmt* st) { check.push_back(text(st, 0)); });
  if (snap.integrity.empty()) snap.integrity = absl::StrJoin(check, "; ");
  query("SELECT id, request_id, ball_id, state, reason FROM jobs ORDER BY n",
        [&](sqlite3_stmt* st) {
          snap.jobs.push_back({text(st, 0), text(st, 1), text(st, 2), text(st, 3), text(st, 4)});
        });
  // The records written with a job's creation (a replayed request has one of its own that
  // says nothing changed).
  query(
      "SELECT target, COUNT(*) FROM audit WHERE method = 'CreateJob' AND code = 'OK' "
      "AND message LIKE 'created for ball %' GROUP BY target",
      [&](sqlite3_stmt* st) { snap.created_audit[text(st, 0)] = sqlite3_column_int(st, 1); });
  sqlite3_close(db);
  return snap;
}

// ---------------------------------------------------------------------------------------------

TEST(CellE2eTest, CppClientFiveBallsPassWithMetricsInTheStore) {
  const auto t0 = Clock::now();
  WorkDir w("cpp");
  const std::vector<Ball> balls = MakeBalls(w.path() / "balls", 5, 1, "cpp-ball");
  ASSERT_EQ(balls.size(), 5u);
  std::unique_ptr<CellRun> run =
      StartCell(w.path(), "in-memory", kFullCameraWidth, /*station_camera=*/true);
  ASSERT_NE(run, nullptr);
  auto stub = v1::JobService::NewStub(run->JobChannel());

  std::vector<std::string> job_ids;
  for (const Ball& b : balls) {
    grpc::ClientContext ctx;
    ctx.set_deadline(In(10));
    v1::CreateJobResponse resp;
    const grpc::Status s = stub->CreateJob(&ctx, CreateRequest(b, "cpp-"), &resp);
    ASSERT_TRUE(s.ok()) << s.error_message();
    EXPECT_TRUE(resp.created());
    job_ids.push_back(resp.job().job_id());
    std::printf("  submitted %s (%s, %zu points) as %s\n", b.id.c_str(), b.pattern.c_str(),
                b.points, resp.job().job_id().c_str());
  }

  // The first ball's request id 100 times more, from 4 threads at once, while the cell works:
  // the same job every time, never a new one.
  std::atomic<int> same{0}, created{0}, errors{0};
  {
    std::vector<std::thread> threads;
    for (int t = 0; t < 4; ++t) {
      threads.emplace_back([&] {
        auto s2 = v1::JobService::NewStub(run->JobChannel());
        for (int i = 0; i < 25; ++i) {
          grpc::ClientContext ctx;
          ctx.set_deadline(In(10));
          v1::CreateJobResponse resp;
          if (!s2->CreateJob(&ctx, CreateRequest(balls[0], "cpp-"), &resp).ok()) {
            ++errors;
            continue;
          }
          if (resp.job().job_id() == job_ids[0]) ++same;
          if (resp.created()) ++created;
        }
      });
    }
    for (std::thread& t : threads) t.join();
  }
  EXPECT_EQ(same.load(), 100);
  EXPECT_EQ(created.load(), 0);
  EXPECT_EQ(errors.load(), 0);
  std::printf("  request id %s sent 100 more times: %d × the same job, %d created\n",
              ("cpp-" + balls[0].id).c_str(), same.load(), created.load());

  const std::map<std::string, v1::Job> last = FollowJobs(*stub, job_ids, 600);
  for (const std::string& id : job_ids) {
    ASSERT_TRUE(last.count(id)) << id;
    const v1::Job& j = last.at(id);
    EXPECT_EQ(j.state(), v1::JOB_STATE_PASSED) << j.ball_id() << ": " << j.reason();
    EXPECT_GE(j.metrics().coverage(), 0.95);
    EXPECT_LE(j.metrics().overflow_of_ink(), 0.05);
    EXPECT_FALSE(j.overlay_png_path().empty());
    EXPECT_TRUE(fs::exists(j.overlay_png_path())) << j.overlay_png_path();
  }
  {
    grpc::ClientContext ctx;
    ctx.set_deadline(In(10));
    v1::ListJobsRequest req;
    req.set_page_size(1000);
    v1::ListJobsResponse resp;
    ASSERT_TRUE(stub->ListJobs(&ctx, req, &resp).ok());
    EXPECT_EQ(resp.jobs_size(), 5) << "the 100 replays made a job";
  }
  EXPECT_TRUE(run->camera->last_error().ok()) << run->camera->last_error();
  CheckMetricsAfterHappyRun(*run, last, 105);
  // Every ball executed exactly once.
  const auto ops = OpsByJob(run->motion_data());
  for (const std::string& id : job_ids) {
    EXPECT_EQ(ops.count(id) ? ops.at(id).size() : 0u, 1u) << id;
  }
  const std::string store_path = run->cell->store_path();
  run.reset();  // stops the cell: the store is ours now
  CheckStoreAfterHappyRun(store_path, balls, {}, /*station_camera=*/true);
  std::printf("CppClient: %.1f s\n", Since(t0));
}

// One ball on the wall clock, as a real bus runs: the slave simulator as its own process on a
// veth pair, the motion service's master on a raw socket (its cycle on CLOCK_MONOTONIC). Its own
// CTest entry (cell_veth_test, label wall-clock, with --gtest_also_run_disabled_tests), so
// cell_e2e_test stays on virtual time. Skips without root or iproute2.
TEST(CellVethTest, DISABLED_OneBallPassesOnTheWallClockOverVeth) {
  int rc = 0;
  RunShell("command -v ip", &rc);
  if (::geteuid() != 0 || rc != 0) GTEST_SKIP() << "a veth pair needs root and iproute2 (ip)";
  const auto t0 = Clock::now();
  WorkDir w("veth");
  // A spare ball: a virtual machine can leave the master's cycle thread unscheduled for longer
  // than its overrun limit (50 ms; a probe at the same priority saw 10-13 ms stalls at load 12
  // here, CI once 100 ms). The master then stops the ball, as it must. That stop is checked, and
  // the spare ball is run; any other failure, or a second stall, fails the test.
  const std::vector<Ball> balls = MakeBalls(w.path() / "balls", 2, 1, "veth-ball");
  ASSERT_EQ(balls.size(), 2u);
  std::unique_ptr<CellRun> run = StartCell(w.path(), "veth");
  ASSERT_NE(run, nullptr);
  EXPECT_EQ(run->cell->bus_description().rfind("veth pair ", 0), 0u)
      << run->cell->bus_description();
  auto stub = v1::JobService::NewStub(run->JobChannel());
  std::set<std::string> stalled;
  std::vector<Ball> ran;
  for (const Ball& ball : balls) {
    grpc::ClientContext ctx;
    ctx.set_deadline(In(10));
    v1::CreateJobResponse resp;
    const grpc::Status s = stub->CreateJob(&ctx, CreateRequest(ball, "veth-"), &resp);
    ASSERT_TRUE(s.ok()) << s.error_message();
    ran.push_back(ball);
    const std::string id = resp.job().job_id();
    const std::map<std::string, v1::Job> last = FollowJobs(*stub, {id}, 300);
    ASSERT_TRUE(last.count(id));
    const v1::Job& job = last.at(id);
    const auto ops = OpsByJob(run->motion_data());
    EXPECT_EQ(ops.count(id) ? ops.at(id).size() : 0u, 1u);
    if (job.state() == v1::JOB_STATE_FAILED && absl::StrContains(job.reason(), kHostStall) &&
        stalled.empty()) {
      std::printf("the host stalled the master (%s): the ball failed safely; the spare ball runs\n",
                  job.reason().c_str());
      stalled.insert(ball.id);
      continue;
    }
    EXPECT_EQ(job.state(), v1::JOB_STATE_PASSED) << job.reason();
    break;
  }
  const std::string store_path = run->cell->store_path();
  run.reset();
  CheckStoreAfterHappyRun(store_path, ran, stalled);
  std::printf("Veth: %.1f s\n", Since(t0));
}

TEST(CellE2eTest, PythonClientFiveBallsPass) {
  const auto t0 = Clock::now();
  int rc = 0;
  RunShell("/usr/bin/python3 -c 'import grpc, grpc_tools.protoc' 2>/dev/null", &rc);
  if (rc != 0) {
    GTEST_SKIP() << "/usr/bin/python3 has no grpc / grpc_tools (install python3-grpcio and "
                    "python3-grpc-tools)";
  }
  WorkDir w("python");
  const std::string gen = RunShell(absl::StrCat(INKCELL_SOURCE_DIR, "/tools/gen_python_protos.sh ",
                                                w.path().string(), "/py 2>&1"),
                                   &rc);
  ASSERT_EQ(rc, 0) << gen;
  const std::vector<Ball> balls = MakeBalls(w.path() / "balls", 5, 2, "py-ball");
  ASSERT_EQ(balls.size(), 5u);
  std::unique_ptr<CellRun> run = StartCell(w.path(), "in-memory", kSmallCameraWidth);
  ASSERT_NE(run, nullptr);

  std::string cmd = absl::StrCat("PYTHONPATH=", w.path().string(), "/py /usr/bin/python3 -u ",
                                 INKCELL_SOURCE_DIR, "/tests/python/cell_client.py --target ",
                                 run->cell->job_address(), " --timeout-s 600");
  for (const Ball& b : balls) absl::StrAppend(&cmd, " --ball ", b.id, "=", b.scan_path);
  const std::string out = RunShell(cmd + " 2>&1", &rc);
  std::printf("%s", out.c_str());
  ASSERT_EQ(rc, 0) << out;
  const std::size_t end = out.find_last_not_of('\n');
  const std::size_t begin = out.rfind('\n', end);
  const nlohmann::json j =
      nlohmann::json::parse(out.substr(begin == std::string::npos ? 0 : begin + 1), nullptr, false);
  ASSERT_TRUE(j.is_object()) << out;
  ASSERT_EQ(j["jobs"].size(), 5u);
  for (const nlohmann::json& job : j["jobs"]) {
    EXPECT_EQ(job["state"], "JOB_STATE_PASSED") << job.dump();
    EXPECT_GE(job["coverage"].get<double>(), 0.95) << job.dump();
    EXPECT_LE(job["overflow_of_ink"].get<double>(), 0.05) << job.dump();
  }
  EXPECT_EQ(j["replays_same_job"], true);
  EXPECT_EQ(j["listed"], 5);
  const std::vector<std::string> want = {
      "JOB_STATE_REGISTERED", "JOB_STATE_SCANNED",   "JOB_STATE_PLANNED", "JOB_STATE_EXECUTING",
      "JOB_STATE_EXECUTED",   "JOB_STATE_INSPECTED", "JOB_STATE_PASSED"};
  EXPECT_EQ(j["watch_states"].get<std::vector<std::string>>(), want);
  EXPECT_EQ(j["error_code"], "INVALID_ARGUMENT");
  EXPECT_TRUE(run->camera->last_error().ok()) << run->camera->last_error();
  const std::string store_path = run->cell->store_path();
  run.reset();
  CheckStoreAfterHappyRun(store_path, balls);
  std::printf("PythonClient: %.1f s\n", Since(t0));
}

// ---------------------------------------------------------------------------------------------

// Where a kill is aimed: the stage the cell's current job is in (one robot: the oldest job that
// is not at rest is the one being worked on, and its stored state names its stage).
enum class Aim { kScan, kPlan, kExecute, kInspect };
const char* AimName(Aim a) {
  switch (a) {
    case Aim::kScan:
      return "scan";
    case Aim::kPlan:
      return "plan";
    case Aim::kExecute:
      return "execute";
    case Aim::kInspect:
      return "inspect";
  }
  return "?";
}
bool InStage(Aim a, v1::JobState s) {
  switch (a) {
    case Aim::kScan:
      return s == v1::JOB_STATE_REGISTERED;
    case Aim::kPlan:
      return s == v1::JOB_STATE_SCANNED;
    case Aim::kExecute:
      return s == v1::JOB_STATE_EXECUTING;
    case Aim::kInspect:
      return s == v1::JOB_STATE_EXECUTED;
  }
  return false;
}
// The stage a stored state means for the current job.
std::string StageOf(const std::string& state) {
  if (state == "REGISTERED") return "scan";
  if (state == "SCANNED") return "plan";
  if (state == "PLANNED") return "execute (not moving yet)";
  if (state == "EXECUTING") return "execute";
  if (state == "EXECUTED" || state == "INSPECTED") return "inspect";
  return "idle";
}
bool StoredResting(const std::string& s) {
  return s == "PASSED" || s == "REJECTED" || s == "FAILED" || s == "CANCELLED" || s == "IN_DOUBT";
}

// The MES side of the crash test, on its own thread: submits the balls (at most 3 waiting at a
// time), follows them with GetJob, and on every new job-service address re-sends the CreateJob
// of every ball it has submitted. Every failed call is retried.
class MesClient {
 public:
  MesClient(std::vector<Ball> balls, std::string address)
      : balls_(std::move(balls)), address_(std::move(address)) {}
  ~MesClient() { Stop(); }

  void Start() {
    thread_ = std::thread([this] { Run(); });
  }
  void Stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  void SetAddress(const std::string& a) {
    std::lock_guard<std::mutex> l(mu_);
    address_ = a;
  }
  // All balls submitted and at rest (as last seen).
  bool Done() const { return done_.load(); }

  // Ball → job id, as the job service acknowledged them (a copy; any time).
  std::map<std::string, std::string> Acknowledged() const {
    std::lock_guard<std::mutex> l(ack_mu_);
    return job_ids_;
  }
  // After Stop().
  int create_calls = 0, create_failures = 0, resends = 0, resend_mismatches = 0, get_failures = 0;
  int addresses_seen = 0;
  std::vector<std::string> errors;

 private:
  void Run() {
    std::string current;
    std::unique_ptr<v1::JobService::Stub> stub;
    std::map<std::string, v1::JobState> state;  // ball → last seen
    std::size_t next = 0;
    const auto t0 = Clock::now();
    while (!stop_) {
      std::string a;
      {
        std::lock_guard<std::mutex> l(mu_);
        a = address_;
      }
      if (a != current) {
        current = a;
        ++addresses_seen;
        stub = v1::JobService::NewStub(
            grpc::CreateChannel(current, grpc::InsecureChannelCredentials()));
        pending_resend_ = true;
      }
      if (pending_resend_) {
        // Idempotency across crashes: every ball submitted so far, again, same request id.
        bool all = true;
        for (const auto& [ball, job] : job_ids_) {
          const Ball& b = *std::find_if(balls_.begin(), balls_.end(),
                                        [&](const Ball& x) { return x.id == ball; });
          v1::CreateJobResponse resp;
          if (!Create(*stub, b, &resp)) {
            all = false;
            break;
          }
          ++resends;
          if (resp.job().job_id() != job || resp.created()) {
            ++resend_mismatches;
            errors.push_back(absl::StrCat("re-sent CreateJob of ", ball, " gave job ",
                                          resp.job().job_id(), " (created=", resp.created(),
                                          "), first answer was ", job));
          }
        }
        if (all) pending_resend_ = false;
      }
      int waiting = 0;
      for (const auto& [ball, s] : state) waiting += Resting(s) ? 0 : 1;
      if (next < balls_.size() && waiting < 3) {
        v1::CreateJobResponse resp;
        if (Create(*stub, balls_[next], &resp)) {
          {
            std::lock_guard<std::mutex> l(ack_mu_);
            job_ids_[balls_[next].id] = resp.job().job_id();
          }
          state[balls_[next].id] = resp.job().state();
          std::printf("  [%6.1f s] MES: submitted %s as %s (created=%d)\n", Since(t0),
                      balls_[next].id.c_str(), resp.job().job_id().c_str(), resp.created());
          std::fflush(stdout);
          ++next;
        }
      }
      bool all_resting = next == balls_.size();
      for (const auto& [ball, job] : job_ids_) {
        grpc::ClientContext ctx;
        ctx.set_deadline(In(2));
        v1::GetJobRequest g;
        g.set_job_id(job);
        v1::Job j;
        if (!stub->GetJob(&ctx, g, &j).ok()) {
          ++get_failures;
          all_resting = false;
          break;  // the job service is probably down: next round
        }
        if (state[ball] != j.state()) {
          std::printf("  [%6.1f s] MES: %s %s\n", Since(t0), ball.c_str(), Name(j.state()).c_str());
          std::fflush(stdout);
        }
        state[ball] = j.state();
        if (!Resting(j.state())) all_resting = false;
      }
      done_ = all_resting;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  }

  bool Create(v1::JobService::Stub& stub, const Ball& b, v1::CreateJobResponse* resp) {
    grpc::ClientContext ctx;
    ctx.set_deadline(In(2));
    ++create_calls;
    const grpc::Status s = stub.CreateJob(&ctx, CreateRequest(b, "mes-"), resp);
    if (!s.ok()) ++create_failures;
    return s.ok();
  }

  std::vector<Ball> balls_;
  std::mutex mu_;
  std::string address_;
  std::atomic<bool> stop_{false}, done_{false};
  bool pending_resend_ = false;
  mutable std::mutex ack_mu_;
  std::map<std::string, std::string> job_ids_;  // written by the thread only, under ack_mu_
  std::thread thread_;
};

// How far into its stage a kill comes, for a seeded u in [0, 1).
double DelayInto(Aim a, double u) {
  switch (a) {
    case Aim::kScan:
      return 0.05 * u;
    case Aim::kPlan:
      return 0.4 * u;
    case Aim::kExecute:
      return 0.12 * u;  // planning the trajectory, the move to the start, then inking
    case Aim::kInspect:
      return 2.0 * u;
  }
  return 0;
}

struct Kill {
  Aim aim;
  double u = 0;  // seeded; the delay into the stage is DelayInto(aim, u)
  bool re_aimed = false;
  double delay_s = 0;
  double at_s = 0;               // since the run began
  std::string job, ball, state;  // the current job and its stored state, as the crash left it
  double restart_s = 0;          // how long the restart took
};

TEST(CellCrashTest, KillJobServiceTwentyTimesDuringTwelveBalls) {
  const auto t0 = Clock::now();
  constexpr int kBalls = 12, kKills = 20;
  WorkDir w("crash");
  const std::vector<Ball> balls = MakeBalls(w.path() / "balls", kBalls, 3, "crash-ball");
  ASSERT_EQ(balls.size(), static_cast<std::size_t>(kBalls));
  std::unique_ptr<CellRun> run = StartCell(w.path(), "in-memory", kSmallCameraWidth);
  ASSERT_NE(run, nullptr);

  // The kills, aimed at the stage the current job is in, each after a seeded random delay into
  // it (stage times here: scan ≈ 0.2 s, plan ≈ 0.9 s, execution 0.15–0.3 s — 20–35 s of motion
  // on virtual time, the trajectory's planning included — inspection ≈ 2–4 s at 648 × 486).
  // Per job: scan, plan, then execution (the job ends IN_DOUBT) or inspection (it goes on to
  // PASSED); about 8 jobs take the 20 kills, the rest run undisturbed (the cell pipelines, so a
  // kill aimed at a stage often lands in a later one; with 10 balls, faster inspection and park
  // moves let the run end after 17-18 kills). Execution kills dominate:
  // they are what must never ink twice, and they keep the run short.
  const Aim S = Aim::kScan, P = Aim::kPlan, E = Aim::kExecute, I = Aim::kInspect;
  const std::vector<Aim> aims = {S, P, E, S, P, I, S, P, E, S, P, E, S, P, I, S, P, E, E, E};
  static_assert(kKills == 20);
  std::mt19937 rng(20250607);
  std::vector<Kill> kills;
  for (int i = 0; i < kKills; ++i) {
    Kill k;
    k.aim = aims[i];
    k.u = std::uniform_real_distribution<>(0, 1)(rng);
    kills.push_back(k);
  }

  MesClient mes(balls, run->cell->job_address());
  mes.Start();
  std::set<std::string> seen_at_a_kill;       // jobs in the store at some crash
  std::set<std::string> executing_at_a_kill;  // jobs the crash left EXECUTING
  std::vector<std::string> integrity_errors, lost, duplicated, audit_mismatch;
  auto watch = v1::JobService::NewStub(run->JobChannel());
  std::size_t k = 0;
  const double kRunTimeoutS = 600;
  while (k < kills.size() && Since(t0) < kRunTimeoutS && !mes.Done()) {
    // Wait until the current job is in the aimed stage.
    grpc::ClientContext ctx;
    ctx.set_deadline(In(2));
    v1::ListJobsRequest req;
    req.set_page_size(1000);
    v1::ListJobsResponse resp;
    if (!watch->ListJobs(&ctx, req, &resp).ok()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      continue;
    }
    // The job service pipelines (several balls between scan and inspection at once): aim at
    // any unfinished job in the aimed stage, else the oldest unfinished one.
    Kill& kill = kills[k];
    const v1::Job* current = nullptr;
    const v1::Job* in_aimed_stage = nullptr;
    int unfinished = 0;
    for (const v1::Job& j : resp.jobs()) {
      if (Resting(j.state())) continue;
      if (current == nullptr) current = &j;
      if (in_aimed_stage == nullptr && InStage(kill.aim, j.state())) in_aimed_stage = &j;
      ++unfinished;
    }
    if (in_aimed_stage != nullptr) current = in_aimed_stage;
    if (current != nullptr && unfinished == 1 && resp.jobs_size() == kBalls &&
        kills.size() - k > 1) {
      // The last ball, and more kills to come (balls the motion service failed on its own
      // — a loaded machine — went faster than planned): keep it alive, aim at the stages a
      // restart repeats (plan before its execution, inspection after).
      const v1::JobState st = current->state();
      const Aim keep = st == v1::JOB_STATE_REGISTERED || st == v1::JOB_STATE_SCANNED ||
                               st == v1::JOB_STATE_PLANNED
                           ? Aim::kPlan
                           : Aim::kInspect;
      kill.re_aimed = kill.re_aimed || keep != kill.aim;
      kill.aim = keep;
    }
    if (current == nullptr || !InStage(kill.aim, current->state())) {
      std::this_thread::sleep_for(std::chrono::milliseconds(15));
      continue;
    }
    kill.delay_s = DelayInto(kill.aim, kill.u);
    std::this_thread::sleep_for(std::chrono::duration<double>(kill.delay_s));
    run->cell->KillJobService();
    kill.at_s = Since(t0);
    // The store exactly as the crash left it.
    const StoreSnapshot snap = ReadStoreReadOnly(run->cell->store_path());
    if (snap.integrity != "ok") integrity_errors.push_back(snap.integrity);
    std::set<std::string> balls_seen;
    std::map<std::string, std::string> stored;  // ball → job
    for (const StoreSnapshot::Row& r : snap.jobs) {
      if (!balls_seen.insert(r.ball_id).second) duplicated.push_back(r.ball_id);
      seen_at_a_kill.insert(r.id);
      stored[r.ball_id] = r.id;
    }
    // The audit trail is in step with the jobs: one CreateJob record per job, none without one.
    std::map<std::string, int> one_each;
    for (const StoreSnapshot::Row& r : snap.jobs) one_each[r.id] = 1;
    if (snap.created_audit != one_each) {
      audit_mismatch.push_back(absl::StrCat("kill ", k + 1, ": ", snap.jobs.size(), " jobs, ",
                                            snap.created_audit.size(), " created in the audit"));
    }
    // Every CreateJob the MES got an answer to is durable.
    for (const auto& [ball, job] : mes.Acknowledged()) {
      if (stored.count(ball) == 0 || stored[ball] != job) {
        lost.push_back(absl::StrCat(ball, " (job ", job, ") at kill ", k + 1));
      }
    }
    // Every job the crash left EXECUTING (with pipelining it need not be the first unfinished
    // one); the first unfinished job is the one the log line names.
    for (const StoreSnapshot::Row& r : snap.jobs) {
      if (r.state == "EXECUTING") executing_at_a_kill.insert(r.id);
    }
    for (const StoreSnapshot::Row& r : snap.jobs) {
      if (!StoredResting(r.state)) {
        kill.job = r.id;
        kill.ball = r.ball_id;
        kill.state = r.state;
        break;
      }
    }
    const auto t_restart = Clock::now();
    const absl::Status restarted = run->cell->RestartJobService();
    ASSERT_TRUE(restarted.ok()) << restarted;
    kill.restart_s = Since(t_restart);
    mes.SetAddress(run->cell->job_address());
    run->camera->SetJobService(run->JobChannel());
    watch = v1::JobService::NewStub(run->JobChannel());
    std::printf(
        "  [%6.1f s] KILL %2zu aimed at %-7s (+%.2f s)%s: %s %s → landed in %s; restart %.2f s\n",
        kill.at_s, k + 1, AimName(kill.aim), kill.delay_s,
        kill.re_aimed ? " (re-aimed: last ball)" : "", kill.ball.c_str(), kill.state.c_str(),
        StageOf(kill.state).c_str(), kill.restart_s);
    std::fflush(stdout);
    ++k;
  }
  EXPECT_EQ(k, kills.size()) << "the run ended before all kills were made";
  // Let the run finish.
  while (!mes.Done() && Since(t0) < kRunTimeoutS) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  mes.Stop();
  const double run_s = Since(t0);
  ASSERT_LT(run_s, kRunTimeoutS) << "the run did not finish: a hang";
  std::printf(
      "  MES: %d CreateJob calls (%d failed and were retried, %d re-sends after "
      "restarts), %d failed GetJob rounds, %d job-service addresses\n",
      mes.create_calls, mes.create_failures, mes.resends, mes.get_failures, mes.addresses_seen);
  EXPECT_EQ(mes.resend_mismatches, 0) << absl::StrJoin(mes.errors, "\n");
  EXPECT_GE(mes.resends, kKills) << "CreateJob was not re-sent after the restarts";
  EXPECT_TRUE(integrity_errors.empty()) << absl::StrJoin(integrity_errors, "\n");
  EXPECT_TRUE(audit_mismatch.empty()) << absl::StrJoin(audit_mismatch, "\n");
  EXPECT_TRUE(duplicated.empty()) << "balls with two jobs: " << absl::StrJoin(duplicated, ", ");
  EXPECT_TRUE(lost.empty()) << "acknowledged jobs missing from the store a crash left: "
                            << absl::StrJoin(lost, ", ");

  // Where the kills landed.
  std::map<std::string, int> landed;
  for (const Kill& kill : kills) {
    if (kill.at_s > 0) ++landed[StageOf(kill.state)];
  }
  std::string summary;
  for (const auto& [stage, n] : landed) absl::StrAppend(&summary, " ", stage, "=", n);
  std::printf("  kills landed in:%s\n", summary.c_str());
  EXPECT_GE(landed["execute"], 1) << "no kill caught a ball executing";
  EXPECT_GE(landed["inspect"], 1) << "no kill caught a ball in inspection";
  EXPECT_GE(landed["scan"] + landed["plan"], 1) << "no kill caught a ball in scan or plan";

  // The store after the run (the job service still up: WAL readers are fine).
  const StoreSnapshot after = ReadStoreReadOnly(run->cell->store_path());
  EXPECT_EQ(after.integrity, "ok");
  ASSERT_EQ(after.jobs.size(), static_cast<std::size_t>(kBalls)) << "jobs lost or duplicated";
  std::map<std::string, std::string> job_of_ball, state_of_job, reason_of_job;
  for (const StoreSnapshot::Row& r : after.jobs) {
    EXPECT_TRUE(job_of_ball.emplace(r.ball_id, r.id).second) << r.ball_id << " has two jobs";
    state_of_job[r.id] = r.state;
    reason_of_job[r.id] = r.reason;
    EXPECT_EQ(r.request_id, "mes-" + r.ball_id);
  }
  const std::map<std::string, std::string> acked = mes.Acknowledged();
  for (const Ball& b : balls) {
    ASSERT_TRUE(job_of_ball.count(b.id)) << b.id << " was lost";
    EXPECT_EQ(acked.count(b.id) ? acked.at(b.id) : "", job_of_ball[b.id])
        << "the MES was told another job for " << b.id;
  }
  for (const std::string& id : seen_at_a_kill) {
    EXPECT_TRUE(state_of_job.count(id)) << "job " << id << " was in the store, then lost";
  }

  // No ball executed twice; exactly the balls caught executing are IN_DOUBT.
  const auto ops = OpsByJob(run->motion_data());
  std::set<std::string> in_doubt;
  for (const auto& [id, state] : state_of_job) {
    if (state == "IN_DOUBT") in_doubt.insert(id);
    const std::size_t n = ops.count(id) ? ops.at(id).size() : 0;
    EXPECT_LE(n, 1u) << "job " << id << " was executed " << n << " times";
    if (state == "PASSED" || state == "REJECTED") {
      EXPECT_EQ(n, 1u) << id << " was inspected without its execution on record";
    }
    // Motion cut off by the crash (the client went away, or no end recorded): IN_DOUBT.
    const bool cut_off = n == 1 && (ops.at(id)[0].state == "started" ||
                                    absl::StrContains(ops.at(id)[0].reason, "by the client"));
    if (cut_off) {
      EXPECT_EQ(state, "IN_DOUBT")
          << "job " << id << ": its motion was cut off (" << ops.at(id)[0].state << ": "
          << ops.at(id)[0].reason << ") but the job says " << state;
    }
    if (state != "IN_DOUBT") {
      // Inspected to a verdict (whether it is PASSED is the end-to-end tests' business). On
      // virtual time no cycle is late, so no motion stops on a fault of its own either (on the
      // wall clock a loaded machine could make one FAILED).
      EXPECT_TRUE(state == "PASSED" || state == "REJECTED")
          << "job " << id << " is " << state << ": " << reason_of_job[id];
    }
  }
  for (const auto& [id, list] : ops) {
    EXPECT_TRUE(state_of_job.count(id)) << "an execution of an unknown job " << id;
  }
  EXPECT_EQ(in_doubt, executing_at_a_kill)
      << "IN_DOUBT: " << absl::StrJoin(in_doubt, ", ")
      << "; caught EXECUTING: " << absl::StrJoin(executing_at_a_kill, ", ");
  std::printf("  %zu ball(s) caught executing, all IN_DOUBT:", in_doubt.size());
  for (const std::string& id : in_doubt) {
    std::printf(" %s (motion %s)", id.c_str(),
                ops.count(id) ? ops.at(id)[0].state.c_str() : "never started");
  }
  std::printf("\n");

  // The operator looks at each IN_DOUBT ball and says it was inked: inspection decides.
  auto stub = v1::JobService::NewStub(run->JobChannel());
  for (const std::string& id : in_doubt) {
    for (int replay = 0; replay < 2; ++replay) {  // the second is a replay: same answer
      grpc::ClientContext ctx;
      ctx.set_deadline(In(10));
      v1::ResolveInDoubtRequest req;
      req.set_job_id(id);
      req.set_request_id("operator-" + id);
      req.set_inked(true);
      req.set_note("crash test: resolved as inked");
      v1::Job j;
      const grpc::Status s = stub->ResolveInDoubt(&ctx, req, &j);
      EXPECT_TRUE(s.ok()) << id << ": " << s.error_message();
    }
  }
  const std::vector<std::string> doubt_ids(in_doubt.begin(), in_doubt.end());
  const std::map<std::string, v1::Job> resolved = FollowJobs(*stub, doubt_ids, 300);
  for (const std::string& id : doubt_ids) {
    ASSERT_TRUE(resolved.count(id)) << id;
    const v1::JobState s = resolved.at(id).state();
    EXPECT_TRUE(s == v1::JOB_STATE_PASSED || s == v1::JOB_STATE_REJECTED)
        << id << " is " << Name(s) << ": " << resolved.at(id).reason();
    std::printf("  resolved %s: %s, coverage %.1f %%\n", id.c_str(), Name(s).c_str(),
                100 * resolved.at(id).metrics().coverage());
  }
  EXPECT_TRUE(run->camera->last_error().ok()) << run->camera->last_error();
  // Still no second execution, and the store opens (its own integrity check) with 10 jobs.
  for (const auto& [id, list] : OpsByJob(run->motion_data())) {
    EXPECT_LE(list.size(), 1u) << id;
  }
  const std::string store_path = run->cell->store_path();
  run.reset();
  absl::StatusOr<std::unique_ptr<job::JobStore>> store = job::OpenSqliteJobStore(store_path, {});
  ASSERT_TRUE(store.ok()) << store.status();
  job::JobFilter f;
  f.page_size = 1000;
  absl::StatusOr<job::JobPage> page = (*store)->ListJobs(f);
  ASSERT_TRUE(page.ok());
  EXPECT_EQ(page->jobs.size(), static_cast<std::size_t>(kBalls));
  PrintBallTimes(**store, page->jobs);
  std::printf("CrashSafety: %.1f s (the 10-ball run with %zu kills %.1f s)\n", Since(t0), k, run_s);
}

}  // namespace
}  // namespace inkcell::cell
