// The cell the operator page's browser test looks at: the simulated cell (five daemons on
// loopback, the in-memory bus on virtual time, the simulated camera) with the job service on
// TLS and bearer tokens, inkcell-hmi in front of it, one generated ball submitted by the MES
// token, and one job left IN_DOUBT the way a crash leaves it (EXECUTING in the store when the
// job service starts). Prints one JSON line — the page's URL, the tokens, the ball ids — and
// runs until its standard input closes.
//
//   hmi_cell_fixture WORKDIR CA.pem SERVER.pem SERVER.key INKCELL-HMI
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>

#include "absl/strings/str_cat.h"
#include "common/cloud_io.h"
#include "common/file_util.h"
#include "grpcpp/grpcpp.h"
#include "inkcell/v1/job.grpc.pb.h"
#include "nlohmann/json.hpp"
#include "services/job/core/job_store.h"
#include "sim/cell/child_process.h"
#include "sim/cell/sim_camera.h"
#include "sim/cell/simulated_cell.h"
#include "sim/scan/scan_simulator.h"

namespace {

namespace fs = std::filesystem;
using namespace inkcell;  // NOLINT: a test program

int Die(const std::string& what, const absl::Status& s) {
  std::cerr << "hmi_cell_fixture: " << what << ": " << s << "\n";
  return 1;
}

// A job at EXECUTING in a fresh store: the job service, starting, finds it there and makes it
// IN_DOUBT, as after a crash during the execution.
absl::Status LeaveAJobExecuting(const std::string& store_path, const std::string& ball) {
  auto store = job::OpenSqliteJobStore(store_path, {});
  if (!store.ok()) return store.status();
  job::NewJob nj;
  nj.request_id = "mes-" + ball;
  nj.ball_id = ball;
  auto c = (*store)->CreateJob(nj);
  if (!c.ok()) return c.status();
  job::Job j = c->job;
  for (auto [from, to] : {std::pair{job::JobState::kRegistered, job::JobState::kScanned},
                          std::pair{job::JobState::kScanned, job::JobState::kPlanned},
                          std::pair{job::JobState::kPlanned, job::JobState::kExecuting}}) {
    job::TransitionRequest t;
    t.job_id = j.id;
    t.expected_version = j.version;
    t.from = from;
    t.to = to;
    t.reason = "simulated history";
    auto moved = (*store)->Transition(t);
    if (!moved.ok()) return moved.status();
    j = *moved;
  }
  return absl::OkStatus();
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 6) {
    std::cerr << "usage: hmi_cell_fixture WORKDIR CA.pem SERVER.pem SERVER.key INKCELL-HMI\n";
    return 2;
  }
  const fs::path work = fs::absolute(argv[1]);
  const std::string ca = argv[2], cert = argv[3], key = argv[4], hmi_bin = argv[5];
  fs::create_directories(work / "balls");
  const std::string mes_token = "mes-token-" + std::string(40, 'm');
  const std::string operator_token = "operator-token-" + std::string(40, 'o');
  const std::string admin_token = "admin-token-" + std::string(40, 'a');
  const std::string tokens = (work / "tokens").string();
  if (absl::Status s = WriteFileAtomic(
          tokens, absl::StrCat("mes ", mes_token, " mes-line-1\n", "operator ", operator_token,
                               " shift-lead\n", "admin ", admin_token, " recipe-admin\n"));
      !s.ok()) {
    return Die("tokens", s);
  }
  // The ball: the paper's pattern, seeded.
  sim::ScanSimOptions so;
  so.seed = 1000;
  so.noise_sigma_mm = 0.05;
  so.outlier_fraction = 0.01;
  so.random_pose = false;
  so.random_rotation = true;  // clamped in the cell's gripper on its panels, turned at random
  so.clamp_axis_S = sim::kCellClampAxisS;
  auto scan = sim::SimulateScan(so);
  if (!scan.ok()) return Die("scan", scan.status());
  const std::string ball = "hmi-ball-1", doubt = "doubt-ball-1";
  const std::string scan_path = (work / "balls" / (ball + ".ply")).string();
  if (absl::Status s = WritePly(scan_path, scan->cloud, {}); !s.ok()) return Die("ply", s);
  if (absl::Status s = WriteFileAtomic((work / "balls" / (ball + ".truth.json")).string(),
                                       sim::TruthToJson(scan->truth));
      !s.ok()) {
    return Die("truth", s);
  }
  if (absl::Status s = LeaveAJobExecuting((work / "jobs.db").string(), doubt); !s.ok()) {
    return Die("store", s);
  }

  auto bins = cell::FindCellBinaries(fs::read_symlink("/proc/self/exe").parent_path().string());
  if (!bins.ok()) return Die("binaries", bins.status());
  cell::CellOptions o;
  o.workdir = work.string();
  o.bins = *bins;
  o.bus = "in-memory";
  o.ink_speed_mm_s = 300;
  o.camera_wait_s = 30;
  o.job_tls_cert = cert;
  o.job_tls_key = key;
  o.job_tokens = tokens;
  auto cell = cell::SimulatedCell::Start(o);
  if (!cell.ok()) return Die("cell", cell.status());

  grpc::SslCredentialsOptions ssl;
  ssl.pem_root_certs = *ReadFileToString(ca, 1 << 20);
  auto creds = grpc::CompositeChannelCredentials(grpc::SslCredentials(ssl),
                                                 grpc::AccessTokenCredentials(mes_token));
  auto channel = grpc::CreateChannel((*cell)->job_address(), creds);
  cell::SimCameraOptions co;
  co.dir = (*cell)->camera_dir();
  co.motion_data_dir = (work / "data" / "motion").string();
  cell::SimCamera camera(channel, co);
  camera.Start();

  auto hmi = cell::ChildProcess::Spawn(
      {hmi_bin, "--listen", "127.0.0.1:0", "--tls-cert", cert, "--tls-key", key, "--job",
       (*cell)->job_address(), "--job-tls-ca", ca, "--motion", (*cell)->motion_address(),
       "--image-root", work.string()},
      (work / "logs" / "inkcell-hmi.log").string(), "listening on ", absl::Seconds(20));
  if (!hmi.ok()) return Die("inkcell-hmi", hmi.status());
  const std::string hmi_address = (*hmi)->ready_line().substr(std::string("listening on ").size());

  auto stub = v1::JobService::NewStub(channel);
  v1::CreateJobRequest req;
  req.set_request_id("mes-" + ball);
  req.set_ball_id(ball);
  req.set_recipe("size5");
  req.set_scan_path(scan_path);
  req.set_units(v1::UNITS_MILLIMETRES);
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  v1::CreateJobResponse resp;
  if (grpc::Status s = stub->CreateJob(&ctx, req, &resp); !s.ok()) {
    std::cerr << "hmi_cell_fixture: CreateJob: " << s.error_message() << "\n";
    return 1;
  }
  std::printf("%s\n", nlohmann::json{{"url", "https://" + hmi_address},
                                     {"mes_token", mes_token},
                                     {"operator_token", operator_token},
                                     {"admin_token", admin_token},
                                     {"ball", ball},
                                     {"doubt_ball", doubt},
                                     {"logs", (work / "logs").string()}}
                          .dump()
                          .c_str());
  std::fflush(stdout);
  std::string line;
  while (std::getline(std::cin, line)) {
  }
  camera.Stop();
  return 0;
}
