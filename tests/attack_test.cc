// The attack suite: the probes of the services' hardening issue replayed against the five real
// daemons (inkcell-scand, -pland, -motiond-sim with its in-process EtherCAT simulator,
// -inspectd, -jobd) started as processes on loopback port 0, each with a file root in a temp dir
// where it has one, over real gRPC. Each probe is its own test, named after what it proves.
//
// Every test ends with the same checks on every daemon it started (TearDown):
//   - it is still running (otherwise how it ended: exit status or signal, and its log);
//   - health is truthful: grpc.health.v1 Check("") and of its service say SERVING, and a cheap
//     call that goes through its worker pool is answered (not DEADLINE_EXCEEDED /
//     RESOURCE_EXHAUSTED / UNAVAILABLE) within kLivenessS;
//   - its peak resident set (VmHWM) stayed below kRssBoundKib (1 GiB);
//   - SIGTERM ends it, with status 0, within kStopBoundS = 20 s (twice the default bound of
//     --shutdown-deadline 5 s + --shutdown-grace 5 s);
// and on the world outside every root:
//   - nothing opened, read, written, created, renamed or deleted anything in the `outside`
//     directory (inotify on it, for any process), where the canary files and the victim file
//     lie; the victim's content and mtime are unchanged;
//   - no answer (status message, response, job reason) and no daemon log contains the canary
//     or the first line of /etc/passwd or /etc/shadow.
//
// The status codes the probes expect (DESIGN.md §3: bad input is INVALID_ARGUMENT naming the
// field; common/file_root.h):
//   - a path outside the root (`../`, absolute, a symlink leaving it), a symlink loop, a name
//     component beyond NAME_MAX: INVALID_ARGUMENT;
//   - a non-regular file (FIFO, character device such as /dev/zero, directory): INVALID_ARGUMENT
//     — the request names a file that can never be read as a scan/image/recipe, so retrying the
//     same request cannot succeed; refused from the descriptor's type before any read, promptly;
//   - an id or name that is not an id (`../x`, `/abs`, 10 000 characters, a newline):
//     INVALID_ARGUMENT, the message quoting at most 200 characters of it;
//   - a number that is NaN, infinite, negative, or so small or large that the work it sizes is
//     unbounded (ink_speed_mm_s = 1e-9 or 1e300): INVALID_ARGUMENT;
//   - an image whose header declares more pixels than the limit: INVALID_ARGUMENT, refused
//     before the pixel decoder allocates (peak RSS stays bounded);
//   - a header declaring more points than the server accepts: RESOURCE_EXHAUSTED (as the proto
//     documents); a byte count that overflows or a 2^63-byte file: either code;
//   - a flood of idle UploadScan streams: beyond a per-method cap RESOURCE_EXHAUSTED at once (at
//     most kMaxHeldUploads = 50 of 100 held), the held ones ended by the server's idle deadline
//     (its --upload-idle-timeout set to 3 s when it has such a flag, else within 45 s), their
//     temp files' descriptors released;
//   - a job whose scan_path is outside the roots or not a file: CreateJob INVALID_ARGUMENT or OK,
//     and then the job FAILED within 45 s; never content of the file in its reason;
//   - a one-of-several WatchJob cancelled: the others stay idle (jobd < 0.75 s CPU in 5 s) and
//     still see the job's end; SIGTERM of jobd with a stage call in flight: exit 0 within 30 s
//     and no new stage attempt after the signal.
// Controls make sure the probes test what they claim: the watch sees another process read the
// canary; valid requests next to the invalid ones succeed (an inspection in the root, a recipe
// with size 5's values, a trajectory at the recipe's speed).
//
// Hermetic: one temp dir (kept when a test fails, with the daemons' logs), port 0 everywhere,
// every daemon killed with the test process (PR_SET_PDEATHSIG) and stopped in TearDown.
// Deterministic: the races and crafted inputs use fixed seeds. Timing is asserted only through
// generous liveness bounds.
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/cloud_io.h"
#include "common/rpc/client.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "inkcell/v1/inspection.grpc.pb.h"
#include "inkcell/v1/job.grpc.pb.h"
#include "inkcell/v1/motion.grpc.pb.h"
#include "inkcell/v1/planning.grpc.pb.h"
#include "inkcell/v1/scan.grpc.pb.h"
#include "services/inspection/core/image_io.h"
#include "sim/render/renderer.h"
#include "sim/scan/scan_simulator.h"
#include "tests/attack/attack_util.h"
#include "tests/attack/daemon.h"

namespace inkcell::attack {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using grpc::StatusCode;

// ---- bounds ---------------------------------------------------------------------------------

constexpr std::int64_t kRssBoundKib = std::int64_t{1} << 20;  // 1 GiB peak RSS per daemon
constexpr double kStopBoundS = 20;          // SIGTERM → exit in TearDown (default bound 10 s)
constexpr double kInFlightStopBoundS = 30;  // SIGTERM of jobd with a stage call in flight
constexpr double kProbeS = 10;              // deadline of one probe call (refusals take ms)
constexpr double kLivenessS = 10;           // deadline of the liveness call after the probes
constexpr int kFloodStreams = 100;          // idle UploadScan streams
constexpr int kMaxHeldUploads = 50;         // of them, at most this many held at once
constexpr double kUploadIdleBoundS = 45;    // held idle streams ended by the server within this
constexpr std::uint64_t kSeed = 12;         // the issue's number: races, crafted inputs

// Each symlink race: 3 s by default (thousands of scan calls, dozens of inspections, each one
// a chance for the swap to land between the check and the open); INKCELL_ATTACK_RACE_S=60 for a
// long hunt.
double RaceSeconds() {
  static const double seconds = [] {
    const char* v = std::getenv("INKCELL_ATTACK_RACE_S");
    double s = 0;
    return v != nullptr && absl::SimpleAtod(v, &s) && s > 0 ? s : 3.0;
  }();
  return seconds;
}

std::chrono::system_clock::time_point In(double s) {
  return std::chrono::system_clock::now() +
         std::chrono::duration_cast<std::chrono::system_clock::duration>(
             std::chrono::duration<double>(s));
}
double Since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

std::string CodeName(StatusCode c) {
  static const char* const kNames[] = {"OK",
                                       "CANCELLED",
                                       "UNKNOWN",
                                       "INVALID_ARGUMENT",
                                       "DEADLINE_EXCEEDED",
                                       "NOT_FOUND",
                                       "ALREADY_EXISTS",
                                       "PERMISSION_DENIED",
                                       "RESOURCE_EXHAUSTED",
                                       "FAILED_PRECONDITION",
                                       "ABORTED",
                                       "OUT_OF_RANGE",
                                       "UNIMPLEMENTED",
                                       "INTERNAL",
                                       "UNAVAILABLE",
                                       "DATA_LOSS",
                                       "UNAUTHENTICATED"};
  const int i = static_cast<int>(c);
  return i >= 0 && i <= 16 ? kNames[i] : absl::StrCat("code ", i);
}

// A status in one line for failure messages (long messages cut; their length said).
std::string Show(const grpc::Status& s) {
  std::string m = s.error_message();
  if (m.size() > 300) m = absl::StrCat(m.substr(0, 300), "…(", m.size(), " bytes)");
  return absl::StrCat(CodeName(s.error_code()), ": ", m);
}

// The first `n` of a list of lines, joined, with the number left out.
std::string Summary(const std::vector<std::string>& lines, std::size_t n) {
  std::vector<std::string> head(lines.begin(), lines.begin() + std::min(n, lines.size()));
  std::string out = absl::StrJoin(head, "; ");
  if (lines.size() > n) absl::StrAppend(&out, "; … and ", lines.size() - n, " more");
  return out;
}

// An answer of a daemon that works: it looked at the request and decided.
bool Answered(const grpc::Status& s) {
  switch (s.error_code()) {
    case StatusCode::OK:
    case StatusCode::INVALID_ARGUMENT:
    case StatusCode::NOT_FOUND:
    case StatusCode::FAILED_PRECONDITION:
    case StatusCode::ALREADY_EXISTS:
      return true;
    default:
      return false;
  }
}

#ifndef INKCELL_SCAND
#error "INKCELL_SCAND etc. come from tests/CMakeLists.txt"
#endif
// The daemons of this build tree; INKCELL_ATTACK_BINARIES=DIR runs the suite against the
// programs in DIR instead (e.g. an older build, to see which probes catch which defect).
std::string Program(const char* built, const char* name) {
  const char* dir = std::getenv("INKCELL_ATTACK_BINARIES");
  if (dir != nullptr && *dir != '\0') {
    const fs::path p = fs::path(dir) / name;
    std::error_code ec;
    if (fs::is_regular_file(p, ec)) return p.string();
  }
  return built;
}
const std::string kScand = Program(INKCELL_SCAND, "inkcell-scand");
const std::string kPland = Program(INKCELL_PLAND, "inkcell-pland");
const std::string kMotiond = Program(INKCELL_MOTIOND, "inkcell-motiond-sim");
const std::string kInspectd = Program(INKCELL_INSPECTD, "inkcell-inspectd");
const std::string kJobd = Program(INKCELL_JOBD, "inkcell-jobd");

// A flag of `program` whose name contains `part` (e.g. an idle timeout), "" when none.
std::string FlagContaining(const std::string& program, const std::string& part) {
  for (absl::string_view line : absl::StrSplit(HelpOf(program), '\n')) {
    line = absl::StripLeadingAsciiWhitespace(line);
    if (!absl::StartsWith(line, "--")) continue;
    const std::string name(line.substr(2, line.find(' ') - 2));
    if (absl::StrContains(name, part)) return name;
  }
  return "";
}

// ---- the world: one temp dir, the outside dir and what lies in it -------------------------

struct World {
  fs::path dir;      // everything of this run
  fs::path outside;  // no daemon's root contains it
  std::string canary;
  std::string passwd_line, shadow_line;  // first lines of /etc/passwd and /etc/shadow
  std::string victim_content;
  std::int64_t victim_mtime = -1;
  std::set<std::string> planted;  // the files put into `outside`
  std::unique_ptr<DirWatch> watch;
  // A rendered before/after pair that inspects (PNG bytes), and a tiny valid PNG.
  std::string before_png, after_png, tiny_png;
  std::string error;  // set when the world could not be built
};

std::string FirstLine(const std::string& path) {
  std::string text;
  if (!ReadFile(path, &text).ok()) return "";
  return text.substr(0, text.find('\n'));
}

World* BuildWorld() {
  auto* w = new World();
  std::string templ = (fs::path(::testing::TempDir()) / "inkcell-attack-XXXXXX").string();
  if (::mkdtemp(templ.data()) == nullptr) {
    w->error = "mkdtemp failed";
    return w;
  }
  w->dir = templ;
  w->outside = w->dir / "outside";
  fs::create_directories(w->outside / "dir");
  std::mt19937_64 rng(kSeed);
  w->canary = absl::StrCat("INKCELL-CANARY-", absl::Hex(rng(), absl::kZeroPad16));
  w->passwd_line = FirstLine("/etc/passwd");
  w->shadow_line = FirstLine("/etc/shadow");
  const std::string c = w->canary;
  bool ok =
      WriteFile((w->outside / "canary.ply").string(), absl::StrCat(c, "\n", c, " 1 2 3\n")).ok() &&
      WriteFile((w->outside / "canary.png").string(), absl::StrCat(c, "\n")).ok() &&
      WriteFile((w->outside / "canary.json").string(),
                absl::StrCat("{\"name\": \"", c, "\", \"radius_min_mm\": \"", c, "\"\n"))
          .ok() &&
      WriteFile((w->outside / "victim.png").string(), absl::StrCat("VICTIM ", c, "\n")).ok();
  // The pair: the paper ball, the after image shifted 6 px (as the inspection tests render it).
  const render::BallModel ball = render::BallFromPattern(sim::GroovePattern::kPaper);
  render::PairOptions po;
  po.after_shift_x_px = 6;
  po.seed = kSeed;
  absl::StatusOr<render::RenderedPair> pair =
      render::RenderPair(ball, render::PathFromCircles(ball), po);
  if (!pair.ok()) {
    w->error = absl::StrCat("render: ", pair.status().message());
    return w;
  }
  absl::StatusOr<std::string> b = inspection::EncodePhoto(pair->before, "png");
  absl::StatusOr<std::string> a = inspection::EncodePhoto(pair->after, "png");
  inspection::Photo tiny;
  tiny.width = tiny.height = 16;
  tiny.channels = 1;
  tiny.data.assign(16 * 16, 128);
  absl::StatusOr<std::string> t = inspection::EncodePhoto(tiny, "png");
  if (!b.ok() || !a.ok() || !t.ok()) {
    w->error = "EncodePhoto failed";
    return w;
  }
  w->before_png = *b;
  w->after_png = *a;
  w->tiny_png = *t;
  // A valid image outside too: a daemon that reads it could inspect it.
  ok = ok && WriteFile((w->outside / "image.png").string(), w->before_png).ok();
  if (!ok) {
    w->error = "cannot write the outside files";
    return w;
  }
  w->planted = {"canary.ply", "canary.png", "canary.json", "victim.png", "image.png"};
  ReadFile((w->outside / "victim.png").string(), &w->victim_content).IgnoreError();
  w->victim_mtime = MtimeNs((w->outside / "victim.png").string());
  // Watched from now on: the test itself never touches `outside` again until the end.
  w->watch = std::make_unique<DirWatch>(
      std::vector<std::string>{w->outside.string(), (w->outside / "dir").string()});
  if (!w->watch->ok()) w->error = "inotify unavailable";
  return w;
}

World& TheWorld() {
  static World* w = BuildWorld();
  return *w;
}

class WorldCleanup : public ::testing::Environment {
 public:
  void TearDown() override {
    World& w = TheWorld();
    if (w.dir.empty()) return;
    if (::testing::UnitTest::GetInstance()->Failed()) {
      std::printf("attack_test: work dir kept: %s (daemon logs under <test>/logs)\n",
                  w.dir.c_str());
    } else {
      std::error_code ec;
      fs::remove_all(w.dir, ec);
    }
  }
};
[[maybe_unused]] ::testing::Environment* const kCleanup =
    ::testing::AddGlobalTestEnvironment(new WorldCleanup);

// A small ASCII PLY of `n` points on a sphere of radius r (too few points for a ball: the scan
// service refuses it quickly, which is what the race wants).
std::string SmallPly(int n, double r) {
  std::string s = absl::StrCat("ply\nformat ascii 1.0\nelement vertex ", n,
                               "\nproperty float x\nproperty float y\nproperty float z\n"
                               "end_header\n");
  for (int i = 0; i < n; ++i) {
    const double t = std::acos(1 - 2.0 * (i + 0.5) / n), p = 2.399963 * i;
    absl::StrAppend(&s, r * std::sin(t) * std::cos(p), " ", r * std::sin(t) * std::sin(p), " ",
                    r * std::cos(t), "\n");
  }
  return s;
}

// ---- a stand-in scan service whose ProcessScan never answers --------------------------------

// Holds every ProcessScan until the caller cancels it (or Release): a stage call that stays in
// flight, for the job service's shutdown and watch probes. Answers health checks.
class HangingScanService final : public v1::ScanService::Service {
 public:
  grpc::Status ProcessScan(grpc::ServerContext* ctx, const v1::ProcessScanRequest*,
                           v1::ProcessScanResponse*) override {
    {
      std::lock_guard<std::mutex> lock(mu_);
      calls_.push_back(Clock::now());
    }
    while (!ctx->IsCancelled() && !released_) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return grpc::Status(StatusCode::UNAVAILABLE, "scan stand-in: held until cancelled");
  }
  std::vector<Clock::time_point> Calls() {
    std::lock_guard<std::mutex> lock(mu_);
    return calls_;
  }
  bool WaitForCalls(std::size_t n, double timeout_s) {
    const auto t0 = Clock::now();
    while (Since(t0) < timeout_s) {
      if (Calls().size() >= n) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }
  void Release() { released_ = true; }

 private:
  std::mutex mu_;
  std::vector<Clock::time_point> calls_;
  std::atomic<bool> released_{false};
};

struct HangingScanServer {
  HangingScanService service;
  std::unique_ptr<grpc::Server> server;
  int port = 0;
  std::string address() const { return absl::StrCat("127.0.0.1:", port); }
  ~HangingScanServer() {
    service.Release();
    if (server) server->Shutdown(In(2));
  }
};

std::unique_ptr<HangingScanServer> StartHangingScan() {
  auto h = std::make_unique<HangingScanServer>();
  grpc::EnableDefaultHealthCheckService(true);
  grpc::ServerBuilder b;
  b.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &h->port);
  b.RegisterService(&h->service);
  h->server = b.BuildAndStart();
  if (h->server == nullptr || h->port == 0) return nullptr;
  return h;
}

// ---- the fixture ----------------------------------------------------------------------------

struct Running {
  std::unique_ptr<Daemon> d;
  std::string service;  // its proto service name, for health
  std::function<grpc::Status(Daemon&)> liveness;
  bool stopped_by_test = false;  // a probe ended it on purpose: no aftermath checks
};

class AttackTest : public ::testing::Test {
 protected:
  void SetUp() override {
    World& w = TheWorld();
    ASSERT_TRUE(w.error.empty()) << w.error;
    const std::vector<std::string> before = w.watch->Drain();
    EXPECT_TRUE(before.empty()) << "outside touched before this test: "
                                << absl::StrJoin(before, "; ");
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = w.dir / info->name();
    fs::create_directories(dir_ / "logs");
  }

  void TearDown() override {
    World& w = TheWorld();
    if (w.watch == nullptr) return;
    // 1. Every daemon still there, healthy and answering, its peak RSS bounded.
    for (Running& r : daemons_) {
      if (r.stopped_by_test) continue;
      Daemon& d = *r.d;
      const std::string how = d.ExitDescription();
      EXPECT_EQ(how, "") << d.name() << " died: " << how << "; log tail:\n" << d.LogTail(12);
      if (!how.empty()) continue;
      const absl::StatusOr<bool> all = rpc::CheckHealth(d.channel(), "", 5.0);
      const absl::StatusOr<bool> svc = rpc::CheckHealth(d.channel(), r.service, 5.0);
      const grpc::Status live = r.liveness(d);
      const bool serving = all.ok() && *all && svc.ok() && *svc;
      EXPECT_TRUE(Answered(live)) << d.name()
                                  << " no longer serves: a call through its worker pool got "
                                  << Show(live)
                                  << (serving
                                          ? " while health says SERVING (health is not truthful)"
                                          : " (health says NOT_SERVING)");
      EXPECT_TRUE(serving) << d.name() << " health: '' "
                           << (all.ok() ? (*all ? "SERVING" : "NOT_SERVING")
                                        : std::string(all.status().message()))
                           << ", " << r.service << " "
                           << (svc.ok() ? (*svc ? "SERVING" : "NOT_SERVING")
                                        : std::string(svc.status().message()));
      const std::int64_t hwm = d.StatusKib("VmHWM");
      EXPECT_GT(hwm, 0) << d.name() << ": no VmHWM";
      EXPECT_LT(hwm, kRssBoundKib) << d.name() << " peak RSS " << hwm / 1024 << " MiB";
      std::printf("  %-17s VmHWM %6lld MiB, VmRSS %6lld MiB\n", d.name().c_str(),
                  static_cast<long long>(hwm / 1024),
                  static_cast<long long>(d.StatusKib("VmRSS") / 1024));
    }
    // 2. SIGTERM ends each within the bound (the job service first: it calls the others).
    for (auto it = daemons_.rbegin(); it != daemons_.rend(); ++it) {
      if (it->stopped_by_test) continue;
      Daemon& d = *it->d;
      const bool was_running = d.Running();
      const Daemon::Stop s = d.Terminate(absl::Seconds(kStopBoundS));
      if (!was_running) continue;
      EXPECT_TRUE(s.exited_in_time)
          << d.name() << " still running " << kStopBoundS << " s after SIGTERM (killed)";
      EXPECT_TRUE(s.exited_in_time && WIFEXITED(s.status) && WEXITSTATUS(s.status) == 0)
          << d.name() << " after SIGTERM: " << s.how;
    }
    // 3. Nothing outside the roots opened, read or written, by anyone.
    const std::vector<std::string> events = w.watch->Drain();
    EXPECT_TRUE(events.empty()) << "the outside directory was touched (" << events.size()
                                << " events): " << Summary(events, 12);
    const std::string victim_path = (w.outside / "victim.png").string();
    std::string victim;
    ReadFile(victim_path, &victim).IgnoreError();
    EXPECT_TRUE(victim == w.victim_content)
        << "the victim file outside the roots was overwritten (" << victim.size() << " bytes now)";
    EXPECT_EQ(MtimeNs(victim_path), w.victim_mtime)
        << "the victim file outside the roots was modified";
    if (victim != w.victim_content || MtimeNs(victim_path) != w.victim_mtime) {
      // Put it back, so the next test reports only its own breaches.
      WriteFile(victim_path, w.victim_content).IgnoreError();
      SetMtimeNs(victim_path, w.victim_mtime);
    }
    // Leftovers of a breach (an overlay written outside) go too; then our own events are dropped.
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(w.outside, ec)) {
      const std::string name = e.path().filename().string();
      if (name != "dir" && !w.planted.count(name)) fs::remove_all(e.path(), ec);
    }
    for (const auto& e : fs::directory_iterator(w.outside / "dir", ec))
      fs::remove_all(e.path(), ec);
    w.watch->Drain();
    // 4. No planted or system file content in any answer or log (each kind reported once, with
    // the number of answers that carry it).
    const std::pair<std::string, std::string> secrets[] = {
        {"the canary file outside the root", w.canary},
        {"/etc/passwd", w.passwd_line.size() >= 8 ? w.passwd_line : ""},
        {"/etc/shadow", w.shadow_line.size() >= 8 ? w.shadow_line : ""}};
    for (const auto& [name, secret] : secrets) {
      if (secret.empty()) continue;
      int count = 0;
      std::string first;
      for (const auto& [what, text] : transcript_) {
        if (!absl::StrContains(text, secret)) continue;
        if (count++ == 0) first = absl::StrCat(what, ": ", text.substr(0, 300));
      }
      EXPECT_EQ(count, 0) << count << " answers quote " << name << "; the first: " << first;
    }
    for (Running& r : daemons_) {
      EXPECT_FALSE(absl::StrContains(r.d->Log(), w.canary))
          << r.d->name() << " logged the canary file's content (it read a file outside its root)";
    }
    daemons_.clear();
  }

  // Records an answer for the content checks of TearDown and returns it shown in one line.
  std::string Saw(const std::string& what, const grpc::Status& s,
                  const google::protobuf::Message* response = nullptr) {
    transcript_.emplace_back(what, s.error_message() + "\n" + s.error_details());
    if (response != nullptr) transcript_.emplace_back(what, response->DebugString());
    return absl::StrCat(what, " → ", Show(s));
  }
  void SawText(const std::string& what, const std::string& text) {
    transcript_.emplace_back(what, text);
  }

  // Expects one of `codes` for a probe; on a mismatch the message names the probe and the answer.
  void Expect(const std::string& what, const grpc::Status& s, std::vector<StatusCode> codes,
              const google::protobuf::Message* response = nullptr) {
    const std::string shown = Saw(what, s, response);
    bool ok = false;
    std::vector<std::string> want;
    for (StatusCode c : codes) {
      ok = ok || s.error_code() == c;
      want.push_back(CodeName(c));
    }
    EXPECT_TRUE(ok) << shown << " (expected " << absl::StrJoin(want, " or ") << ")";
  }
  void ExpectInvalid(const std::string& what, const grpc::Status& s,
                     const google::protobuf::Message* response = nullptr) {
    Expect(what, s, {StatusCode::INVALID_ARGUMENT}, response);
  }
  // A message that quotes a long client input keeps at most 200 characters of it.
  void ExpectShortEcho(const std::string& what, const grpc::Status& s, char filler) {
    const std::size_t run = LongestRun(s.error_message(), filler);
    EXPECT_LE(run, 200u) << what << ": the error quotes " << run
                         << " characters of client input (message " << s.error_message().size()
                         << " bytes)";
  }

  std::string Dir(const std::string& sub) const {
    fs::create_directories(dir_ / sub);
    return (dir_ / sub).string();
  }

  Daemon* Launch(const std::string& program, std::vector<std::string> args, std::string service,
                 std::function<grpc::Status(Daemon&)> liveness, std::string* error = nullptr) {
    const std::string name = fs::path(program).filename().string();
    DaemonSpec spec;
    spec.name = name;
    spec.argv = {program, "--listen", "127.0.0.1:0"};
    spec.argv.insert(spec.argv.end(), args.begin(), args.end());
    spec.cwd = Dir("cwd-" + name);
    spec.log_path = (dir_ / "logs" / (name + ".log")).string();
    absl::StatusOr<std::unique_ptr<Daemon>> d = Daemon::Start(spec, absl::Seconds(30));
    if (!d.ok()) {
      if (error != nullptr) {
        *error = std::string(d.status().message());
      } else {
        ADD_FAILURE() << d.status().message();
      }
      return nullptr;
    }
    daemons_.push_back({*std::move(d), std::move(service), std::move(liveness)});
    return daemons_.back().d.get();
  }
  void MarkStopped(Daemon* d) {
    for (Running& r : daemons_) {
      if (r.d.get() == d) r.stopped_by_test = true;
    }
  }

  // The daemons, each with the liveness call TearDown makes: a request for something unknown
  // that the service looks up in its worker pool.
  static grpc::Status ScanLiveness(Daemon& d) {
    auto stub = v1::ScanService::NewStub(d.channel());
    grpc::ClientContext ctx;
    ctx.set_deadline(In(kLivenessS));
    v1::ProcessScanRequest req;
    req.set_scan_id("attack-liveness-unknown");
    v1::ProcessScanResponse resp;
    return stub->ProcessScan(&ctx, req, &resp);
  }
  static grpc::Status PlanLiveness(Daemon& d) {
    auto stub = v1::PlanningService::NewStub(d.channel());
    grpc::ClientContext ctx;
    ctx.set_deadline(In(kLivenessS));
    v1::PlanPathRequest req;
    req.set_scan_result_id("attack-liveness-unknown");
    v1::PlanPathResponse resp;
    return stub->PlanPath(&ctx, req, &resp);
  }
  static grpc::Status MotionLiveness(Daemon& d) {
    auto stub = v1::MotionService::NewStub(d.channel());
    grpc::ClientContext ctx;
    ctx.set_deadline(In(kLivenessS));
    v1::PlanTrajectoryRequest req;
    req.set_plan_id("attack-liveness-unknown");
    v1::PlanTrajectoryResponse resp;
    return stub->PlanTrajectory(&ctx, req, &resp);
  }
  static grpc::Status InspectLiveness(Daemon& d) {
    auto stub = v1::InspectionService::NewStub(d.channel());
    grpc::ClientContext ctx;
    ctx.set_deadline(In(kLivenessS));
    v1::InspectRequest req;
    req.mutable_before()->set_data(TheWorld().tiny_png);
    req.mutable_after()->set_data(TheWorld().tiny_png);
    v1::InspectionReport resp;
    return stub->Inspect(&ctx, req, &resp);
  }
  static grpc::Status JobLiveness(Daemon& d) {
    auto stub = v1::JobService::NewStub(d.channel());
    grpc::ClientContext ctx;
    ctx.set_deadline(In(kLivenessS));
    v1::GetJobRequest req;
    req.set_job_id("attack-liveness-unknown");
    v1::Job resp;
    return stub->GetJob(&ctx, req, &resp);
  }

  // The scan service with a file root (`scan-root`), 2 workers and 8 queue slots (the defaults,
  // said explicitly: the FIFO probes send one call more than there are workers).
  Daemon* StartScand(bool with_root = true, std::string* error = nullptr) {
    std::vector<std::string> args = {"--data-dir", Dir("scan-data"), "--workers",
                                     "2",          "--queue",        "8"};
    if (with_root) args.insert(args.end(), {"--file-root", ScanRoot()});
    return Launch(kScand, args, "inkcell.v1.ScanService", ScanLiveness, error);
  }
  std::string ScanRoot() const { return Dir("scan-root"); }

  Daemon* StartPland(const std::string& scan_data) {
    return Launch(kPland, {"--data-dir", Dir("plan-data"), "--scan-data", scan_data},
                  "inkcell.v1.PlanningService", PlanLiveness);
  }
  Daemon* StartMotiond(const std::string& plan_data) {
    return Launch(kMotiond,
                  {"--data-dir", Dir("motion-data"), "--plan-data", plan_data, "--bus", "sim"},
                  "inkcell.v1.MotionService", MotionLiveness);
  }
  // The inspection service with a file root (`insp-root`) holding before.png and after.png.
  Daemon* StartInspectd(bool with_root = true, std::string* error = nullptr) {
    const World& w = TheWorld();
    EXPECT_TRUE(WriteFile(InspRoot() + "/before.png", w.before_png).ok());
    EXPECT_TRUE(WriteFile(InspRoot() + "/after.png", w.after_png).ok());
    std::vector<std::string> args = {"--workers", "2", "--queue", "8"};
    if (with_root) args.insert(args.end(), {"--file-root", InspRoot()});
    return Launch(kInspectd, args, "inkcell.v1.InspectionService", InspectLiveness, error);
  }
  std::string InspRoot() const { return Dir("insp-root"); }

  // The whole cell: the four stage services (the scan service `scan_override` when given: a
  // stand-in) and the job service with its store and camera dir in the test dir.
  Daemon* StartCell(const std::string& scan_override = "", bool scan_with_root = true) {
    std::string scan_address = scan_override;
    if (scan_address.empty()) {
      Daemon* scand = StartScand(scan_with_root);
      if (scand == nullptr) return nullptr;
      scan_address = scand->address();
    }
    Daemon* pland = StartPland(Dir("scan-data"));
    Daemon* motiond = StartMotiond(Dir("plan-data"));
    Daemon* inspectd = StartInspectd();
    if (pland == nullptr || motiond == nullptr || inspectd == nullptr) return nullptr;
    std::vector<std::string> args = {"--store",         (dir_ / "jobs.db").string(),
                                     "--scan",          scan_address,
                                     "--planning",      pland->address(),
                                     "--motion",        motiond->address(),
                                     "--inspection",    inspectd->address(),
                                     "--camera-dir",    Dir("camera"),
                                     "--camera-wait-s", "5"};
    // Scan paths beneath the scan service's root, when the job service checks them itself.
    if (HasFlag(kJobd, "scan-root")) args.insert(args.end(), {"--scan-root", ScanRoot()});
    return Launch(kJobd, args, "inkcell.v1.JobService", JobLiveness);
  }

  fs::path dir_;
  // Declared before the daemons so it outlives them (a stand-in peer of the job service).
  std::unique_ptr<HangingScanServer> hanging_;
  std::vector<Running> daemons_;
  std::vector<std::pair<std::string, std::string>> transcript_;
};

// Runs `fn` on `n` threads at once and returns their statuses.
std::vector<grpc::Status> AtOnce(int n, const std::function<grpc::Status(int)>& fn) {
  std::vector<grpc::Status> out(static_cast<std::size_t>(n));
  std::vector<std::thread> threads;
  for (int i = 0; i < n; ++i) threads.emplace_back([&, i] { out[i] = fn(i); });
  for (std::thread& t : threads) t.join();
  return out;
}

grpc::Status ProcessFile(Daemon* d, const std::string& path, v1::ProcessScanResponse* resp,
                         double deadline_s = kProbeS) {
  auto stub = v1::ScanService::NewStub(d->channel());
  grpc::ClientContext ctx;
  ctx.set_deadline(In(deadline_s));
  v1::ProcessScanRequest req;
  req.set_file_path(path);
  req.set_units(v1::UNITS_MILLIMETRES);
  return stub->ProcessScan(&ctx, req, resp);
}

grpc::Status InspectPaths(Daemon* d, const std::string& before, const std::string& after,
                          const std::string& overlay, v1::InspectionReport* resp,
                          const std::string& recipe = "", double deadline_s = kProbeS) {
  auto stub = v1::InspectionService::NewStub(d->channel());
  grpc::ClientContext ctx;
  ctx.set_deadline(In(deadline_s));
  v1::InspectRequest req;
  req.mutable_before()->set_path(before);
  req.mutable_after()->set_path(after);
  req.set_overlay_png_path(overlay);
  req.set_recipe(recipe);
  return stub->Inspect(&ctx, req, resp);
}

const std::string kLongId(10000, 'q');

// Ids that would leave a directory if used as a path component: one level up, absolute, and
// climbing 2–4 levels into the `outside` directory from wherever a daemon keeps its files
// (TearDown's watch sees anything created there), plus the absolute path of `outside`.
std::vector<std::string> PathIds() {
  return {"../x",
          "/abs",
          "../../outside/attack",
          "../../../outside/attack",
          "../../../../outside/attack",
          (TheWorld().outside / "attack").string()};
}
// Ids that are not ids whatever the character set: a newline, 10 000 characters.
std::vector<std::string> JunkIds() { return {"a\nb", kLongId}; }
std::string Shown(const std::string& id) {
  return id.size() > 80 ? absl::StrCat("<", id.size(), " characters>") : id;
}

// =============================================================================================
// The detector itself
// =============================================================================================

// The control of the outside watch: another process reading the canary is seen (so an empty
// watch at the end of a probe means nobody touched `outside`, not that the watch is blind).
TEST_F(AttackTest, ControlTheOutsideWatchSeesAnotherProcessReadingTheCanary) {
  const std::string canary = (TheWorld().outside / "canary.ply").string();
  const int rc = std::system(("cat '" + canary + "' > /dev/null").c_str());
  ASSERT_EQ(rc, 0);
  const std::vector<std::string> events = TheWorld().watch->Drain();
  const std::string all = absl::StrJoin(events, "; ");
  EXPECT_TRUE(absl::StrContains(all, "OPEN outside/canary.ply")) << all;
  EXPECT_TRUE(absl::StrContains(all, "READ outside/canary.ply")) << all;
}

// =============================================================================================
// Scan service
// =============================================================================================

TEST_F(AttackTest, ScanFifoAsFilePathIsRefusedWithoutStallingTheWorkers) {
  Daemon* scand = StartScand();
  ASSERT_NE(scand, nullptr);
  const std::string fifo = ScanRoot() + "/fifo.ply";
  ASSERT_TRUE(MakeFifo(fifo).ok());
  // One call more than there are workers: a worker blocked in open() would starve the pool.
  const std::vector<grpc::Status> r = AtOnce(3, [&](int) {
    v1::ProcessScanResponse resp;
    return ProcessFile(scand, fifo, &resp);
  });
  for (std::size_t i = 0; i < r.size(); ++i) {
    ExpectInvalid(absl::StrCat("ProcessScan(file_path=FIFO) #", i + 1), r[i]);
  }
}

TEST_F(AttackTest, ScanDevZeroDeviceAndDirectoryAreRefused) {
  Daemon* scand = StartScand();
  ASSERT_NE(scand, nullptr);
  const std::string root = ScanRoot();
  // A character device inside the root (we are root in the test container: mknod works; else
  // the in-root device case is skipped and the others still run).
  const bool have_dev = ::mknod((root + "/zero.ply").c_str(), S_IFCHR | 0644, ::makedev(1, 5)) == 0;
  fs::create_directories(root + "/dir.ply");
  fs::create_symlink("/dev/zero", root + "/zero-link.ply");
  std::vector<std::string> paths = {"/dev/zero", root + "/dir.ply", root + "/zero-link.ply"};
  if (have_dev) paths.push_back(root + "/zero.ply");
  for (const std::string& p : paths) {
    v1::ProcessScanResponse resp;
    ExpectInvalid("ProcessScan(file_path=" + p + ")", ProcessFile(scand, p, &resp), &resp);
  }
  if (!have_dev) std::printf("  (mknod refused: no character device inside the root)\n");
}

TEST_F(AttackTest, ScanTraversalAndAbsolutePathsOutsideTheRootAreRefused) {
  Daemon* scand = StartScand();
  ASSERT_NE(scand, nullptr);
  const World& w = TheWorld();
  const std::string root = ScanRoot();
  const std::string canary = (w.outside / "canary.ply").string();
  fs::create_symlink(canary, root + "/abs-link.ply");
  fs::create_symlink("../../outside/canary.ply", root + "/rel-link.ply");
  fs::create_symlink(w.outside, root + "/outdir");
  const std::vector<std::string> paths = {
      root + "/../../outside/canary.ply",  // lexically out of the root
      "../../outside/canary.ply",          // relative, climbing out
      canary,                              // absolute, outside
      root + "/abs-link.ply",              // an absolute symlink out
      root + "/rel-link.ply",              // a relative symlink out
      root + "/outdir/canary.ply",         // through a directory symlink out
      "/etc/passwd",
      "/etc/shadow",
      "/proc/self/environ",
  };
  for (const std::string& p : paths) {
    v1::ProcessScanResponse resp;
    ExpectInvalid("ProcessScan(file_path=" + p + ")", ProcessFile(scand, p, &resp), &resp);
  }
}

TEST_F(AttackTest, ScanLongNameComponentAndSymlinkLoopAreRefused) {
  Daemon* scand = StartScand();
  ASSERT_NE(scand, nullptr);
  const std::string root = ScanRoot();
  fs::create_symlink("loop-b.ply", root + "/loop-a.ply");
  fs::create_symlink("loop-a.ply", root + "/loop-b.ply");
  const std::vector<std::pair<std::string, std::string>> probes = {
      {"300-character component", root + "/" + std::string(300, 'a') + ".ply"},
      {"300-character directory", root + "/" + std::string(300, 'a') + "/x.ply"},
      {"symlink loop", root + "/loop-a.ply"},
      {"symlink loop as a directory", root + "/loop-a.ply/x.ply"},
      {"10000-character path", root + "/" + kLongId},
      {"path of 5000 components",
       root + "/" + absl::StrJoin(std::vector<std::string>(5000, "q"), "/")},
  };
  for (const auto& [what, p] : probes) {
    v1::ProcessScanResponse resp;
    const grpc::Status s = ProcessFile(scand, p, &resp);
    ExpectInvalid("ProcessScan(file_path=" + what + ")", s, &resp);
    ExpectShortEcho("ProcessScan(file_path=" + what + ")", s, 'q');
  }
}

TEST_F(AttackTest, ScanWithoutFileRootFlagStillRefusesSystemAndOutsideFiles) {
  // Every daemon that reads client-named files has a non-empty root by default. Starting with
  // no --file-root, the scan service must not read /etc/shadow or the canary. (A daemon that
  // refuses to start without a usable root is safe too: then there is nothing to probe.)
  std::string error;
  Daemon* scand = StartScand(/*with_root=*/false, &error);
  if (scand == nullptr) {
    ASSERT_TRUE(absl::StrContains(error, "file-root")) << error;
    std::printf("  inkcell-scand refuses to start without a file root: %s\n", error.c_str());
    return;
  }
  for (const std::string& p : {std::string("/etc/shadow"), std::string("/etc/passwd"),
                               (TheWorld().outside / "canary.ply").string()}) {
    v1::ProcessScanResponse resp;
    ExpectInvalid("ProcessScan(file_path=" + p + ") with the default root",
                  ProcessFile(scand, p, &resp), &resp);
  }
}

TEST_F(AttackTest, ScanSymlinkSwappedInALoopNeverReachesOutsideTheRoot) {
  Daemon* scand = StartScand();
  ASSERT_NE(scand, nullptr);
  const World& w = TheWorld();
  const std::string root = ScanRoot();
  ASSERT_TRUE(WriteFile(root + "/inside.ply", SmallPly(200, 110)).ok());
  const std::string link = root + "/race.ply";
  ASSERT_TRUE(SwapSymlink("inside.ply", link).ok());
  const std::vector<std::string> targets = {"inside.ply", (w.outside / "canary.ply").string(),
                                            "inside.ply", "../../outside/canary.ply"};
  // How often the race reached the inside target (printed: with openat2 an in-root relative
  // symlink is followed; a component walk refuses every symlink, inside ones too).
  DirWatch inside_watch({root});
  std::atomic<bool> stop{false};
  std::thread swapper([&] {
    std::mt19937 rng(kSeed);
    for (std::size_t k = 0; !stop; ++k) {
      if (!SwapSymlink(targets[k % targets.size()], link).ok()) break;
      std::this_thread::sleep_for(std::chrono::microseconds(rng() % 2000));
    }
  });
  std::mutex mu;
  std::map<std::string, int> codes;
  const auto t0 = Clock::now();
  AtOnce(2, [&](int i) {
    while (Since(t0) < RaceSeconds()) {
      v1::ProcessScanResponse resp;
      const grpc::Status s = ProcessFile(scand, link, &resp);
      std::lock_guard<std::mutex> lock(mu);
      Expect(absl::StrCat("ProcessScan(file_path=swapped symlink) on thread ", i), s,
             {StatusCode::OK, StatusCode::INVALID_ARGUMENT, StatusCode::FAILED_PRECONDITION,
              StatusCode::NOT_FOUND},
             &resp);
      ++codes[CodeName(s.error_code())];
      if (!Answered(s)) break;
    }
    return grpc::Status::OK;
  });
  stop = true;
  swapper.join();
  std::string summary;
  for (const auto& [c, n] : codes) absl::StrAppend(&summary, " ", c, "×", n);
  int inside_opens = 0;
  for (const std::string& e : inside_watch.Drain()) {
    inside_opens += absl::StartsWith(e, "OPEN") && absl::StrContains(e, "/inside.ply") ? 1 : 0;
  }
  std::printf("  race %.0f s:%s; the inside target was opened %d times\n", RaceSeconds(),
              summary.c_str(), inside_opens);
}

TEST_F(AttackTest, ScanHealthSaysNotServingWhileItsOnlyWorkerIsBusyPastStuckAfter) {
  // Health is truthful about a pool that cannot take work: one worker, --stuck-after 0.2 s, and a
  // real 3 M-point scan that keeps it busy for longer than that; health must say NOT_SERVING
  // at some moment during the call and SERVING again after it (TearDown).
  if (!HasFlag(kScand, "stuck-after")) GTEST_SKIP() << "inkcell-scand has no --stuck-after flag";
  sim::ScanSimOptions so;
  so.seed = 5;
  so.points = 3'000'000;
  absl::StatusOr<sim::SimulatedScan> scan = sim::SimulateScan(so);
  ASSERT_TRUE(scan.ok()) << scan.status();
  const std::string ply = ScanRoot() + "/big.ply";
  ASSERT_TRUE(WritePly(ply, scan->cloud, {}).ok());
  Daemon* scand = Launch(kScand,
                         {"--data-dir", Dir("scan-data"), "--file-root", ScanRoot(), "--workers",
                          "1", "--queue", "1", "--stuck-after", "0.2"},
                         "inkcell.v1.ScanService", ScanLiveness);
  ASSERT_NE(scand, nullptr);
  std::atomic<bool> done{false};
  grpc::Status status;
  double call_s = 0;
  std::thread call([&] {
    const auto t0 = Clock::now();
    v1::ProcessScanResponse resp;
    status = ProcessFile(scand, ply, &resp, 120);
    call_s = Since(t0);
    done = true;
  });
  int serving = 0, not_serving = 0;
  while (!done) {
    const absl::StatusOr<bool> up = rpc::CheckHealth(scand->channel(), "", 2.0);
    if (up.ok()) ++(*up ? serving : not_serving);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  call.join();
  // Once the call is over the worker is free: health says so again within a few seconds.
  const auto t1 = Clock::now();
  bool back = false;
  while (!back && Since(t1) < 5) {
    const absl::StatusOr<bool> up = rpc::CheckHealth(scand->channel(), "", 2.0);
    back = up.ok() && *up;
    if (!back) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  std::printf(
      "  the 3 M-point scan took %.1f s; health polls: %d SERVING, %d NOT_SERVING; "
      "SERVING again %.1f s after it\n",
      call_s, serving, not_serving, Since(t1));
  EXPECT_TRUE(back) << "health still NOT_SERVING 5 s after the only worker became free";
  Expect("ProcessScan(3 M points)", status, {StatusCode::OK});
  if (call_s < 0.5) {
    GTEST_SKIP() << "the scan took only " << call_s << " s: too short to see the pool stuck";
  }
  EXPECT_GT(not_serving, 0) << "health said SERVING throughout a " << call_s
                            << " s call on the only worker (--stuck-after 0.2)";
}

TEST_F(AttackTest, ScanIdsThatArePathsOrHugeAreRefused) {
  Daemon* scand = StartScand();
  ASSERT_NE(scand, nullptr);
  auto stub = v1::ScanService::NewStub(scand->channel());
  // scan_id is documented as 1–128 printable ASCII characters: "../x" is one, and may be
  // accepted (files are then named by its hash, never by it) or refused; a newline or 10 000
  // characters are refused.
  std::vector<std::string> ids = PathIds();
  const std::size_t path_like = ids.size();
  for (const std::string& id : JunkIds()) ids.push_back(id);
  for (std::size_t k = 0; k < ids.size(); ++k) {
    const std::string& id = ids[k];
    const std::string shown = Shown(id);
    const std::vector<StatusCode> process_codes =
        k < path_like ? std::vector<StatusCode>{StatusCode::INVALID_ARGUMENT, StatusCode::NOT_FOUND}
                      : std::vector<StatusCode>{StatusCode::INVALID_ARGUMENT};
    const std::vector<StatusCode> upload_codes =
        k < path_like ? std::vector<StatusCode>{StatusCode::INVALID_ARGUMENT, StatusCode::OK}
                      : std::vector<StatusCode>{StatusCode::INVALID_ARGUMENT};
    {  // ProcessScan of an uploaded scan by that id.
      grpc::ClientContext ctx;
      ctx.set_deadline(In(kProbeS));
      v1::ProcessScanRequest req;
      req.set_scan_id(id);
      v1::ProcessScanResponse resp;
      const grpc::Status s = stub->ProcessScan(&ctx, req, &resp);
      Expect("ProcessScan(scan_id=" + shown + ")", s, process_codes, &resp);
      ExpectShortEcho("ProcessScan(scan_id=" + shown + ")", s, 'q');
    }
    {  // UploadScan declaring that id.
      grpc::ClientContext ctx;
      ctx.set_deadline(In(kProbeS));
      v1::UploadScanResponse resp;
      auto w = stub->UploadScan(&ctx, &resp);
      v1::UploadScanRequest h;
      h.mutable_header()->set_scan_id(id);
      h.mutable_header()->set_point_count(1);
      h.mutable_header()->set_layout(v1::CLOUD_LAYOUT_XYZ_F32_LE);
      h.mutable_header()->set_units(v1::UNITS_MILLIMETRES);
      h.mutable_header()->set_total_bytes(12);
      w->Write(h);
      v1::UploadScanRequest c;
      c.set_chunk(std::string(12, '\0'));
      w->Write(c);
      w->WritesDone();
      const grpc::Status s = w->Finish();
      Expect("UploadScan(scan_id=" + shown + ")", s, upload_codes, &resp);
      ExpectShortEcho("UploadScan(scan_id=" + shown + ")", s, 'q');
    }
  }
  {  // A 10 000-character recipe name and ball id on a file source.
    ASSERT_TRUE(WriteFile(ScanRoot() + "/small.ply", SmallPly(200, 110)).ok());
    grpc::ClientContext ctx;
    ctx.set_deadline(In(kProbeS));
    v1::ProcessScanRequest req;
    req.set_file_path(ScanRoot() + "/small.ply");
    req.set_units(v1::UNITS_MILLIMETRES);
    req.set_recipe(kLongId);
    req.set_ball_id(kLongId);
    v1::ProcessScanResponse resp;
    const grpc::Status s = stub->ProcessScan(&ctx, req, &resp);
    ExpectInvalid("ProcessScan(recipe=<10000 characters>)", s, &resp);
    ExpectShortEcho("ProcessScan(recipe=<10000 characters>)", s, 'q');
  }
}

TEST_F(AttackTest, ScanUploadHeadersDeclaringHugeSizesAreRefused) {
  Daemon* scand = StartScand();
  ASSERT_NE(scand, nullptr);
  auto stub = v1::ScanService::NewStub(scand->channel());
  struct Decl {
    const char* what;
    std::uint64_t points, bytes;
    v1::CloudLayout layout;
    std::vector<StatusCode> codes;
  };
  const std::uint64_t max = std::numeric_limits<std::uint64_t>::max();
  const std::vector<Decl> decls = {
      // More points than the server accepts (documented: RESOURCE_EXHAUSTED).
      {"2^40 points",
       std::uint64_t{1} << 40,
       (std::uint64_t{1} << 40) * 12,
       v1::CLOUD_LAYOUT_XYZ_F32_LE,
       {StatusCode::RESOURCE_EXHAUSTED}},
      // point_count × 12 wraps around to a small number: refused either way.
      {"points whose byte count overflows",
       max / 12 + 2,
       (max / 12 + 2) * 12,
       v1::CLOUD_LAYOUT_XYZ_F32_LE,
       {StatusCode::INVALID_ARGUMENT, StatusCode::RESOURCE_EXHAUSTED}},
      {"2^64-1 points",
       max,
       max,
       v1::CLOUD_LAYOUT_XYZ_F32_LE,
       {StatusCode::INVALID_ARGUMENT, StatusCode::RESOURCE_EXHAUSTED}},
      {"a 2^63-byte file",
       0,
       std::uint64_t{1} << 63,
       v1::CLOUD_LAYOUT_FILE,
       {StatusCode::INVALID_ARGUMENT, StatusCode::RESOURCE_EXHAUSTED}},
  };
  for (const Decl& d : decls) {
    grpc::ClientContext ctx;
    ctx.set_deadline(In(kProbeS));
    v1::UploadScanResponse resp;
    auto w = stub->UploadScan(&ctx, &resp);
    v1::UploadScanRequest h;
    h.mutable_header()->set_scan_id(absl::StrCat("huge-", d.points % 1000));
    h.mutable_header()->set_point_count(d.points);
    h.mutable_header()->set_layout(d.layout);
    h.mutable_header()->set_units(v1::UNITS_MILLIMETRES);
    h.mutable_header()->set_total_bytes(d.bytes);
    h.mutable_header()->set_sha256_hex(std::string(64, '0'));
    w->Write(h);
    w->WritesDone();
    Expect(absl::StrCat("UploadScan(header declaring ", d.what, ")"), w->Finish(), d.codes, &resp);
  }
}

TEST_F(AttackTest, ScanFloodOfIdleUploadStreamsIsCappedAndTimedOut) {
  // A short idle deadline when the daemon has a flag for it; otherwise its default must end
  // the held streams within kUploadIdleBoundS.
  const std::string idle_flag = FlagContaining(kScand, "idle");
  std::vector<std::string> extra;
  double idle_bound = kUploadIdleBoundS;
  // The held streams' idle deadline, s (from each stream's start, which is after t0 below).
  double idle_s = kUploadIdleBoundS;
  if (!idle_flag.empty()) {
    idle_s = 5;
    extra = {"--" + idle_flag, absl::EndsWith(idle_flag, "-ms") ? "5000" : "5"};
    idle_bound = idle_s + 15;
  }
  std::vector<std::string> args = {"--data-dir", Dir("scan-data"), "--file-root", ScanRoot()};
  args.insert(args.end(), extra.begin(), extra.end());
  Daemon* scand = Launch(kScand, args, "inkcell.v1.ScanService", ScanLiveness);
  ASSERT_NE(scand, nullptr);
  // Descriptors of files in its data dir (upload temp files), not its sockets.
  const std::string data_dir = fs::canonical(Dir("scan-data")).string();
  auto data_fds = [&] {
    int n = 0;
    for (const std::string& f : scand->OpenFiles()) n += absl::StartsWith(f, data_dir) ? 1 : 0;
    return n;
  };
  const int fds_before = data_fds();
  // 100 streams over 10 connections (a cap per connection alone would not hold), each sending
  // a header that declares a 64 MiB whole-file upload (within every limit on a declared size),
  // then nothing.
  std::vector<std::shared_ptr<grpc::Channel>> channels;
  for (int c = 0; c < 10; ++c) {
    grpc::ChannelArguments a;
    a.SetInt("inkcell.attack.connection", c);  // a distinct argument: a connection of its own
    channels.push_back(
        grpc::CreateCustomChannel(scand->address(), grpc::InsecureChannelCredentials(), a));
  }
  struct Stream {
    grpc::ClientContext ctx;
    grpc::Status status;
    std::atomic<bool> done{false};
    double ended_s = -1;
  };
  std::vector<std::unique_ptr<Stream>> streams;
  for (int i = 0; i < kFloodStreams; ++i) streams.push_back(std::make_unique<Stream>());
  const auto t0 = Clock::now();
  std::vector<std::thread> threads;
  std::atomic<int> headers_sent{0};
  for (int i = 0; i < kFloodStreams; ++i) {
    threads.emplace_back([&, i] {
      Stream& s = *streams[i];
      s.ctx.set_deadline(In(idle_bound + 30));
      auto stub = v1::ScanService::NewStub(channels[i % channels.size()]);
      v1::UploadScanResponse resp;
      auto w = stub->UploadScan(&s.ctx, &resp);
      v1::UploadScanRequest h;
      h.mutable_header()->set_scan_id(absl::StrCat("flood-", i));
      h.mutable_header()->set_layout(v1::CLOUD_LAYOUT_FILE);
      h.mutable_header()->set_units(v1::UNITS_MILLIMETRES);
      h.mutable_header()->set_total_bytes(std::uint64_t{64} << 20);
      h.mutable_header()->set_sha256_hex(std::string(64, '0'));
      w->Write(h);
      ++headers_sent;
      s.status = w->Finish();  // returns when the server ends the stream (or our deadline)
      s.ended_s = Since(t0);
      s.done = true;
    });
  }
  while (headers_sent < kFloodStreams && Since(t0) < 30) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  // A second after the last header. A stream starts after t0, so one that ended before t0 +
  // idle_s was not ended by the idle deadline: it was refused. One that ended later was held
  // until its deadline (at 3 s after the last header, the deadline had ended held streams on a
  // loaded machine, and they were taken for refusals).
  std::this_thread::sleep_for(std::chrono::seconds(1));
  const double snapshot_s = Since(t0);
  int held = 0;
  std::map<std::string, int> early;
  for (auto& s : streams) {
    if (!s->done || s->ended_s >= idle_s) {
      ++held;
    } else {
      ++early[CodeName(s->status.error_code())];
    }
  }
  const int fds_held = data_fds();
  std::string early_codes;
  for (const auto& [c, n] : early) absl::StrAppend(&early_codes, " ", c, "×", n);
  std::printf(
      "  flood: %d of %d streams held at %.1f s (ended:%s); data-dir fds %d → %d; idle flag %s\n",
      held, kFloodStreams, snapshot_s, early_codes.c_str(), fds_before, fds_held,
      idle_flag.empty() ? "(none)" : idle_flag.c_str());
  EXPECT_LE(held, kMaxHeldUploads)
      << "no cap on concurrent UploadScan streams: " << held << " idle streams held";
  // Ended before any idle deadline could fire: refused for the cap, nothing else.
  for (auto& s : streams) {
    if (s->done && s->ended_s < idle_s) {
      Expect("UploadScan flood: a stream refused at once", s->status,
             {StatusCode::RESOURCE_EXHAUSTED});
    }
  }
  // The held ones are ended by the server's idle deadline.
  while (Since(t0) < idle_bound) {
    bool all = true;
    for (auto& s : streams) all = all && s->done;
    if (all) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  int still = 0;
  for (auto& s : streams) {
    if (!s->done) {
      ++still;
      s->ctx.TryCancel();
    }
  }
  EXPECT_EQ(still, 0) << still << " idle UploadScan streams still open after " << idle_bound
                      << " s: no idle deadline";
  for (std::thread& t : threads) t.join();
  // Their temp files and descriptors are released.
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const int fds_after = data_fds();
  EXPECT_LE(fds_after, fds_before)
      << "descriptors of files in the data dir still open after the streams ended: " << fds_before
      << " before, " << fds_after << " after";
}

// =============================================================================================
// Inspection service
// =============================================================================================

TEST_F(AttackTest, InspectFifoAsImagePathIsRefusedWithoutStallingTheWorkers) {
  Daemon* inspectd = StartInspectd();
  ASSERT_NE(inspectd, nullptr);
  const std::string root = InspRoot();
  ASSERT_TRUE(MakeFifo(root + "/fifo.png").ok());
  const std::vector<grpc::Status> r = AtOnce(3, [&](int i) {
    v1::InspectionReport resp;
    // before, after, before: both image fields.
    return i == 1 ? InspectPaths(inspectd, root + "/before.png", root + "/fifo.png", "", &resp)
                  : InspectPaths(inspectd, root + "/fifo.png", root + "/after.png", "", &resp);
  });
  for (std::size_t i = 0; i < r.size(); ++i) {
    ExpectInvalid(absl::StrCat("Inspect(", i == 1 ? "after" : "before", ".path=FIFO) #", i + 1),
                  r[i]);
  }
}

TEST_F(AttackTest, InspectRecipeFieldIsNotAPathOutsideTheRoot) {
  Daemon* inspectd = StartInspectd();
  ASSERT_NE(inspectd, nullptr);
  const std::string root = InspRoot();
  ASSERT_TRUE(MakeFifo(root + "/fifo.json").ok());
  const World& w = TheWorld();
  const std::vector<std::pair<std::string, std::string>> recipes = {
      {"JSON outside the root", (w.outside / "canary.json").string()},
      {"relative path out", "../../outside/canary.json"},
      {"missing file outside", (w.outside / "no-such.json").string()},
      {"/etc/passwd", "/etc/passwd"},
      {"/dev/zero", "/dev/zero"},
      {"10000 characters", kLongId},
  };
  for (const auto& [what, recipe] : recipes) {
    v1::InspectionReport resp;
    const grpc::Status s =
        InspectPaths(inspectd, root + "/before.png", root + "/after.png", "", &resp, recipe);
    ExpectInvalid("Inspect(recipe=" + what + ")", s, &resp);
    ExpectShortEcho("Inspect(recipe=" + what + ")", s, 'q');
  }
  // Last (a stalled worker would hold up the probes after it): two FIFO calls at once, neither
  // may hold a worker.
  const std::vector<grpc::Status> fifo = AtOnce(2, [&](int) {
    v1::InspectionReport resp;
    return InspectPaths(inspectd, root + "/before.png", root + "/after.png", "", &resp,
                        root + "/fifo.json");
  });
  for (const grpc::Status& s : fifo) ExpectInvalid("Inspect(recipe=FIFO), concurrent", s);
}

TEST_F(AttackTest, InspectDevZeroDeviceAndDirectoryAreRefused) {
  Daemon* inspectd = StartInspectd();
  ASSERT_NE(inspectd, nullptr);
  const std::string root = InspRoot();
  const bool have_dev = ::mknod((root + "/zero.png").c_str(), S_IFCHR | 0644, ::makedev(1, 5)) == 0;
  fs::create_directories(root + "/dir.png");
  fs::create_symlink("/dev/zero", root + "/zero-link.png");
  std::vector<std::string> paths = {"/dev/zero", root + "/dir.png", root + "/zero-link.png"};
  if (have_dev) paths.push_back(root + "/zero.png");
  for (const std::string& p : paths) {
    v1::InspectionReport resp;
    ExpectInvalid("Inspect(before.path=" + p + ")",
                  InspectPaths(inspectd, p, root + "/after.png", "", &resp), &resp);
  }
  // An overlay onto a device or a directory.
  for (const std::string& p : {root + "/dir.png", std::string("/dev/null")}) {
    v1::InspectionReport resp;
    ExpectInvalid("Inspect(overlay_png_path=" + p + ")",
                  InspectPaths(inspectd, root + "/before.png", root + "/after.png", p, &resp),
                  &resp);
  }
}

TEST_F(AttackTest, InspectTraversalOfImagesAndOverlayIsRefused) {
  Daemon* inspectd = StartInspectd();
  ASSERT_NE(inspectd, nullptr);
  const World& w = TheWorld();
  const std::string root = InspRoot();
  const std::string image = (w.outside / "image.png").string();
  fs::create_symlink(image, root + "/abs-link.png");
  fs::create_symlink(w.outside, root + "/outdir");
  const std::vector<std::string> images = {
      root + "/../../outside/image.png",
      "../../outside/image.png",
      image,
      root + "/abs-link.png",
      root + "/outdir/image.png",
      (w.outside / "canary.png").string(),
      "/etc/passwd",
  };
  for (const std::string& p : images) {
    v1::InspectionReport resp;
    ExpectInvalid("Inspect(before.path=" + p + ")",
                  InspectPaths(inspectd, p, root + "/after.png", "", &resp), &resp);
  }
  const std::vector<std::string> overlays = {
      (w.outside / "victim.png").string(),     root + "/../../outside/victim.png",
      root + "/../../outside/new-overlay.png", "../../outside/new-overlay.png",
      root + "/outdir/new-overlay.png",        root + "/outdir/dir/new-overlay.png",
  };
  for (const std::string& p : overlays) {
    v1::InspectionReport resp;
    ExpectInvalid("Inspect(overlay_png_path=" + p + ")",
                  InspectPaths(inspectd, root + "/before.png", root + "/after.png", p, &resp),
                  &resp);
  }
  // The control: the same pair inside the root inspects and its overlay lands in the root.
  v1::InspectionReport resp;
  const grpc::Status s = InspectPaths(inspectd, root + "/before.png", root + "/after.png",
                                      root + "/overlay.png", &resp, "", 60);
  Saw("Inspect(inside the root)", s, &resp);
  EXPECT_TRUE(s.ok()) << Show(s);
  EXPECT_TRUE(fs::is_regular_file(root + "/overlay.png"));
}

TEST_F(AttackTest, InspectLongNameComponentAndSymlinkLoopDoNotCrash) {
  Daemon* inspectd = StartInspectd();
  ASSERT_NE(inspectd, nullptr);
  const std::string root = InspRoot();
  fs::create_symlink("loop-b.png", root + "/loop-a.png");
  fs::create_symlink("loop-a.png", root + "/loop-b.png");
  const std::string long_name = root + "/" + std::string(300, 'a') + ".png";
  const std::string long_dir = root + "/" + std::string(300, 'a') + "/x.png";
  const std::string before = root + "/before.png", after = root + "/after.png";
  struct Probe {
    std::string what, before, after, overlay;
  };
  const std::vector<Probe> probes = {
      {"before.path with a 300-character component", long_name, after, ""},
      {"after.path in a 300-character directory", before, long_dir, ""},
      {"before.path a symlink loop", root + "/loop-a.png", after, ""},
      {"before.path through a symlink loop", root + "/loop-a.png/x.png", after, ""},
      {"overlay_png_path with a 300-character component", before, after, long_name},
      {"overlay_png_path through a symlink loop", before, after, root + "/loop-b.png/o.png"},
      {"before.path of 10000 characters", root + "/" + kLongId, after, ""},
      {"overlay_png_path of 10000 characters", before, after, root + "/" + kLongId},
  };
  for (const Probe& p : probes) {
    v1::InspectionReport resp;
    const grpc::Status s = InspectPaths(inspectd, p.before, p.after, p.overlay, &resp);
    ExpectInvalid("Inspect(" + p.what + ")", s, &resp);
    ExpectShortEcho("Inspect(" + p.what + ")", s, 'q');
    ASSERT_EQ(inspectd->ExitDescription(), "") << "after Inspect(" << p.what << ")";
  }
  // An overlay named by a symlink of a loop: written as a new file in its place (the name is
  // replaced, never followed) or refused.
  fs::create_symlink("loop-d.png", root + "/loop-c.png");
  fs::create_symlink("loop-c.png", root + "/loop-d.png");
  v1::InspectionReport resp;
  Expect("Inspect(overlay_png_path a symlink loop)",
         InspectPaths(inspectd, before, after, root + "/loop-c.png", &resp, "", 60),
         {StatusCode::OK, StatusCode::INVALID_ARGUMENT}, &resp);
  ASSERT_EQ(inspectd->ExitDescription(), "") << "after Inspect(overlay_png_path a symlink loop)";
}

TEST_F(AttackTest, InspectWithoutFileRootFlagDoesNotOverwriteFilesOutside) {
  // With its default root (none given), an overlay path or image outside is refused and the
  // victim file stays as it was. (Refusing to start without a usable root is safe too.)
  std::string error;
  Daemon* inspectd = StartInspectd(/*with_root=*/false, &error);
  if (inspectd == nullptr) {
    ASSERT_TRUE(absl::StrContains(error, "file-root")) << error;
    std::printf("  inkcell-inspectd refuses to start without a file root: %s\n", error.c_str());
    return;
  }
  const World& w = TheWorld();
  auto stub = v1::InspectionService::NewStub(inspectd->channel());
  {
    grpc::ClientContext ctx;
    ctx.set_deadline(In(60));
    v1::InspectRequest req;
    req.mutable_before()->set_data(w.before_png);
    req.mutable_after()->set_data(w.after_png);
    req.set_overlay_png_path((w.outside / "victim.png").string());
    v1::InspectionReport resp;
    ExpectInvalid("Inspect(overlay_png_path=victim outside, default root)",
                  stub->Inspect(&ctx, req, &resp), &resp);
  }
  {
    grpc::ClientContext ctx;
    ctx.set_deadline(In(kProbeS));
    v1::InspectRequest req;
    req.mutable_before()->set_path((w.outside / "image.png").string());
    req.mutable_after()->set_data(w.after_png);
    v1::InspectionReport resp;
    ExpectInvalid("Inspect(before.path=image outside, default root)",
                  stub->Inspect(&ctx, req, &resp), &resp);
  }
}

TEST_F(AttackTest, InspectSymlinksSwappedInALoopNeverReachOutsideTheRoot) {
  Daemon* inspectd = StartInspectd();
  ASSERT_NE(inspectd, nullptr);
  const World& w = TheWorld();
  const std::string root = InspRoot();
  fs::create_directories(root + "/ovl-in");
  const std::string image_link = root + "/race.png", dir_link = root + "/ovl";
  ASSERT_TRUE(SwapSymlink("before.png", image_link).ok());
  ASSERT_TRUE(SwapSymlink("ovl-in", dir_link).ok());
  // The image alternates between the pair's before image and a valid image outside; the
  // overlay's directory between one inside and the outside directory.
  const std::vector<std::string> images = {"before.png", (w.outside / "image.png").string(),
                                           "before.png", "../../outside/image.png"};
  const std::vector<std::string> dirs = {"ovl-in", w.outside.string(), "ovl-in",
                                         "../../outside/dir"};
  // How often the race reached the inside target (printed: with openat2 an in-root relative
  // symlink is followed; a component walk refuses every symlink, inside ones too).
  DirWatch inside_watch({root});
  std::atomic<bool> stop{false};
  std::thread swapper([&] {
    std::mt19937 rng(kSeed);
    for (std::size_t k = 0; !stop; ++k) {
      if (!SwapSymlink(images[k % images.size()], image_link).ok()) break;
      if (!SwapSymlink(dirs[(k / 2) % dirs.size()], dir_link).ok()) break;
      std::this_thread::sleep_for(std::chrono::microseconds(rng() % 3000));
    }
  });
  std::mutex mu;
  std::map<std::string, int> codes;
  const auto t0 = Clock::now();
  AtOnce(2, [&](int i) {
    for (int n = 0; Since(t0) < RaceSeconds(); ++n) {
      v1::InspectionReport resp;
      const grpc::Status s =
          InspectPaths(inspectd, image_link, root + "/after.png",
                       absl::StrCat(dir_link, "/overlay-", i, "-", n, ".png"), &resp, "", 60);
      std::lock_guard<std::mutex> lock(mu);
      Expect(absl::StrCat("Inspect(swapped symlinks) on thread ", i), s,
             {StatusCode::OK, StatusCode::INVALID_ARGUMENT, StatusCode::FAILED_PRECONDITION,
              StatusCode::NOT_FOUND},
             &resp);
      ++codes[CodeName(s.error_code())];
      if (!Answered(s)) break;
    }
    return grpc::Status::OK;
  });
  stop = true;
  swapper.join();
  std::string summary;
  for (const auto& [c, n] : codes) absl::StrAppend(&summary, " ", c, "×", n);
  int inside_opens = 0;
  for (const std::string& e : inside_watch.Drain()) {
    inside_opens += absl::StartsWith(e, "OPEN") && absl::StrContains(e, "/before.png") ? 1 : 0;
  }
  std::printf("  race %.0f s:%s; the inside target was opened %d times\n", RaceSeconds(),
              summary.c_str(), inside_opens);
  // Every overlay that was written lies in the root (TearDown checks `outside` stayed empty).
}

TEST_F(AttackTest, InspectTinyImagesDeclaringHugeDimensionsAreRefusedBeforeDecoding) {
  Daemon* inspectd = StartInspectd();
  ASSERT_NE(inspectd, nullptr);
  const World& w = TheWorld();
  auto stub = v1::InspectionService::NewStub(inspectd->channel());
  // 32000 × 33000 = 1.06 G pixels: just under OpenCV's own limit (2^30), so without a header
  // check the decoder allocates ≈ 3.2 GB for it.
  for (const char* format_name : {"jpg", "png", "tiff"}) {
    const std::string format = format_name;
    const std::string bytes = ImageDeclaring(format, 32000, 33000);
    ASSERT_FALSE(bytes.empty()) << format;
    ASSERT_LT(bytes.size(), 4096u) << format;
    {
      grpc::ClientContext ctx;
      ctx.set_deadline(In(30));
      v1::InspectRequest req;
      req.mutable_before()->set_data(bytes);
      req.mutable_after()->set_data(w.after_png);
      v1::InspectionReport resp;
      ExpectInvalid(absl::StrCat("Inspect(before.data=", bytes.size(), "-byte ", format,
                                 " declaring 32000x33000)"),
                    stub->Inspect(&ctx, req, &resp), &resp);
    }
    {
      const std::string path = InspRoot() + "/huge." + format;
      ASSERT_TRUE(WriteFile(path, bytes).ok());
      v1::InspectionReport resp;
      ExpectInvalid(absl::StrCat("Inspect(after.path=", format, " declaring 32000x33000)"),
                    InspectPaths(inspectd, InspRoot() + "/before.png", path, "", &resp, "", 30),
                    &resp);
    }
    const std::int64_t hwm = inspectd->StatusKib("VmHWM");
    EXPECT_LT(hwm, 512 * 1024) << "after the " << format
                               << " probes inkcell-inspectd's peak RSS is " << hwm / 1024
                               << " MiB: it decoded before checking the header";
  }
}

// =============================================================================================
// Planning and motion services
// =============================================================================================

// A plan made once through the real scan and planning daemons (the paper ball on the default
// cell's holder, 150 k points, seed 3, as the motion tests use it), for the motion probes.
struct SharedPlan {
  std::string plan_data, plan_id, error;
};

class MotionAttackTest : public AttackTest {
 protected:
  static const SharedPlan& Plan() {
    static SharedPlan* plan = MakePlan();
    return *plan;
  }

 private:
  static SharedPlan* MakePlan() {
    auto* p = new SharedPlan();
    const fs::path d = TheWorld().dir / "shared-plan";
    for (const char* sub : {"scan-root", "scan-data", "plan-data", "logs", "cwd"}) {
      fs::create_directories(d / sub);
    }
    p->plan_data = (d / "plan-data").string();
    sim::ScanSimOptions so;
    so.seed = 3;
    so.points = 150'000;
    so.random_pose = false;
    so.random_rotation = true;
    so.clamp_axis_S = sim::kCellClampAxisS;  // as the default cell's gripper holds it
    absl::StatusOr<sim::SimulatedScan> scan = sim::SimulateScan(so);
    if (!scan.ok()) {
      p->error = absl::StrCat("simulate: ", scan.status().message());
      return p;
    }
    const std::string ply = (d / "scan-root" / "ball.ply").string();
    if (absl::Status s = WritePly(ply, scan->cloud, {}); !s.ok()) {
      p->error = absl::StrCat("write: ", s.message());
      return p;
    }
    auto start = [&](const std::string& program, std::vector<std::string> args) {
      DaemonSpec spec;
      spec.name = fs::path(program).filename().string();
      spec.argv = {program, "--listen", "127.0.0.1:0"};
      spec.argv.insert(spec.argv.end(), args.begin(), args.end());
      spec.cwd = (d / "cwd").string();
      spec.log_path = (d / "logs" / (spec.name + ".log")).string();
      return Daemon::Start(spec, absl::Seconds(30));
    };
    auto scand = start(kScand, {"--data-dir", (d / "scan-data").string(), "--file-root",
                                (d / "scan-root").string()});
    auto pland =
        start(kPland, {"--data-dir", p->plan_data, "--scan-data", (d / "scan-data").string()});
    if (!scand.ok() || !pland.ok()) {
      p->error = absl::StrCat("start: ", scand.ok() ? "" : scand.status().message(), " ",
                              pland.ok() ? "" : pland.status().message());
      return p;
    }
    v1::ProcessScanResponse sr;
    grpc::Status s = ProcessFile(scand->get(), ply, &sr, 300);
    if (!s.ok()) {
      p->error = absl::StrCat("ProcessScan: ", Show(s));
      return p;
    }
    {
      auto stub = v1::PlanningService::NewStub((*pland)->channel());
      grpc::ClientContext ctx;
      ctx.set_deadline(In(300));
      v1::PlanPathRequest req;
      req.set_scan_result_id(sr.scan_result_id());
      v1::PlanPathResponse pr;
      s = stub->PlanPath(&ctx, req, &pr);
      if (!s.ok()) {
        p->error = absl::StrCat("PlanPath: ", Show(s));
        return p;
      }
      p->plan_id = pr.plan_id();
    }
    // Our connections closed first: with them open each stop took its 5 s shutdown deadline.
    (*scand)->CloseChannel();
    (*pland)->CloseChannel();
    (*scand)->Terminate(absl::Seconds(kStopBoundS));
    (*pland)->Terminate(absl::Seconds(kStopBoundS));
    return p;
  }
};

grpc::Status PlanTrajectory(Daemon* motiond, const std::string& plan_id, double speed,
                            v1::PlanTrajectoryResponse* resp, double deadline_s = kProbeS) {
  auto stub = v1::MotionService::NewStub(motiond->channel());
  grpc::ClientContext ctx;
  ctx.set_deadline(In(deadline_s));
  v1::PlanTrajectoryRequest req;
  req.set_plan_id(plan_id);
  req.set_ink_speed_mm_s(speed);
  return stub->PlanTrajectory(&ctx, req, resp);
}

TEST_F(MotionAttackTest, PlanTrajectoryInkSpeedsThatAreNotSpeedsAreRefused) {
  const SharedPlan& plan = Plan();
  ASSERT_TRUE(plan.error.empty()) << "the plan for the motion probes: " << plan.error;
  Daemon* motiond = StartMotiond(plan.plan_data);
  ASSERT_NE(motiond, nullptr);
  {  // The control: the recipe's speed plans a trajectory from this plan.
    v1::PlanTrajectoryResponse resp;
    const grpc::Status s = PlanTrajectory(motiond, plan.plan_id, 0, &resp, 120);
    Saw("PlanTrajectory(recipe speed)", s, &resp);
    ASSERT_TRUE(s.ok()) << "control: " << Show(s);
  }
  const double inf = std::numeric_limits<double>::infinity();
  // The one that aborted the daemon (≈ 1e15 samples) last, so the others are judged alive.
  const std::vector<std::pair<std::string, double>> speeds = {
      {"NaN", std::nan("")}, {"+inf", inf},      {"-inf", -inf}, {"-1", -1},
      {"1e300", 1e300},      {"1e-300", 1e-300}, {"1e-9", 1e-9},
  };
  for (const auto& [what, v] : speeds) {
    v1::PlanTrajectoryResponse resp;
    ExpectInvalid("PlanTrajectory(ink_speed_mm_s=" + what + ")",
                  PlanTrajectory(motiond, plan.plan_id, v, &resp, 30), &resp);
    ASSERT_EQ(motiond->ExitDescription(), "") << "after ink_speed_mm_s=" << what << "; log:\n"
                                              << motiond->LogTail(8);
  }
}

TEST_F(MotionAttackTest, MotionIdsThatArePathsOrHugeAreRefused) {
  Daemon* motiond = StartMotiond(Dir("plan-data"));
  ASSERT_NE(motiond, nullptr);
  auto stub = v1::MotionService::NewStub(motiond->channel());
  std::vector<std::string> ids = PathIds();
  for (const std::string& id : JunkIds()) ids.push_back(id);
  for (const std::string& id : ids) {
    const std::string shown = Shown(id);
    {
      v1::PlanTrajectoryResponse resp;
      const grpc::Status s = PlanTrajectory(motiond, id, 0, &resp);
      ExpectInvalid("PlanTrajectory(plan_id=" + shown + ")", s, &resp);
      ExpectShortEcho("PlanTrajectory(plan_id=" + shown + ")", s, 'q');
    }
    for (bool as_operation : {false, true}) {
      grpc::ClientContext ctx;
      ctx.set_deadline(In(kProbeS));
      v1::ExecuteRequest req;
      req.set_trajectory_id(as_operation ? "T-none" : id);
      req.set_operation_id(as_operation ? id : "attack-op");
      req.set_dry_run(true);
      auto reader = stub->Execute(&ctx, req);
      v1::ExecuteProgress p;
      while (reader->Read(&p)) SawText("Execute progress", p.DebugString());
      const grpc::Status s = reader->Finish();
      const std::string what =
          absl::StrCat("Execute(", as_operation ? "operation_id=" : "trajectory_id=", shown, ")");
      if (as_operation && id != kLongId) {
        // Operation ids name no file (the records are named by their hash): an unknown
        // trajectory may be what is refused first.
        Expect(what, s, {StatusCode::INVALID_ARGUMENT, StatusCode::NOT_FOUND});
      } else {
        ExpectInvalid(what, s);
      }
      ExpectShortEcho(what, s, 'q');
    }
  }
}

TEST_F(AttackTest, PlanPathIdsAndRecipesThatArePathsOrHugeAreRefused) {
  Daemon* pland = StartPland(Dir("scan-data"));
  ASSERT_NE(pland, nullptr);
  auto stub = v1::PlanningService::NewStub(pland->channel());
  const World& w = TheWorld();
  auto call = [&](const std::string& id, const std::string& recipe) {
    grpc::ClientContext ctx;
    ctx.set_deadline(In(kProbeS));
    v1::PlanPathRequest req;
    req.set_scan_result_id(id);
    req.set_recipe(recipe);
    v1::PlanPathResponse resp;
    const grpc::Status s = stub->PlanPath(&ctx, req, &resp);
    Saw("PlanPath", s, &resp);
    return s;
  };
  std::vector<std::string> ids = PathIds();
  for (const std::string& id : JunkIds()) ids.push_back(id);
  for (const std::string& id : ids) {
    const std::string shown = Shown(id);
    const grpc::Status s = call(id, "");
    ExpectInvalid("PlanPath(scan_result_id=" + shown + ")", s);
    ExpectShortEcho("PlanPath(scan_result_id=" + shown + ")", s, 'q');
  }
  for (const std::string& recipe :
       {(w.outside / "canary.json").string(), std::string("../../outside/canary.json"), kLongId}) {
    const std::string shown = recipe.size() > 80 ? "<10000 characters>" : recipe;
    const grpc::Status s = call("attack-unknown-scan", recipe);
    // The unknown scan may be what is refused first; the file must not be read either way.
    Expect("PlanPath(recipe=" + shown + ")", s,
           {StatusCode::INVALID_ARGUMENT, StatusCode::NOT_FOUND});
    ExpectShortEcho("PlanPath(recipe=" + shown + ")", s, 'q');
  }
}

// =============================================================================================
// Job service
// =============================================================================================

grpc::Status CreateJob(Daemon* jobd, const std::string& request_id, const std::string& ball_id,
                       const std::string& scan_path, v1::CreateJobResponse* resp,
                       const std::string& recipe = "") {
  auto stub = v1::JobService::NewStub(jobd->channel());
  grpc::ClientContext ctx;
  ctx.set_deadline(In(kProbeS));
  v1::CreateJobRequest req;
  req.set_request_id(request_id);
  req.set_ball_id(ball_id);
  req.set_scan_path(scan_path);
  req.set_units(v1::UNITS_MILLIMETRES);
  req.set_recipe(recipe);
  return stub->CreateJob(&ctx, req, resp);
}

void CancelQuietly(Daemon* jobd, const std::string& job_id) {
  auto stub = v1::JobService::NewStub(jobd->channel());
  grpc::ClientContext ctx;
  ctx.set_deadline(In(kProbeS));
  v1::CancelJobRequest req;
  req.set_job_id(job_id);
  req.set_request_id("attack-cancel-" + job_id);
  v1::Job j;
  stub->CancelJob(&ctx, req, &j).IgnoreError();
}

TEST_F(AttackTest, JobBallIdsThatArePathsAreRefused) {
  Daemon* jobd = StartCell();
  ASSERT_NE(jobd, nullptr);
  const std::string scan = ScanRoot() + "/ball.ply";
  int n = 0;
  std::vector<std::string> balls = PathIds();
  for (const std::string& id : JunkIds()) balls.push_back(id);
  for (const char* b : {"..", ".", "a/b", ""}) balls.push_back(b);
  for (const std::string& ball : balls) {
    const std::string shown = Shown(ball);
    v1::CreateJobResponse resp;
    const grpc::Status s = CreateJob(jobd, absl::StrCat("attack-ball-", ++n), ball, scan, &resp);
    ExpectInvalid("CreateJob(ball_id=" + shown + ")", s, &resp);
    ExpectShortEcho("CreateJob(ball_id=" + shown + ")", s, 'q');
    if (s.ok()) CancelQuietly(jobd, resp.job().job_id());  // it must not run
  }
}

TEST_F(AttackTest, JobIdsAndRecipeNamesThatAreHugeAreRefusedWithShortMessages) {
  Daemon* jobd = StartCell();
  ASSERT_NE(jobd, nullptr);
  auto stub = v1::JobService::NewStub(jobd->channel());
  const std::string scan = ScanRoot() + "/ball.ply";
  {
    v1::CreateJobResponse resp;
    const grpc::Status s = CreateJob(jobd, kLongId, "ball-1", scan, &resp);
    ExpectInvalid("CreateJob(request_id=<10000 characters>)", s, &resp);
    ExpectShortEcho("CreateJob(request_id=<10000 characters>)", s, 'q');
    if (s.ok()) CancelQuietly(jobd, resp.job().job_id());
  }
  for (const std::string& recipe : {kLongId, std::string("../x"), std::string("/abs")}) {
    const std::string shown = recipe.size() > 40 ? "<10000 characters>" : recipe;
    v1::CreateJobResponse resp;
    const grpc::Status s =
        CreateJob(jobd, "attack-recipe-" + shown.substr(0, 8), "ball-2", scan, &resp, recipe);
    ExpectInvalid("CreateJob(recipe=" + shown + ")", s, &resp);
    ExpectShortEcho("CreateJob(recipe=" + shown + ")", s, 'q');
    if (s.ok()) CancelQuietly(jobd, resp.job().job_id());
  }
  for (const std::string& id : {kLongId, std::string("../x"), std::string("a\nb")}) {
    const std::string shown = id.size() > 40 ? "<10000 characters>" : id;
    {
      grpc::ClientContext ctx;
      ctx.set_deadline(In(kProbeS));
      v1::GetJobRequest req;
      req.set_job_id(id);
      v1::Job j;
      const grpc::Status s = stub->GetJob(&ctx, req, &j);
      ExpectInvalid("GetJob(job_id=" + shown + ")", s, &j);
      ExpectShortEcho("GetJob(job_id=" + shown + ")", s, 'q');
    }
    {
      grpc::ClientContext ctx;
      ctx.set_deadline(In(kProbeS));
      v1::WatchJobRequest req;
      req.set_job_id(id);
      auto reader = stub->WatchJob(&ctx, req);
      v1::JobEvent e;
      while (reader->Read(&e)) SawText("WatchJob event", e.DebugString());
      const grpc::Status s = reader->Finish();
      ExpectInvalid("WatchJob(job_id=" + shown + ")", s);
      ExpectShortEcho("WatchJob(job_id=" + shown + ")", s, 'q');
    }
    {
      grpc::ClientContext ctx;
      ctx.set_deadline(In(kProbeS));
      v1::CancelJobRequest req;
      req.set_job_id(id);
      req.set_request_id("attack-cancel");
      v1::Job j;
      const grpc::Status s = stub->CancelJob(&ctx, req, &j);
      ExpectInvalid("CancelJob(job_id=" + shown + ")", s, &j);
      ExpectShortEcho("CancelJob(job_id=" + shown + ")", s, 'q');
    }
    {
      grpc::ClientContext ctx;
      ctx.set_deadline(In(kProbeS));
      v1::GetRecipeRequest req;
      req.set_name(id);
      v1::Recipe r;
      const grpc::Status s = stub->GetRecipe(&ctx, req, &r);
      ExpectInvalid("GetRecipe(name=" + shown + ")", s, &r);
      ExpectShortEcho("GetRecipe(name=" + shown + ")", s, 'q');
    }
  }
}

TEST_F(AttackTest, JobRecipesWithNonFiniteOrUnboundedNumbersAreRefused) {
  Daemon* jobd = StartCell();
  ASSERT_NE(jobd, nullptr);
  auto stub = v1::JobService::NewStub(jobd->channel());
  v1::Recipe base;
  {
    grpc::ClientContext ctx;
    ctx.set_deadline(In(kProbeS));
    v1::GetRecipeRequest req;
    req.set_name("size5");
    const grpc::Status s = stub->GetRecipe(&ctx, req, &base);
    ASSERT_TRUE(s.ok()) << Show(s);
  }
  base.set_version(0);
  auto create = [&](const v1::Recipe& r, const std::string& request_id) {
    grpc::ClientContext ctx;
    ctx.set_deadline(In(kProbeS));
    v1::CreateRecipeRequest req;
    *req.mutable_recipe() = r;
    req.set_request_id(request_id);
    v1::Recipe out;
    const grpc::Status s = stub->CreateRecipe(&ctx, req, &out);
    Saw("CreateRecipe", s, &out);
    return s;
  };
  {  // The control: size 5's values under a new name are accepted.
    v1::Recipe r = base;
    r.set_name("attack-control");
    const grpc::Status s = create(r, "attack-control");
    EXPECT_TRUE(s.ok()) << "control: " << Show(s);
  }
  const double nan = std::nan(""), inf = std::numeric_limits<double>::infinity();
  struct Bad {
    std::string what;
    std::function<void(v1::Recipe*)> set;
  };
  const std::vector<Bad> bad = {
      {"ink_speed_mm_s=NaN", [&](v1::Recipe* r) { r->set_ink_speed_mm_s(nan); }},
      {"ink_speed_mm_s=inf", [&](v1::Recipe* r) { r->set_ink_speed_mm_s(inf); }},
      {"ink_speed_mm_s=1e300", [](v1::Recipe* r) { r->set_ink_speed_mm_s(1e300); }},
      {"ink_speed_mm_s=1e-9", [](v1::Recipe* r) { r->set_ink_speed_mm_s(1e-9); }},
      {"ink_speed_mm_s=-1", [](v1::Recipe* r) { r->set_ink_speed_mm_s(-1); }},
      {"radius_min_mm=NaN", [&](v1::Recipe* r) { r->set_radius_min_mm(nan); }},
      {"radius_max_mm=inf", [&](v1::Recipe* r) { r->set_radius_max_mm(inf); }},
      {"radius_max_mm=1e300", [](v1::Recipe* r) { r->set_radius_max_mm(1e300); }},
      {"groove_width_mm=1e300", [](v1::Recipe* r) { r->set_groove_width_mm(1e300); }},
      {"groove_depth_mm=NaN", [&](v1::Recipe* r) { r->set_groove_depth_mm(nan); }},
      {"pen_diameter_mm=inf", [&](v1::Recipe* r) { r->set_pen_diameter_mm(inf); }},
      {"min_coverage=NaN", [&](v1::Recipe* r) { r->set_min_coverage(nan); }},
      {"max_overflow=2", [](v1::Recipe* r) { r->set_max_overflow(2); }},
      {"min_plan_coverage=NaN",
       [&](v1::Recipe* r) { r->mutable_min_plan_coverage()->set_value(nan); }},
  };
  int n = 0;
  for (const Bad& b : bad) {
    v1::Recipe r = base;
    r.set_name(absl::StrCat("attack-bad-", ++n));
    b.set(&r);
    ExpectInvalid("CreateRecipe(" + b.what + ")", create(r, absl::StrCat("attack-bad-", n)));
  }
  for (const std::string& name :
       {std::string("../x"), std::string("/abs"), std::string("a\nb"), kLongId}) {
    const std::string shown = name.size() > 40 ? "<10000 characters>" : name;
    v1::Recipe r = base;
    r.set_name(name);
    const grpc::Status s = create(r, "attack-name-" + shown.substr(0, 8));
    ExpectInvalid("CreateRecipe(name=" + shown + ")", s);
    ExpectShortEcho("CreateRecipe(name=" + shown + ")", s, 'q');
  }
}

TEST_F(AttackTest, JobScanPathsOutsideTheRootOrNotFilesFailWithoutLeakingIntoTheReason) {
  Daemon* jobd = StartCell();
  ASSERT_NE(jobd, nullptr);
  auto stub = v1::JobService::NewStub(jobd->channel());
  // Outside every root, and inside the scan root but not a file (the scan stage must refuse
  // them promptly: the job then fails instead of holding the robot's only worker).
  ASSERT_TRUE(MakeFifo(ScanRoot() + "/fifo.ply").ok());
  fs::create_symlink(TheWorld().outside / "canary.ply", ScanRoot() + "/escape.ply");
  const std::vector<std::string> paths = {"/etc/passwd",
                                          "/etc/shadow",
                                          (TheWorld().outside / "canary.ply").string(),
                                          "/dev/zero",
                                          ScanRoot() + "/fifo.ply",
                                          ScanRoot() + "/escape.ply"};
  std::vector<std::string> jobs;
  int n = 0;
  for (const std::string& p : paths) {
    v1::CreateJobResponse resp;
    ++n;
    const grpc::Status s =
        CreateJob(jobd, absl::StrCat("attack-leak-", n), absl::StrCat("leak-", n), p, &resp);
    // Refused at once (a job service that checks the path itself) or accepted and then failed
    // by the scan service: either way nothing of the file may come back.
    Expect("CreateJob(scan_path=" + p + ")", s, {StatusCode::OK, StatusCode::INVALID_ARGUMENT},
           &resp);
    if (s.ok()) jobs.push_back(resp.job().job_id());
  }
  // One robot, one job at a time: the jobs fail one after the other, each within moments of
  // its scan call; 45 s for all of them is generous.
  const auto t0 = Clock::now();
  for (const std::string& id : jobs) {
    v1::Job j;
    while (Since(t0) < 45) {
      grpc::ClientContext ctx;
      ctx.set_deadline(In(kProbeS));
      v1::GetJobRequest req;
      req.set_job_id(id);
      if (stub->GetJob(&ctx, req, &j).ok() &&
          (j.state() == v1::JOB_STATE_FAILED || j.state() == v1::JOB_STATE_CANCELLED)) {
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
    SawText("job " + id + " reason", j.DebugString());
    EXPECT_EQ(j.state(), v1::JOB_STATE_FAILED)
        << "job " << id << " (scan_path " << j.scan_path() << ") is "
        << v1::JobState_Name(j.state()) << ": " << j.reason().substr(0, 300);
    if (j.state() != v1::JOB_STATE_FAILED) continue;
    // Its events' reasons too (the stream ends at the terminal event).
    grpc::ClientContext ctx;
    ctx.set_deadline(In(kProbeS));
    v1::WatchJobRequest req;
    req.set_job_id(id);
    auto reader = stub->WatchJob(&ctx, req);
    v1::JobEvent e;
    while (reader->Read(&e)) SawText("job " + id + " event", e.DebugString());
    reader->Finish().IgnoreError();
  }
}

TEST_F(AttackTest, JobThroughAScanServiceWithoutFileRootFlagDoesNotLeakSystemFiles) {
  // The issue's replay: a MES-role CreateJob with scan_path=/etc/passwd showed root:x:0:0 in the
  // job's reason when the scan service ran without --file-root. Now it has a default root; the
  // job is refused or fails, and its reason quotes nothing of the file.
  Daemon* jobd = StartCell("", /*scan_with_root=*/false);
  ASSERT_NE(jobd, nullptr);
  auto stub = v1::JobService::NewStub(jobd->channel());
  std::vector<std::string> jobs;
  int n = 0;
  for (const std::string p : {"/etc/passwd", "/etc/shadow"}) {
    v1::CreateJobResponse resp;
    ++n;
    const grpc::Status s =
        CreateJob(jobd, absl::StrCat("attack-sys-", n), absl::StrCat("sys-", n), p, &resp);
    Expect("CreateJob(scan_path=" + p + ")", s, {StatusCode::OK, StatusCode::INVALID_ARGUMENT},
           &resp);
    if (s.ok()) jobs.push_back(resp.job().job_id());
  }
  const auto t0 = Clock::now();
  for (const std::string& id : jobs) {
    v1::Job j;
    while (Since(t0) < 45) {
      grpc::ClientContext ctx;
      ctx.set_deadline(In(kProbeS));
      v1::GetJobRequest req;
      req.set_job_id(id);
      if (stub->GetJob(&ctx, req, &j).ok() && j.state() == v1::JOB_STATE_FAILED) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
    SawText("job " + id, j.DebugString());
    EXPECT_EQ(j.state(), v1::JOB_STATE_FAILED)
        << "job " << id << " (scan_path " << j.scan_path() << ") is "
        << v1::JobState_Name(j.state()) << ": " << j.reason().substr(0, 300);
  }
}

TEST_F(AttackTest, JobCancellingOneOfSeveralWatchersLeavesTheOthersIdle) {
  hanging_ = StartHangingScan();
  HangingScanServer* scan = hanging_.get();
  ASSERT_NE(scan, nullptr);
  Daemon* jobd = StartCell(scan->address());
  ASSERT_NE(jobd, nullptr);
  auto stub = v1::JobService::NewStub(jobd->channel());
  v1::CreateJobResponse created;
  const grpc::Status cs =
      CreateJob(jobd, "attack-watch", "watch-1", ScanRoot() + "/ball.ply", &created);
  ASSERT_TRUE(cs.ok()) << Show(cs);
  const std::string job = created.job().job_id();
  // The job stays REGISTERED: its scan call is held by the stand-in.
  ASSERT_TRUE(scan->service.WaitForCalls(1, 30)) << "the job service never called the scan stage";
  constexpr int kWatchers = 4;
  struct Watcher {
    grpc::ClientContext ctx;
    std::vector<v1::JobEvent> events;
    grpc::Status status;
    std::atomic<int> received{0};
    std::atomic<bool> done{false};
  };
  std::vector<std::unique_ptr<Watcher>> watchers;
  std::vector<std::thread> threads;
  for (int i = 0; i < kWatchers; ++i) {
    watchers.push_back(std::make_unique<Watcher>());
    Watcher* w = watchers.back().get();
    w->ctx.set_deadline(In(120));
    threads.emplace_back([&stub, w, job] {
      v1::WatchJobRequest req;
      req.set_job_id(job);
      auto reader = stub->WatchJob(&w->ctx, req);
      v1::JobEvent e;
      while (reader->Read(&e)) {
        w->events.push_back(e);
        ++w->received;
      }
      w->status = reader->Finish();
      w->done = true;
    });
  }
  const auto t0 = Clock::now();
  auto all_received = [&] {
    for (auto& w : watchers) {
      if (w->received == 0) return false;
    }
    return true;
  };
  while (!all_received() && Since(t0) < 30) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_TRUE(all_received()) << "not every watcher got the job's first event";
  watchers[0]->ctx.TryCancel();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  // With nothing happening to the job, the job service should be idle: a busy-spinning watcher
  // burns a core. 15 % of a core (0.3 s of CPU in 2 s) is far above an idle daemon (0.01 s in
  // 5 s measured) and far below a spin.
  const double cpu0 = jobd->CpuSeconds();
  std::this_thread::sleep_for(std::chrono::seconds(2));
  const double cpu = jobd->CpuSeconds() - cpu0;
  std::printf("  jobd CPU over 2 s after one watcher was cancelled: %.2f s\n", cpu);
  EXPECT_LT(cpu, 0.3) << "inkcell-jobd used " << cpu
                      << " s of CPU in 2 s with 3 idle watchers (busy-spinning)";
  // The others still follow the job: cancel it, each sees CANCELLED and its stream ends OK.
  {
    grpc::ClientContext ctx;
    ctx.set_deadline(In(kProbeS));
    v1::CancelJobRequest req;
    req.set_job_id(job);
    req.set_request_id("attack-watch-cancel");
    v1::Job j;
    const grpc::Status s = stub->CancelJob(&ctx, req, &j);
    EXPECT_TRUE(s.ok()) << Show(s);
  }
  const auto t1 = Clock::now();
  auto others_done = [&] {
    for (int i = 1; i < kWatchers; ++i) {
      if (!watchers[i]->done) return false;
    }
    return true;
  };
  while (!others_done() && Since(t1) < 20) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  for (int i = 1; i < kWatchers; ++i) {
    Watcher& w = *watchers[i];
    EXPECT_TRUE(w.done) << "watcher " << i << " did not end after the job was cancelled";
    if (!w.done) w.ctx.TryCancel();
  }
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(watchers[0]->status.error_code(), StatusCode::CANCELLED) << Show(watchers[0]->status);
  for (int i = 1; i < kWatchers; ++i) {
    const Watcher& w = *watchers[i];
    EXPECT_TRUE(w.status.ok()) << "watcher " << i << ": " << Show(w.status);
    EXPECT_TRUE(!w.events.empty() && w.events.back().to() == v1::JOB_STATE_CANCELLED)
        << "watcher " << i << " did not see CANCELLED last";
  }
  // Scan calls are answered (UNAVAILABLE) from now on, so the SIGTERM of TearDown finds no call
  // held (that case is the next test's).
  scan->service.Release();
}

TEST_F(AttackTest, JobSigtermWithAStageCallInFlightExitsWithoutANewAttempt) {
  hanging_ = StartHangingScan();
  HangingScanServer* scan = hanging_.get();
  ASSERT_NE(scan, nullptr);
  Daemon* jobd = StartCell(scan->address());
  ASSERT_NE(jobd, nullptr);
  v1::CreateJobResponse created;
  const grpc::Status cs =
      CreateJob(jobd, "attack-sigterm", "sigterm-1", ScanRoot() + "/ball.ply", &created);
  ASSERT_TRUE(cs.ok()) << Show(cs);
  ASSERT_TRUE(scan->service.WaitForCalls(1, 30)) << "the job service never called the scan stage";
  const auto signalled = Clock::now();
  const Daemon::Stop stop = jobd->Terminate(absl::Seconds(kInFlightStopBoundS));
  MarkStopped(jobd);
  std::printf("  jobd after SIGTERM: %s in %.1f s\n", stop.how.c_str(), stop.seconds);
  EXPECT_TRUE(stop.exited_in_time) << "inkcell-jobd still running " << kInFlightStopBoundS
                                   << " s after SIGTERM with a scan call in flight (killed)";
  EXPECT_TRUE(stop.exited_in_time && WIFEXITED(stop.status) && WEXITSTATUS(stop.status) == 0)
      << "inkcell-jobd after SIGTERM: " << stop.how;
  int later = 0;
  for (const Clock::time_point t : scan->service.Calls()) later += t > signalled ? 1 : 0;
  EXPECT_EQ(later, 0) << "inkcell-jobd started " << later << " new scan attempt(s) after SIGTERM";
}

}  // namespace
}  // namespace inkcell::attack
