// A soak of the whole cell (issue 19): balls through the five daemons as processes, the bus on
// virtual time inside the motion service, under a tight retention policy in every daemon, with
// seeded faults sprinkled in:
//   - kill -9 of the job service (restarted; the client re-sends its CreateJobs) every ~500 balls;
//   - kill -9 of a stage service — scan, planning, inspection — restarted on its address;
//   - a drive fault and a dropped-frame burst during an execution: the motion service is killed
//     and started again with the simulator's --sim-faults (drive-fault:AXIS@N, drop:FRAMES@N),
//     which fire once at that LRW of its life;
//   - a job cancelled while queued every ~97 balls; IN_DOUBT jobs resolved by an operator, and
//     the artifacts of REJECTED, FAILED and IN_DOUBT jobs released (the last ones keep theirs).
// Every ball still goes through every stage over gRPC. The camera renders each ball's after view
// from its own recorded feedback, at 648 x 486 (INKCELL_SOAK_CAMERA_WIDTH), and reuses the
// before view of a scan it has seen (SimCameraOptions::reuse_before_views), so most of the soak's
// wall time is the services' own.
// Checked at the end, and printed as tables:
//   - every ball accounted for exactly once: one job per ball, each in a terminal state, every
//     IN_DOUBT with a reason; no ball inked twice (at most one execute operation per job in the
//     motion service's ledger);
//   - disk bounded by the retention policy: after a janitor period each kind holds at most its
//     count and its bytes plus what is held;
//   - memory and descriptors: each daemon's VmRSS and open fds (/proc/PID) sampled; for every
//     daemon life of 300 balls or more, its median RSS over the last 100 balls of the life is
//     within 10 % of its median over balls 100-199 of the life, and its peak fds within 2 of
//     theirs. Equal windows and a median: a sample lands anywhere in an execution (the motion
//     service holds 10-30 MB of trajectory and feedback while it runs one), and the peak of a
//     longer window is higher by chance alone (a 742-ball life's last fifth once read +20 %).
// The default (ctest) run is INKCELL_SOAK_BALLS=16 (every fault kind once); tools/soak.sh runs
// the long one.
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
#include "absl/strings/str_format.h"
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

constexpr int kSoakScans = 6;  // distinct scans, reused ball after ball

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

int OpenFds(int pid) {
  std::error_code ec;
  int n = 0;
  // Explicit increments with an error code: the process may end (a fault) while it is counted.
  fs::directory_iterator it(absl::StrCat("/proc/", pid, "/fd"), ec), end;
  for (; !ec && it != end; it.increment(ec)) ++n;
  return n;
}

struct KindUse {
  int artifacts = 0, holds = 0;
  std::uintmax_t bytes = 0, held_bytes = 0;  // all, and of the held artifacts
};

// Bytes of the regular files under `dir`, 0 for what vanishes meanwhile: a janitor removes
// artifacts while they are counted, so no call here may throw (the range-for's increment and
// file_size without an error code did, and ended a 10 000-ball run at ball 3 865).
std::uintmax_t BytesUnder(const fs::path& dir) {
  std::uintmax_t b = 0;
  std::error_code ec;
  fs::recursive_directory_iterator it(dir, ec), end;
  while (!ec && it != end) {
    std::error_code fe;
    if (it->is_regular_file(fe)) {
      const std::uintmax_t n = it->file_size(fe);
      if (!fe) b += n;
    }
    it.increment(ec);
  }
  return b;
}

// The artifacts (entries not starting with '.') of one kind's directory, their bytes, its holds.
// Never throws (see BytesUnder).
KindUse UseOf(const fs::path& dir) {
  KindUse u;
  std::set<std::string> held;
  std::map<std::string, std::uintmax_t> bytes_of;  // artifact (stem) → bytes
  std::error_code ec;
  for (fs::directory_iterator it(dir / ".holds", ec), end; !ec && it != end; it.increment(ec)) {
    held.insert(it->path().filename().string());
  }
  u.holds = static_cast<int>(held.size());
  ec.clear();
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string n = it->path().filename().string();
    if (n.empty() || n[0] == '.') continue;
    std::error_code fe;
    const bool is_dir = it->is_directory(fe);
    const std::string stem = is_dir ? n : n.substr(0, n.find('.'));
    std::uintmax_t& b = bytes_of[stem];
    if (is_dir) {
      b += BytesUnder(it->path());
    } else if (it->is_regular_file(fe)) {
      const std::uintmax_t size = it->file_size(fe);
      if (!fe) b += size;
    }
  }
  u.artifacts = static_cast<int>(bytes_of.size());
  for (const auto& [stem, b] : bytes_of) {
    u.bytes += b;
    if (held.count(stem) != 0) u.held_bytes += b;
  }
  return u;
}

std::string SelfDirOfSoak() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string(".") : exe.parent_path().string();
}

// One daemon process's life: its RSS and fds sampled, by balls done.
struct SoakLife {
  std::string daemon;
  int pid = 0, from_ball = 0, to_ball = 0;
  std::vector<std::pair<int, long>> rss;  // (balls done, KiB)
  std::vector<std::pair<int, int>> fds;   // (balls done, open fds)
};

// Peak of the samples whose ball lies in [from, to).
template <typename T>
T PeakIn(const std::vector<std::pair<int, T>>& s, int from, int to) {
  T peak = 0;
  for (const auto& [ball, v] : s) {
    if (ball >= from && ball < to) peak = std::max(peak, v);
  }
  return peak;
}

// Median (the upper one of an even count) of the samples whose ball lies in [from, to); 0 if none.
template <typename T>
T MedianIn(const std::vector<std::pair<int, T>>& s, int from, int to) {
  std::vector<T> v;
  for (const auto& [ball, x] : s) {
    if (ball >= from && ball < to) v.push_back(x);
  }
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// The faults, by the count of balls finished at which each fires.
struct SoakFault {
  int at = 0;
  std::string kind;  // "jobd", "inkcell-scand", ..., "drive-fault", "drop-burst"
};

std::vector<SoakFault> SoakFaults(int balls, std::mt19937& rng) {
  std::vector<SoakFault> f;
  auto jitter = [&](int span) { return span <= 0 ? 0 : static_cast<int>(rng() % span); };
  if (balls < 250) {
    // The short run: each kind once, spread over the run.
    const std::vector<std::string> kinds = {"inkcell-scand", "drive-fault", "inkcell-pland",
                                            "jobd",          "drop-burst",  "inkcell-inspectd"};
    const int step = std::max(1, balls / static_cast<int>(kinds.size() + 1));
    for (std::size_t k = 0; k < kinds.size(); ++k) {
      f.push_back({static_cast<int>(k + 1) * step + jitter(2), kinds[k]});
    }
  } else {
    // The long run: the job service every ~500 balls, each other stage every ~1000, a drive fault
    // and a dropped-frame burst every ~1500 (each restarting the motion service). Few enough that
    // every daemon has lives of hundreds of balls for the memory check.
    for (int k = 250 + jitter(250); k < balls; k += 500) f.push_back({k, "jobd"});
    for (const char* stage : {"inkcell-scand", "inkcell-pland", "inkcell-inspectd"}) {
      for (int k = 100 + jitter(800); k < balls; k += 1000) f.push_back({k, stage});
    }
    for (int k = 100 + jitter(600); k < balls; k += 1500) {
      f.push_back({k, "drive-fault"});
      if (k + 750 < balls) f.push_back({k + 750, "drop-burst"});
    }
  }
  std::sort(f.begin(), f.end(), [](const SoakFault& a, const SoakFault& b) { return a.at < b.at; });
  return f;
}

TEST(SoakTest, BallsThroughTheCellWithFaultsStayAccountedBoundedAndFlat) {
  const int balls = SoakEnvInt("INKCELL_SOAK_BALLS", 16);
  const int seed = SoakEnvInt("INKCELL_SOAK_SEED", 1);
  const int progress_every = std::max(1, balls / 50);
  // Memory samples: at most every 7 balls, prime to the 6 scans' cycle, so that every scan's
  // ball (and its trajectory's size in the motion service) is seen in every window.
  const int probe_every = std::clamp(balls / 100, 1, 7);
  const fs::path work = fs::path(::testing::TempDir()) / absl::StrCat("inkcell-soak-", ::getpid());
  fs::remove_all(work);
  fs::create_directories(work / "balls");
  const fs::path data = work / "data";

  // The scans, written once (PLY + the truth the camera renders from).
  std::vector<std::string> scans;
  for (int i = 0; i < kSoakScans; ++i) {
    absl::StatusOr<sim::SimulatedScan> scan =
        sim::SimulateScan(sim::CellBallScanOptions(static_cast<std::uint64_t>(seed), i));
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
  // Per kind: the last N and at most these MiB, 4 of every kind. Scans, plans and trajectories
  // are content-addressed: a reused scan gets its stored result, plan and trajectory back, fewer
  // are kept than the soak's 6 scans, and so each reuse must renew its artifact's lease
  // (TouchArtifact). Before it did, a janitor removed a trajectory between PlanTrajectory and
  // Execute (Execute: NOT_FOUND, a failure without a fault).
  const std::map<std::string, std::pair<int, std::uintmax_t>> keep = {
      {"uploads", {4, 8}}, {"executions", {4, 40}}, {"images", {4, 32}},
      {"scans", {4, 16}},  {"plans", {4, 16}},      {"trajectories", {4, 32}}};
  auto policy = [&](const std::string& kind) {
    return absl::StrCat(kind, ":last=", keep.at(kind).first, ",bytes=", keep.at(kind).second,
                        "M,lease_hours=0");
  };
  const int janitor_s = 10;  // the janitors' period (the least they take), s
  const std::vector<std::string> common = {absl::StrCat("--retention-period=", janitor_s),
                                           "--min-free-bytes=0"};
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
      {"inkcell-scand",
       with({absl::StrCat("--retention=", policy("scans"), ";", policy("uploads"))})},
      {"inkcell-pland", with({"--retention=" + policy("plans")})},
      {"inkcell-motiond-sim",
       with({absl::StrCat("--retention=", policy("trajectories"), ";", policy("executions"))})},
      {"inkcell-inspectd", {"--min-free-bytes=0"}},
      {"inkcell-jobd", with({"--retention=" + policy("images"), "--hold-dirs=" + hold_dirs})}};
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
  co.poll_s = 0.05;
  co.reuse_before_views = true;
  co.width = SoakEnvInt("INKCELL_SOAK_CAMERA_WIDTH", 648);
  co.height = co.width * 3 / 4;
  SimCamera camera(job_channel(), co);
  camera.Start();
  auto stub = v1::JobService::NewStub(job_channel());

  // Seeded: the faults, the balls cancelled while queued, the faults' axes and frames.
  std::mt19937 rng(static_cast<unsigned>(seed));
  const std::vector<SoakFault> faults = SoakFaults(balls, rng);
  std::size_t next_fault = 0;
  std::map<std::string, int> fired;  // kind → times
  std::set<int> cancels;
  for (int c = 1 + static_cast<int>(rng() % 97); c < balls; c += 97) cancels.insert(c);
  if (balls < 97) cancels.insert(balls - 2);

  auto deadline = [](double s) {
    return std::chrono::system_clock::now() + std::chrono::milliseconds(static_cast<int>(s * 1e3));
  };
  std::map<int, std::string> job_of;  // ball → job id
  std::map<int, v1::Job> finished;    // ball → its last state
  std::map<int, std::string> in_doubt_reason;
  std::vector<SoakLife> lives;
  std::map<std::string, std::size_t> life_of;  // daemon → index in lives of its running process
  std::map<std::string, std::uintmax_t> peak_bytes;  // kind → most bytes seen during the run
  std::vector<int> outstanding;
  std::vector<std::pair<int, int>> fault_windows;  // [first, last) ball a fault may spoil
  int next = 0, released = 0, held_checked = 0;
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
  auto probe = [&](int done) {
    for (const auto& [name, pid] : cell->daemon_pids()) {
      auto it = life_of.find(name);
      if (it == life_of.end() || lives[it->second].pid != pid) {
        life_of[name] = lives.size();
        lives.push_back({name, pid, done, done, {}, {}});
      }
      SoakLife& l = lives[life_of[name]];
      l.to_ball = done;
      l.rss.push_back({done, RssKiB(pid)});
      l.fds.push_back({done, OpenFds(pid)});
    }
    for (const auto& [k, d] : kind_dirs) peak_bytes[k] = std::max(peak_bytes[k], UseOf(d).bytes);
  };
  // The disk and memory tables; with `final` their checks too (mid-run the janitor may lag, and
  // the balls in the cell hold their artifacts: a kind over its policy then says "over").
  auto tables = [&](bool final) {
    std::printf("\n%-13s %9s %9s %9s %9s %9s %6s\n", "disk", "artifacts", "held", "MiB", "held MiB",
                "cap MiB", "check");
    for (const auto& [k, d] : kind_dirs) {
      const KindUse u = UseOf(d);
      const std::uintmax_t cap = keep.at(k).second << 20;
      const int last = keep.at(k).first;
      const bool ok = u.artifacts - u.holds <= last && u.bytes - u.held_bytes <= cap;
      std::printf("%-13s %9d %9d %9.1f %9.1f %9ju %6s  (at most %.1f MiB during the run)\n",
                  k.c_str(), u.artifacts, u.holds, u.bytes / 1048576.0, u.held_bytes / 1048576.0,
                  keep.at(k).second, ok ? "ok" : (final ? "FAILED" : "over"),
                  peak_bytes[k] / 1048576.0);
      if (final) {
        EXPECT_LE(u.artifacts, last + u.holds)
            << k << ": " << u.artifacts << " artifacts, " << u.holds << " held";
        EXPECT_LE(u.bytes - u.held_bytes, cap) << k << ": bytes beyond the policy";
      }
    }

    // Memory: per daemon life, medians over balls 100-199 of it against its last 100 balls.
    std::printf("\n%-18s %7s %11s %11s %11s %8s %9s %6s\n", "memory", "pid", "balls", "RSS@100-199",
                "RSS last 100", "change", "fds", "check");
    for (const SoakLife& l : lives) {
      const int span = l.to_ball - l.from_ball;
      const long early = MedianIn(l.rss, l.from_ball + 100, l.from_ball + 200);
      const long late = MedianIn(l.rss, l.to_ball - 99, l.to_ball + 1);
      const int fds_early = PeakIn(l.fds, l.from_ball + 100, l.from_ball + 200);
      const int fds_late = PeakIn(l.fds, l.to_ball - 99, l.to_ball + 1);
      const bool judged = span >= 300 && early > 0;
      const bool ok = !judged || (late <= early + early / 10 && fds_late <= fds_early + 2);
      std::printf("%-18s %7d %5d-%-5d %8ld KiB %8ld KiB %7.1f%% %4d→%-4d %6s\n", l.daemon.c_str(),
                  l.pid, l.from_ball, l.to_ball, early, late,
                  early > 0 ? 100.0 * (late - early) / early : 0.0, fds_early, fds_late,
                  !judged ? "short"
                  : ok    ? "ok"
                          : "FAILED");
      if (judged && final) {
        EXPECT_LE(late, early + early / 10)
            << l.daemon << " (pid " << l.pid << ") RSS grew from a median of " << early
            << " KiB over balls 100-199 of its life to " << late << " over its last 100";
        EXPECT_LE(fds_late, fds_early + 2) << l.daemon << " (pid " << l.pid << ") open fds grew";
      }
    }
    std::fflush(stdout);
  };
  auto progress = [&](int done) {
    std::string line = absl::StrCat("[", done, "/", balls, " balls, ",
                                    static_cast<int>(SoakSince(t0)), " s] RSS MiB/fds:");
    for (const auto& [name, pid] : cell->daemon_pids()) {
      absl::StrAppend(&line, " ", name.substr(8), "=", RssKiB(pid) / 1024, "/", OpenFds(pid));
    }
    absl::StrAppend(&line, " | held MiB:");
    for (const auto& [k, d] : kind_dirs) {
      const KindUse u = UseOf(d);
      absl::StrAppend(&line, " ", k, "=", u.bytes >> 20, "(", u.artifacts, ")");
    }
    std::string states;
    for (const auto& [s, n] : by_state) absl::StrAppend(&states, " ", s, "=", n);
    std::printf("%s |%s\n", line.c_str(), states.c_str());
    std::fflush(stdout);
  };
  auto restart_job_service = [&] {
    cell->KillJobService();
    EXPECT_TRUE(cell->RestartJobService().ok());
    stub = v1::JobService::NewStub(job_channel());
    camera.SetJobService(job_channel());
    for (int i : outstanding) EXPECT_TRUE(create(i)) << "re-sent ball " << i;
  };
  auto fire = [&](const SoakFault& f, int done) {
    std::string what;
    absl::Status s;
    if (f.kind == "jobd") {
      restart_job_service();
      what = "job service killed (-9) and restarted";
    } else if (f.kind == "drive-fault" || f.kind == "drop-burst") {
      // Early in the next execution's inking (a ball's run is 10 000-30 000 LRWs).
      const int at = 2000 + static_cast<int>(rng() % 6000);
      const std::string spec =
          f.kind == "drive-fault"
              ? absl::StrCat("drive-fault:", 1 + static_cast<int>(rng() % 7), "@", at)
              : absl::StrCat("drop:", 2 + static_cast<int>(rng() % 5), "@", at);
      s = cell->RestartStage("inkcell-motiond", {"--sim-faults=" + spec});
      what = absl::StrCat("motion service killed (-9) and restarted with --sim-faults=", spec);
    } else {
      s = cell->RestartStage(f.kind);
      what = absl::StrCat(f.kind, " killed (-9) and restarted on its address");
    }
    EXPECT_TRUE(s.ok()) << f.kind << ": " << s;
    ++fired[f.kind];
    // The balls a fault may spoil: those in the cell, and the next few while a stage comes back.
    fault_windows.push_back({outstanding.empty() ? next : outstanding.front(), next + 6});
    std::printf("fault after %d balls: %s\n", done, what.c_str());
  };

  probe(0);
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
    const int done_now = static_cast<int>(finished.size());
    while (next_fault < faults.size() && faults[next_fault].at <= done_now) {
      fire(faults[next_fault++], done_now);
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
        // The holds are written right after the change is stored: a moment to appear.
        for (int tries = 0; !found && tries < 50; ++tries) {
          if (tries > 0) std::this_thread::sleep_for(std::chrono::milliseconds(20));
          for (const auto& [k, d] : kind_dirs) {
            std::error_code hec;
            for (const auto& h : fs::directory_iterator(d / ".holds", hec)) {
              absl::StatusOr<std::string> t = ReadFileToString(h.path().string());
              // One reason per line (retention.h): this job's may follow another job's.
              found = found || (t.ok() && absl::StrContains(absl::StrCat("\n", *t),
                                                            absl::StrCat("\n", mark)));
            }
          }
        }
        EXPECT_TRUE(found) << "ball " << i << " is " << v1::JobState_Name(j.state())
                           << " and holds nothing";
        ++held_checked;
      }
      if (j.state() == v1::JOB_STATE_IN_DOUBT) {  // the operator: not inked
        in_doubt_reason[i] = j.reason();
        EXPECT_FALSE(j.reason().empty()) << "ball " << i << " IN_DOUBT without a reason";
        v1::ResolveInDoubtRequest r;
        r.set_job_id(j.job_id());
        r.set_request_id(absl::StrCat("resolve-", i));
        r.set_inked(false);
        grpc::ClientContext rc;
        rc.set_deadline(deadline(10));
        const grpc::Status rs = stub->ResolveInDoubt(&rc, r, &j);
        EXPECT_TRUE(rs.ok()) << "ball " << i << ": " << rs.error_message();
      }
      const bool last_held = i >= balls - 3;  // the last ones keep their holds to the end
      if (held && !last_held) {
        v1::ReleaseArtifactsRequest r;
        r.set_job_id(j.job_id());
        r.set_request_id(absl::StrCat("release-", i));
        r.set_note("soak: inspected and scrapped");
        grpc::ClientContext rc;
        rc.set_deadline(deadline(10));
        // The release is an event of its own: the job keeps its state and why it ended.
        v1::Job released_job;
        const grpc::Status s = stub->ReleaseArtifacts(&rc, r, &released_job);
        EXPECT_TRUE(s.ok()) << s.error_message();
        EXPECT_TRUE(!s.ok() ||
                    (released_job.state() == j.state() && released_job.reason() == j.reason()))
            << "ball " << i << ": " << released_job.reason();
        if (s.ok()) ++released;
      }
      finished[i] = j;
      ++by_state[v1::JobState_Name(j.state()).substr(10)];
      const int done = static_cast<int>(finished.size());
      if (done % probe_every == 0) probe(done);
      if (done % progress_every == 0 || done == balls) progress(done);
      if (balls >= 250 && done % (progress_every * 5) == 0 && done < balls) tables(false);
    }
    outstanding = still;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  const double run_s = SoakSince(t0);
  ASSERT_EQ(static_cast<int>(finished.size()), balls) << "balls not finished in time";

  // Every ball once, in a terminal state; no ball inked twice.
  std::set<std::string> ids;
  for (const auto& [i, j] : finished) {
    EXPECT_TRUE(ids.insert(j.job_id()).second) << "ball " << i;
    EXPECT_TRUE(SoakResting(j.state()) && j.state() != v1::JOB_STATE_IN_DOUBT) << "ball " << i;
  }
  std::map<std::string, int> ops_per_job;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(data / "motion" / "ops", ec)) {
    // The records (HASH.json), not a temporary copy a killed motion service left beside them.
    if (e.path().extension() != ".json") continue;
    absl::StatusOr<std::string> text = ReadFileToString(e.path().string());
    if (!text.ok()) continue;
    const nlohmann::json j = nlohmann::json::parse(*text, nullptr, false);
    const std::string op = j.is_object() ? j.value("operation_id", std::string()) : "";
    ++ops_per_job[op.substr(0, op.find('/'))];
  }
  int inked_twice = 0;
  for (const auto& [job, n] : ops_per_job) {
    EXPECT_LE(n, 1) << job << " executed " << n << " times";
    if (n > 1) ++inked_twice;
  }
  std::set<std::string> stored_balls;
  int stored = 0;
  {
    v1::ListJobsRequest lr;
    lr.set_page_size(1000);
    for (;;) {
      v1::ListJobsResponse page;
      grpc::ClientContext ctx;
      ASSERT_TRUE(stub->ListJobs(&ctx, lr, &page).ok());
      for (const v1::Job& j : page.jobs()) {
        ++stored;
        EXPECT_TRUE(stored_balls.insert(j.ball_id()).second) << j.ball_id() << " has two jobs";
      }
      if (page.next_page_token().empty()) break;
      lr.set_page_token(page.next_page_token());
    }
  }
  EXPECT_EQ(stored, balls) << "jobs in the store";

  // Disk: within a janitor period every kind is within its policy plus what is held (checked
  // by tables(true); here only waited for).
  auto within_policy = [&] {
    for (const auto& [k, d] : kind_dirs) {
      const KindUse u = UseOf(d);
      if (u.artifacts - u.holds > keep.at(k).first ||
          u.bytes - u.held_bytes > (keep.at(k).second << 20)) {
        return false;
      }
    }
    return true;
  };
  for (const auto until = SoakClock::now() + std::chrono::seconds(janitor_s + 2);
       !within_policy() && SoakClock::now() < until;) {
    std::this_thread::sleep_for(std::chrono::milliseconds(250));
  }
  probe(balls);
  std::string states;
  for (const auto& [st, n] : by_state) absl::StrAppend(&states, " ", st, "=", n);
  std::string fault_list;
  for (const auto& [k, n] : fired) absl::StrAppend(&fault_list, " ", k, "×", n);
  std::printf("\nsoak: %d balls in %.0f s (%.3f s/ball), seed %d\n", balls, run_s, run_s / balls,
              seed);
  std::printf("  faults:%s\n", fault_list.c_str());
  std::printf("  camera: %d x %d, %d pairs written, %d before views reused\n", co.width, co.height,
              camera.rendered(), camera.reused_before_views());
  std::printf("\n%-28s %10s %s\n", "accounting", "value", "check");
  auto row = [](const std::string& what, const std::string& value, bool ok) {
    std::printf("%-28s %10s %s\n", what.c_str(), value.c_str(), ok ? "ok" : "FAILED");
  };
  row("balls finished", absl::StrCat(finished.size()), static_cast<int>(finished.size()) == balls);
  row("jobs in the store", absl::StrCat(stored), stored == balls);
  row("balls with two jobs", absl::StrCat(stored - static_cast<int>(stored_balls.size())),
      stored == static_cast<int>(stored_balls.size()));
  row("jobs executed twice", absl::StrCat(inked_twice), inked_twice == 0);
  int unexplained = 0;
  for (const auto& [i, j] : finished) {
    if (j.state() == v1::JOB_STATE_PASSED || j.state() == v1::JOB_STATE_CANCELLED) continue;
    bool near = false;
    for (const auto& [from, to] : fault_windows) near = near || (i >= from && i < to);
    if (!near) {
      ++unexplained;
      ADD_FAILURE() << "ball " << i << " is " << v1::JobState_Name(j.state())
                    << " with no fault near it: " << j.reason();
    }
  }
  row("not passed without a fault", absl::StrCat(unexplained), unexplained == 0);
  row("IN_DOUBT (resolved)", absl::StrCat(in_doubt_reason.size()), true);
  for (const auto& [i, why] : in_doubt_reason) {
    std::printf("    ball %d IN_DOUBT: %s\n", i, why.c_str());
  }
  std::printf("  final states:%s; %d held jobs checked, %d released\n", states.c_str(),
              held_checked, released);

  tables(true);
  for (const SoakFault& f : faults) EXPECT_GT(fired[f.kind], 0) << f.kind << " never fired";
  camera.Stop();
  EXPECT_TRUE(camera.last_error().ok()) << camera.last_error();
  cell.reset();
  if (!::testing::Test::HasFailure()) fs::remove_all(work, ec);
}

}  // namespace
}  // namespace inkcell::cell
