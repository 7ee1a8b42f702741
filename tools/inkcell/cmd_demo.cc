// inkcell demo: the whole cell in simulation. The five services run as processes on loopback
// (SQLite job store in the work dir), the EtherCAT slave simulator on a veth pair when the
// machine allows it (otherwise inside the motion service, and the demo says so), a simulated
// camera renders the before/after images from the drives' feedback, and N generated balls are
// submitted as jobs by a gRPC client — the way a plant's MES would. It prints progress, one
// block per ball, and a JSON summary as its last line.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <thread>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "common/cloud_io.h"
#include "common/command_line.h"
#include "common/file_util.h"
#include "common/rpc/log.h"
#include "grpcpp/grpcpp.h"
#include "inkcell/v1/job.grpc.pb.h"
#include "nlohmann/json.hpp"
#include "sim/cell/sim_camera.h"
#include "sim/cell/simulated_cell.h"
#include "sim/scan/scan_simulator.h"
#include "tools/inkcell/cli_flags.h"
#include "tools/inkcell/command_lines.h"
#include "tools/inkcell/commands.h"
#include "tools/inkcell/self_dir.h"

namespace inkcell::cli {
namespace {

namespace fs = std::filesystem;

bool Resting(v1::JobState s) {
  return s == v1::JOB_STATE_PASSED || s == v1::JOB_STATE_REJECTED || s == v1::JOB_STATE_FAILED ||
         s == v1::JOB_STATE_CANCELLED || s == v1::JOB_STATE_IN_DOUBT;
}

std::string StateName(v1::JobState s) {
  std::string n = v1::JobState_Name(s);
  return n.rfind("JOB_STATE_", 0) == 0 ? n.substr(10) : n;
}

// One event of the demo on stdout: a line of words, the ball first (text), or a log line of
// log.h (json). `t_s`: seconds since the jobs were submitted; < 0 before.
void PrintEvent(bool json, double t_s, const std::string& ball, const std::string& job,
                const std::string& what) {
  if (json) {
    const std::string detail = t_s < 0 ? "" : absl::StrCat("t ", absl::SixDigits(t_s), " s");
    std::fputs(rpc::FormatLogLine(rpc::LogLevel::kInfo, what,
                                  {.job_id = job, .ball_id = ball, .detail = detail})
                   .c_str(),
               stdout);
  } else if (t_s < 0) {
    std::printf("  %s: %s\n", ball.c_str(), what.c_str());
  } else {
    std::printf("  [%6.1f s] %s: %s\n", t_s, ball.c_str(), what.c_str());
  }
  std::fflush(stdout);
}

}  // namespace

int RunDemo(int argc, char** argv) {
  CommandLine command_line = DemoCommandLine();
  if (std::optional<int> exit = command_line.ParseForMain(argc, argv)) return *exit;
  const std::int64_t balls = absl::GetFlag(FLAGS_balls);
  const std::uint64_t seed = absl::GetFlag(FLAGS_seed);
  const std::string workdir = absl::GetFlag(FLAGS_workdir), bus = absl::GetFlag(FLAGS_bus);
  if (balls < 1 || balls > 50) {
    std::cerr << "inkcell demo: --balls " << balls << " is outside 1–50\n";
    return 2;
  }
  if (bus != "auto" && bus != "veth" && bus != "in-memory") {
    std::cerr << "inkcell demo: --bus '" << bus << "' is not auto, veth or in-memory\n";
    return 2;
  }
  absl::StatusOr<rpc::LogFormat> log_format = rpc::ParseLogFormat(absl::GetFlag(FLAGS_log_format));
  if (!log_format.ok()) {
    std::cerr << "inkcell demo: " << log_format.status().message() << "\n";
    return 2;
  }
  const bool json_events = *log_format == rpc::LogFormat::kJson;
  rpc::SetLogFormat(*log_format);
  rpc::SetLogService("inkcell demo");
  const auto t_start = std::chrono::steady_clock::now();
  const fs::path w = fs::absolute(workdir);
  std::error_code ec;
  fs::create_directories(w / "balls", ec);
  if (ec)
    return cli::Fail("demo",
                     absl::PermissionDeniedError(absl::StrCat(w.string(), ": ", ec.message())));
  // A run id keeps the balls of this run apart from earlier runs in the same work dir.
  const std::string run = absl::StrCat("r", std::chrono::duration_cast<std::chrono::seconds>(
                                                std::chrono::system_clock::now().time_since_epoch())
                                                    .count() %
                                                1000000);

  // 1. The balls.
  std::printf("inkcell demo: %lld ball(s), work dir %s\n", static_cast<long long>(balls),
              w.string().c_str());
  std::vector<std::string> ball_ids, scan_paths;
  for (int i = 0; i < balls; ++i) {
    const sim::ScanSimOptions so = sim::CellBallScanOptions(seed, i);
    absl::StatusOr<sim::SimulatedScan> scan = sim::SimulateScan(so);
    if (!scan.ok()) return cli::Fail("demo", scan.status());
    const std::string id = absl::StrCat("ball-", run, "-", i + 1);
    const std::string prefix = (w / "balls" / id).string();
    if (absl::Status s = WritePly(prefix + ".ply", scan->cloud, {}); !s.ok())
      return cli::Fail("demo", s);
    if (absl::Status s = WriteFileAtomic(prefix + ".truth.json", sim::TruthToJson(scan->truth));
        !s.ok()) {
      return cli::Fail("demo", s);
    }
    ball_ids.push_back(id);
    scan_paths.push_back(prefix + ".ply");
    PrintEvent(json_events, -1, id, "",
               absl::StrCat("generated, ", sim::GroovePatternName(so.pattern), " pattern, ",
                            scan->cloud.size(), " points"));
  }

  // 2. The cell.
  absl::StatusOr<cell::CellBinaries> bins = cell::FindCellBinaries(SelfDir());
  if (!bins.ok()) return cli::Fail("demo", bins.status());
  cell::CellOptions co;
  co.workdir = w.string();
  co.bins = *bins;
  co.bus = bus;
  co.camera_calibration = cell::DefaultStationCamera(1296, 972);
  for (const char* daemon : {"inkcell-scand", "inkcell-pland", "inkcell-motiond",
                             "inkcell-motiond-sim", "inkcell-inspectd", "inkcell-jobd"}) {
    co.extra_args[daemon].insert(co.extra_args[daemon].end(),
                                 {"--log-format", absl::GetFlag(FLAGS_log_format)});
  }
  if (!absl::GetFlag(FLAGS_keep_bus_up)) {
    for (const char* motiond : {"inkcell-motiond", "inkcell-motiond-sim"}) {
      co.extra_args[motiond].push_back("--keep-bus-up=false");
    }
  }
  std::printf("starting the cell ...\n");
  std::fflush(stdout);
  absl::StatusOr<std::unique_ptr<cell::SimulatedCell>> cell = cell::SimulatedCell::Start(co);
  if (!cell.ok()) return cli::Fail("demo", cell.status());
  std::printf("  services: scan, planning, motion, inspection, job (job service on %s)\n",
              (*cell)->job_address().c_str());
  std::printf("  EtherCAT bus: %s\n", (*cell)->bus_description().c_str());
  std::printf("  job store: %s; logs: %s\n", (*cell)->store_path().c_str(),
              (*cell)->logs_dir().c_str());
  std::fflush(stdout);
  auto channel = grpc::CreateChannel((*cell)->job_address(), grpc::InsecureChannelCredentials());
  cell::SimCameraOptions cam_options;
  cam_options.dir = (*cell)->camera_dir();
  // The station camera as calibrated, and the real one half a degree and 1.5 mm off it: the
  // inspection fits the ball's pose to the image before it judges the ink against the scan's
  // grooves.
  cam_options.calibration = co.camera_calibration;
  cam_options.calibration_error_deg = 0.5;
  cam_options.calibration_error_mm = 1.5;
  cell::SimCamera camera(channel, cam_options);
  camera.Start();
  auto stub = v1::JobService::NewStub(channel);

  // 3. The jobs, as MES would submit them.
  std::vector<std::string> job_ids;
  for (int i = 0; i < balls; ++i) {
    v1::CreateJobRequest req;
    req.set_request_id(absl::StrCat("demo-", ball_ids[i]));
    req.set_ball_id(ball_ids[i]);
    req.set_recipe("size5");
    req.set_scan_path(scan_paths[i]);
    req.set_units(v1::UNITS_MILLIMETRES);
    v1::CreateJobResponse resp;
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    const grpc::Status s = stub->CreateJob(&ctx, req, &resp);
    if (!s.ok()) {
      return cli::Fail("demo", absl::Status(static_cast<absl::StatusCode>(s.error_code()),
                                            absl::StrCat("CreateJob: ", s.error_message())));
    }
    job_ids.push_back(resp.job().job_id());
    PrintEvent(json_events, -1, ball_ids[i], resp.job().job_id(),
               absl::StrCat("submitted as job ", resp.job().job_id()));
  }
  std::fflush(stdout);

  // 4. Follow them (progress: every state change, with the time since submission).
  std::map<std::string, v1::Job> last;
  const auto t_jobs = std::chrono::steady_clock::now();
  const auto deadline = t_jobs + std::chrono::minutes(10 + 2 * balls);
  while (true) {
    bool all = true;
    for (std::size_t i = 0; i < job_ids.size(); ++i) {
      grpc::ClientContext ctx;
      ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
      v1::GetJobRequest g;
      g.set_job_id(job_ids[i]);
      v1::Job j;
      if (!stub->GetJob(&ctx, g, &j).ok()) {
        all = false;
        continue;
      }
      auto it = last.find(j.job_id());
      if (it == last.end() || it->second.state() != j.state()) {
        const double t =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t_jobs).count();
        // A ball that rests anywhere but PASSED says why, in the job's words.
        const bool why = Resting(j.state()) && j.state() != v1::JOB_STATE_PASSED;
        PrintEvent(json_events, t, ball_ids[i], j.job_id(),
                   absl::StrCat(StateName(j.state()), why ? ": " : "", why ? j.reason() : ""));
      }
      last[j.job_id()] = j;
      if (!Resting(j.state())) all = false;
    }
    if (all) break;
    if (std::chrono::steady_clock::now() > deadline) {
      std::printf("  timed out waiting for the jobs\n");
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  camera.Stop();

  // 5. The report.
  int passed = 0, failed = 0;
  double cov_sum = 0, ovf_sum = 0, cyc_sum = 0, overhead_sum = 0, overhead_max = 0;
  int overheads = 0;
  nlohmann::json per_ball = nlohmann::json::array();
  const bool wall_clock = (*cell)->bus_on_wall_clock();
  int measured = 0;
  std::printf("\nresults\n");
  for (std::size_t i = 0; i < job_ids.size(); ++i) {
    const v1::Job& j = last[job_ids[i]];
    const v1::JobMetrics& m = j.metrics();
    std::printf("  %s (job %s): %s\n", ball_ids[i].c_str(), j.job_id().c_str(),
                StateName(j.state()).c_str());
    std::printf("      sphere fit residual %.3f mm, %u curves, cycle time %.1f s\n", m.fit_rms_mm(),
                m.curves(), m.cycle_time_s());
    if (m.execution_s() > 0) {
      // The job's record splits the robot's time for this ball: the inking (the path without
      // the park moves) and everything else (park moves, bring-up, move to the start, settle,
      // and on a wall-clock bus the idle before it; on virtual time wall-clock idle is not
      // comparable and is left out).
      const double overhead = m.overhead_s();
      if (wall_clock) {
        std::printf(
            "      inking %.2f s, park moves %.2f + %.2f s; robot's time %.2f s (execution %.2f s, "
            "idle before it %.2f s): overhead %.2f s\n",
            m.inking_s(), m.park_in_s(), m.park_out_s(), m.robot_time_s(), m.execution_s(),
            m.robot_idle_s(), overhead);
      } else {
        std::printf(
            "      inking %.2f s, park moves %.2f + %.2f s; robot's time %.2f s on virtual time "
            "(bus bring-up %.2f s): overhead %.2f s\n",
            m.inking_s(), m.park_in_s(), m.park_out_s(), m.robot_time_s(), m.bring_up_s(),
            overhead);
      }
      per_ball.push_back({{"ball", ball_ids[i]},
                          {"trajectory_id", j.trajectory_id()},
                          {"execution_s", m.execution_s()},
                          {"execution_bus_s", m.execution_bus_s()},
                          {"robot_idle_s", m.robot_idle_s()},
                          {"inking_s", m.inking_s()},
                          {"park_in_s", m.park_in_s()},
                          {"park_out_s", m.park_out_s()},
                          {"robot_time_s", m.robot_time_s()},
                          {"overhead_s", overhead}});
      if (i > 0) {  // the first ball's wait is the cell's start, not an overhead between balls
        overhead_sum += overhead;
        overhead_max = std::max(overhead_max, overhead);
        ++overheads;
      }
    }
    std::printf("      coverage %.2f %%, overflow %.2f %% of the ink (%.2f %% of the groove)\n",
                100 * m.coverage(), 100 * m.overflow_of_ink(), 100 * m.overflow_of_groove());
    if (m.grooves_from() == "scan") {
      std::printf(
          "      grooves: the scan's, seen through the calibrated camera (the ball's pose "
          "corrected from the image by %.2f deg, %.1f mm)\n",
          m.groove_fit_deg(), m.groove_fit_mm());
    } else if (!m.grooves_from().empty()) {
      std::printf("      grooves: from the before image alone\n");
    }
    // The simulated camera's truth of the pair (a real camera has none).
    if (absl::StatusOr<std::string> t = ReadFileToString(
            (std::filesystem::path((*cell)->camera_dir()) / ball_ids[i] / "truth.json").string());
        t.ok() && m.coverage() > 0) {
      const nlohmann::json truth = nlohmann::json::parse(*t, nullptr, false);
      if (truth.is_object()) {
        std::printf("      truth (the simulated camera's): coverage %.2f %%, overflow %.2f %%\n",
                    100 * truth.value("coverage", 0.0), 100 * truth.value("overflow_of_ink", 0.0));
      }
    }
    if (!j.preview_png_path().empty()) {
      std::printf("      plan preview: %s\n", j.preview_png_path().c_str());
    }
    if (!j.overlay_png_path().empty()) {
      std::printf("      inspection overlay: %s\n", j.overlay_png_path().c_str());
    }
    if (j.state() != v1::JOB_STATE_PASSED) std::printf("      reason: %s\n", j.reason().c_str());
    if (j.state() == v1::JOB_STATE_PASSED) {
      ++passed;
    } else {
      ++failed;
    }
    if (j.state() == v1::JOB_STATE_PASSED || j.state() == v1::JOB_STATE_REJECTED) {
      cov_sum += m.coverage();
      ovf_sum += m.overflow_of_ink();
      cyc_sum += m.cycle_time_s();
      ++measured;
    }
  }
  if (!camera.last_error().ok()) {
    std::printf("  camera: %s\n", std::string(camera.last_error().message()).c_str());
  }
  const double total_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  std::printf("bus: %s\nwall time %.1f s\n", (*cell)->bus_description().c_str(), total_s);
  const nlohmann::json summary = {
      {"balls", balls},
      {"passed", passed},
      {"failed", failed},
      {"coverage_mean", measured > 0 ? cov_sum / measured : 0.0},
      {"overflow_mean", measured > 0 ? ovf_sum / measured : 0.0},
      {"cycle_time_mean_s", measured > 0 ? cyc_sum / measured : 0.0},
      {"overhead_mean_s", overheads > 0 ? overhead_sum / overheads : 0.0},
      {"overhead_max_s", overhead_max},
      {"overhead_clock", wall_clock ? "wall" : "virtual"},
      {"per_ball", per_ball},
      {"bus", wall_clock ? "veth" : "in-memory"},
      {"workdir", w.string()}};
  std::printf("%s\n", summary.dump().c_str());
  return failed == 0 ? 0 : 1;
}

}  // namespace inkcell::cli
