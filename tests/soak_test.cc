// A soak of the whole cell (issue 19): balls through the five daemons as processes, the bus on
// virtual time inside the motion service, under a tight retention policy in every daemon, with
// seeded faults sprinkled in: kill -9 of the job service (restarted, the client re-sends its
// CreateJobs), a job cancelled while queued, and the executions the simulated drives break off
// (IN_DOUBT, resolved by an operator). Checked at the end:
//   - every ball is accounted for exactly once: one job per ball, each in a terminal state, no
//     job with more than one execute operation in the motion service's records;
//   - the artifacts of every REJECTED, FAILED or IN_DOUBT job are held (DIR/.holds/NAME) while
//     it waits, the operator's ReleaseArtifacts removes the holds (the last such job keeps its);
//   - disk bounded: after a janitor period each kind holds at most its policy's count plus what
//     is held;
//   - memory: each daemon's RSS (VmRSS) and open descriptors sampled and printed; with 300 balls
//     or more, every daemon's peak over the last fifth of the run (the job service, restarted,
//     aside) is within 10 % (+ 8 MiB) of its peak over balls 100-199.
// The default (ctest) run is INKCELL_SOAK_BALLS=6; tools/soak.sh runs the long one.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "common/cloud_io.h"
#include "common/file_util.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "inkcell/v1/job.grpc.pb.h"
#include "nlohmann/json.hpp"
#include "sim/cell/sim_camera.h"
#include "sim/cell/simulated_cell.h"
#include "sim/scan/scan_simulator.h"

namespace inkcell::cell {
namespace {

namespace fs = std::filesystem;
using SoakClock = std::chrono::steady_clock;

constexpr int kSoakKeepLast = 4;  // per kind, in every daemon's --retention
constexpr int kSoakScans = 6;     // distinct scans, reused ball after ball

int SoakEnvInt(const char* name, int fallback) {
  const char* v = std::getenv(name);
  int n = 0;
  return v != nullptr && absl::SimpleAtoi(v, &n) && n > 0 ? n : fallback;
}

double SoakSince(SoakClock::time_point t) {
  return std::chrono::duration<double>(SoakClock::now() - t).count();
}

bool SoakResting(v1::JobState s) {
  return s == v1::JOB_STATE_PASSED || s == v1::JOB_STATE_REJECTED || s == v1::JOB_STATE_FAILED ||
         s == v1::JOB_STATE_CANCELLED || s == v1::JOB_STATE_IN_DOUBT;
}

// VmRSS of a process, KiB (0 when gone).
long RssKiB(int pid) {
  std::ifstream in(absl::StrCat("/proc/", pid, "/status"));
  std::string line;
  while (std::getline(in, line)) {
    if (absl::StartsWith(line, "VmRSS:")) {
      long kib = 0;
      (void)absl::SimpleAtoi(absl::StripAsciiWhitespace(line.substr(6, line.size() - 9)), &kib);
      return kib;
    }
  }
  return 0;
}

struct KindUse {
  int artifacts = 0, holds = 0;
  std::uintmax_t bytes = 0;
};

// The artifacts (entries not starting with '.') of one kind's directory, their bytes, its holds.
KindUse UseOf(const fs::path& dir) {
  KindUse u;
  std::error_code ec;
  std::set<std::string> stems;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    if (n.empty() || n[0] == '.') continue;
    stems.insert(e.is_directory() ? n : n.substr(0, n.find('.')));
    if (e.is_directory()) {
      for (const auto& f : fs::recursive_directory_iterator(e.path(), ec)) {
        if (f.is_regular_file()) u.bytes += f.file_size();
      }
    } else if (e.is_regular_file()) {
      u.bytes += e.file_size();
    }
  }
  u.artifacts = static_cast<int>(stems.size());
  for (const auto& e : fs::directory_iterator(dir / ".holds", ec)) {
    (void)e;
    ++u.holds;
  }
  return u;
}

std::string SelfDirOfSoak() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string(".") : exe.parent_path().string();
}

TEST(SoakTest, BallsThroughTheCellWithFaultsStayAccountedBoundedAndFlat) {
  const int balls = SoakEnvInt("INKCELL_SOAK_BALLS", 6);
  const int seed = SoakEnvInt("INKCELL_SOAK_SEED", 1);
  const int sample_every = std::max(1, balls / 50);
  const fs::path work = fs::path(::testing::TempDir()) / absl::StrCat("inkcell-soak-", ::getpid());
  fs::remove_all(work);
  fs::create_directories(work / "balls");
  const fs::path data = work / "data";

  // The scans, written once (PLY + the truth the camera renders from).
  std::vector<std::string> scans;
  for (int i = 0; i < kSoakScans; ++i) {
    sim::ScanSimOptions so;
    so.seed = static_cast<std::uint64_t>(seed) * 1000 + i;
    so.pattern = static_cast<sim::GroovePattern>(i % 3);
    so.noise_sigma_mm = 0.05;
    so.outlier_fraction = 0.01;
    so.random_pose = false;
    so.random_rotation = true;
    absl::StatusOr<sim::SimulatedScan> scan = sim::SimulateScan(so);
    ASSERT_TRUE(scan.ok()) << scan.status();
    const std::string p = (work / "balls" / absl::StrCat("scan-", i)).string();
    ASSERT_TRUE(WritePly(p + ".ply", scan->cloud, {}).ok());
    ASSERT_TRUE(WriteFileAtomic(p + ".truth.json", sim::TruthToJson(scan->truth)).ok());
    scans.push_back(p + ".ply");
  }

  absl::StatusOr<CellBinaries> bins = FindCellBinaries(SelfDirOfSoak());
  ASSERT_TRUE(bins.ok()) << bins.status();
  CellOptions o;
  o.workdir = work.string();
  o.bins = *bins;
  o.bus = "in-memory";
  o.ink_speed_mm_s = 300;
  o.camera_wait_s = 30;
  const std::string last = absl::StrCat("last=", kSoakKeepLast, ",lease_hours=0");
  const std::vector<std::string> common = {"--retention-period=10", "--min-free-bytes=0"};
  auto with = [&](std::vector<std::string> v) {
    v.insert(v.end(), common.begin(), common.end());
    return v;
  };
  const std::map<std::string, fs::path> kind_dirs = {
      {"scans", data / "scan" / "scans"},
      {"plans", data / "planning" / "plans"},
      {"trajectories", data / "motion" / "trajectories"},
      {"executions", data / "motion" / "executions"},
      {"images", work / "camera"}};
  std::string hold_dirs;
  for (const auto& [k, d] : kind_dirs) {
    absl::StrAppend(&hold_dirs, hold_dirs.empty() ? "" : ",", k, "=", d.string());
  }
  o.extra_args = {
      {"inkcell-scand", with({absl::StrCat("--retention=scans:", last, ";uploads:", last)})},
      {"inkcell-pland", with({absl::StrCat("--retention=plans:", last)})},
      {"inkcell-motiond-sim",
       with({absl::StrCat("--retention=trajectories:", last, ";executions:", last)})},
      {"inkcell-inspectd", {"--min-free-bytes=0"}},
      {"inkcell-jobd",
       with({absl::StrCat("--retention=images:", last), "--hold-dirs=" + hold_dirs})}};
  const auto t0 = SoakClock::now();
  absl::StatusOr<std::unique_ptr<SimulatedCell>> started = SimulatedCell::Start(o);
  ASSERT_TRUE(started.ok()) << started.status();
  std::unique_ptr<SimulatedCell> cell = *std::move(started);
  auto job_channel = [&] {
    return grpc::CreateChannel(cell->job_address(), grpc::InsecureChannelCredentials());
  };
  SimCameraOptions co;
  co.dir = cell->camera_dir();
  co.motion_data_dir = (data / "motion").string();
  SimCamera camera(job_channel(), co);
  camera.Start();
  auto stub = v1::JobService::NewStub(job_channel());

  // Seeded faults: where the job service is killed, which ball is cancelled while queued.
  std::mt19937 rng(static_cast<unsigned>(seed));
  std::set<int> kills;
  for (int k = 250 + static_cast<int>(rng() % 250); k < balls; k += 500) kills.insert(k);
  if (balls < 250) kills.insert(balls / 2);
  std::set<int> cancels;
  for (int c = 1 + static_cast<int>(rng() % 97); c < balls; c += 97) cancels.insert(c);
  if (balls < 97) cancels.insert(balls - 2);

  auto deadline = [](double s) {
    return std::chrono::system_clock::now() + std::chrono::milliseconds(static_cast<int>(s * 1e3));
  };
  std::map<int, std::string> job_of;  // ball → job id
  std::map<int, v1::Job> finished;    // ball → its last state
  // Peak RSS per daemon over balls 100-199 and over the last fifth of the run: a daemon's RSS
  // moves with the ball in hand (a trajectory's size), a leak moves the peaks.
  std::map<std::string, long> rss_early_peak, rss_late_peak;
  std::vector<int> outstanding;
  int next = 0, released = 0, held_checked = 0, restarts = 0;
  std::map<std::string, int> by_state;
  auto create = [&](int i) -> bool {
    v1::CreateJobRequest req;
    req.set_request_id(absl::StrCat("soak-", seed, "-", i));
    req.set_ball_id(absl::StrCat("S", i));
    req.set_recipe("size5");
    req.set_scan_path(scans[i % kSoakScans]);
    req.set_units(v1::UNITS_MILLIMETRES);
    v1::CreateJobResponse resp;
    grpc::ClientContext ctx;
    ctx.set_deadline(deadline(10));
    if (!stub->CreateJob(&ctx, req, &resp).ok()) return false;
    if (job_of.count(i) != 0) {
      EXPECT_EQ(job_of[i], resp.job().job_id()) << "ball " << i;
    }
    job_of[i] = resp.job().job_id();
    return true;
  };
  auto sample = [&](int done) {
    std::string line = absl::StrCat("[", done, "/", balls, " balls, ",
                                    static_cast<int>(SoakSince(t0)), " s] RSS MiB:");
    for (const auto& [name, pid] : cell->daemon_pids()) {
      const long kib = RssKiB(pid);
      if (name != "inkcell-jobd" && done >= 100 && done < 200) {
        rss_early_peak[name] = std::max(rss_early_peak[name], kib);
      }
      if (name != "inkcell-jobd" && done >= balls - balls / 5) {
        rss_late_peak[name] = std::max(rss_late_peak[name], kib);
      }
      std::error_code fec;
      int fds = 0;
      for (const auto& f : fs::directory_iterator(absl::StrCat("/proc/", pid, "/fd"), fec)) {
        (void)f;
        ++fds;
      }
      absl::StrAppend(&line, " ", name.substr(8), "=", kib / 1024, "/", fds, "fd");
    }
    absl::StrAppend(&line, " | held MiB:");
    for (const auto& [k, d] : kind_dirs) {
      const KindUse u = UseOf(d);
      absl::StrAppend(&line, " ", k, "=", u.bytes >> 20, "(", u.artifacts, ")");
    }
    std::printf("%s\n", line.c_str());
    std::fflush(stdout);
  };

  while (static_cast<int>(finished.size()) < balls && SoakSince(t0) < 40.0 * balls + 120) {
    // Keep three jobs in the cell: one at the robot, the next planned, one queued.
    while (next < balls && outstanding.size() < 3) {
      if (!create(next)) break;
      if (cancels.count(next) != 0) {
        v1::CancelJobRequest c;
        c.set_job_id(job_of[next]);
        c.set_request_id(absl::StrCat("cancel-", next));
        c.set_reason("soak: taken off the line");
        v1::Job j;
        grpc::ClientContext ctx;
        ctx.set_deadline(deadline(10));
        (void)stub->CancelJob(&ctx, c, &j);  // refused once the ball is at the robot
      }
      outstanding.push_back(next++);
    }
    if (kills.count(static_cast<int>(finished.size())) != 0) {
      kills.erase(static_cast<int>(finished.size()));
      cell->KillJobService();
      ASSERT_TRUE(cell->RestartJobService().ok());
      ++restarts;
      stub = v1::JobService::NewStub(job_channel());
      camera.SetJobService(job_channel());
      for (int i : outstanding) ASSERT_TRUE(create(i)) << "re-sent ball " << i;
      std::printf("job service killed (-9) and restarted after %zu balls\n", finished.size());
    }
    std::vector<int> still;
    for (int i : outstanding) {
      v1::GetJobRequest g;
      g.set_job_id(job_of[i]);
      v1::Job j;
      grpc::ClientContext ctx;
      ctx.set_deadline(deadline(10));
      if (!stub->GetJob(&ctx, g, &j).ok() || !SoakResting(j.state())) {
        still.push_back(i);
        continue;
      }
      const bool held = j.state() == v1::JOB_STATE_REJECTED || j.state() == v1::JOB_STATE_FAILED ||
                        j.state() == v1::JOB_STATE_IN_DOUBT;
      if (held && j.version() > 2) {
        // A job that got past its scan holds what it has: some hold names it.
        const std::string mark = absl::StrCat("job ", j.job_id(), " ");
        bool found = false;
        for (const auto& [k, d] : kind_dirs) {
          std::error_code hec;
          for (const auto& h : fs::directory_iterator(d / ".holds", hec)) {
            absl::StatusOr<std::string> t = ReadFileToString(h.path().string());
            found = found || (t.ok() && absl::StartsWith(*t, mark));
          }
        }
        EXPECT_TRUE(found) << "ball " << i << " is " << v1::JobState_Name(j.state())
                           << " and holds nothing";
        ++held_checked;
      }
      if (j.state() == v1::JOB_STATE_IN_DOUBT) {  // the operator: not inked
        v1::ResolveInDoubtRequest r;
        r.set_job_id(j.job_id());
        r.set_request_id(absl::StrCat("resolve-", i));
        r.set_inked(false);
        grpc::ClientContext rc;
        rc.set_deadline(deadline(10));
        ASSERT_TRUE(stub->ResolveInDoubt(&rc, r, &j).ok());
      }
      const bool last_held = i >= balls - 3;  // the last ones keep their holds to the end
      if (held && !last_held) {
        v1::ReleaseArtifactsRequest r;
        r.set_job_id(j.job_id());
        r.set_request_id(absl::StrCat("release-", i));
        r.set_note("soak: inspected and scrapped");
        grpc::ClientContext rc;
        rc.set_deadline(deadline(10));
        const grpc::Status s = stub->ReleaseArtifacts(&rc, r, &j);
        EXPECT_TRUE(s.ok()) << s.error_message();
        if (s.ok()) ++released;
      }
      finished[i] = j;
      const int done = static_cast<int>(finished.size());
      if (done % sample_every == 0 || done == balls) sample(done);
    }
    outstanding = still;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const double run_s = SoakSince(t0);
  ASSERT_EQ(static_cast<int>(finished.size()), balls) << "balls not finished in time";

  // Every ball once, in a terminal state; no job executed twice.
  std::set<std::string> ids;
  for (const auto& [i, j] : finished) {
    EXPECT_TRUE(ids.insert(j.job_id()).second) << "ball " << i;
    EXPECT_TRUE(SoakResting(j.state()) && j.state() != v1::JOB_STATE_IN_DOUBT) << "ball " << i;
    ++by_state[v1::JobState_Name(j.state()).substr(10)];
  }
  std::map<std::string, int> ops_per_job;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(data / "motion" / "ops", ec)) {
    absl::StatusOr<std::string> text = ReadFileToString(e.path().string());
    if (!text.ok()) continue;
    const nlohmann::json j = nlohmann::json::parse(*text, nullptr, false);
    const std::string op = j.is_object() ? j.value("operation_id", std::string()) : "";
    ++ops_per_job[op.substr(0, op.find('/'))];
  }
  for (const auto& [job, n] : ops_per_job) EXPECT_LE(n, 1) << job << " executed " << n << " times";
  {
    v1::ListJobsRequest lr;
    lr.set_page_size(1000);
    int total = 0;
    for (;;) {
      v1::ListJobsResponse page;
      grpc::ClientContext ctx;
      ASSERT_TRUE(stub->ListJobs(&ctx, lr, &page).ok());
      total += page.jobs_size();
      if (page.next_page_token().empty()) break;
      lr.set_page_token(page.next_page_token());
    }
    EXPECT_EQ(total, balls) << "jobs in the store";
  }

  // Disk: after a janitor period every kind is within its count plus what is held.
  std::this_thread::sleep_for(std::chrono::seconds(12));
  sample(balls);
  for (const auto& [k, d] : kind_dirs) {
    const KindUse u = UseOf(d);
    EXPECT_LE(u.artifacts, kSoakKeepLast + u.holds)
        << k << ": " << u.artifacts << " artifacts, " << u.holds << " held";
    std::printf("end: %s %d artifacts, %d held, %ju bytes\n", k.c_str(), u.artifacts, u.holds,
                u.bytes);
  }
  std::string states;
  for (const auto& [s, n] : by_state) absl::StrAppend(&states, " ", s, "=", n);
  std::printf(
      "soak: %d balls in %.0f s (%.2f s/ball), %d job service restarts, %d releases, %d "
      "held jobs checked; states:%s\n",
      balls, run_s, run_s / balls, restarts, released, held_checked, states.c_str());
  if (balls >= 300) {
    for (const auto& [name, kib] : rss_early_peak) {
      std::printf("RSS peak %s: %ld KiB over balls 100-199, %ld KiB over the last fifth\n",
                  name.c_str(), kib, rss_late_peak[name]);
      EXPECT_LE(rss_late_peak[name], kib + kib / 10 + 8192)
          << name << " RSS grew from a peak of " << kib << " KiB over balls 100-199 to "
          << rss_late_peak[name];
    }
  }
  camera.Stop();
  EXPECT_TRUE(camera.last_error().ok()) << camera.last_error();
  cell.reset();
  if (!::testing::Test::HasFailure()) fs::remove_all(work, ec);
}

}  // namespace
}  // namespace inkcell::cell
