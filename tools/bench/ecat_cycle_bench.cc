// ecat_cycle_bench: the EtherCAT cyclic loop for a while at the bus cycle, and how regular it
// was. Over a veth pair to the slave simulator process when run as root (the simulator end in a
// network namespace of its own, the master end here), otherwise over the in-memory link with the
// simulator in a thread. Runs the real executor (bring-up, enable, a slow sinusoid on all 7 axes,
// valve toggling) and prints cycle-period jitter p50/p99/max (µs, |period − cycle|), late cycles
// (a wake-up more than half a cycle after its slot), missed replies and the working-counter
// errors. Lost replies are tolerated here (up to 100 in a row) so the run lasts its duration.
//
//   ecat_cycle_bench [--seconds 60] [--cycle-ms 1] [--mode auto|veth|in-memory] [--rt-priority 80]
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <numbers>
#include <string>
#include <thread>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "common/command_line.h"
#include "services/motion/core/cell.h"
#include "services/motion/ethercat/executor.h"
#include "services/motion/ethercat/master.h"
#include "services/motion/ethercat/transport.h"
#include "sim/ecat/slave_chain.h"

namespace ec = inkcell::ethercat;

namespace {

int Sh(const std::string& cmd) { return std::system(cmd.c_str()); }

// The simulator process on the namespace end of a veth pair; cleaned up on destruction.
class VethSim {
 public:
  bool Start(int cpu_priority) {
    const std::string pid = std::to_string(getpid());
    ns_ = "inkbench" + pid;
    a_ = "ebm" + pid;
    b_ = "ebs" + pid;
    if (Sh("ip netns add " + ns_) != 0) return false;
    created_ = true;
    if (Sh(absl::StrCat("ip link add ", a_, " type veth peer name ", b_, " netns ", ns_)) != 0 ||
        Sh(absl::StrCat("sysctl -qw net.ipv6.conf.", a_, ".disable_ipv6=1")) != 0 ||
        Sh(absl::StrCat("ip netns exec ", ns_, " sysctl -qw net.ipv6.conf.", b_,
                        ".disable_ipv6=1")) != 0 ||
        Sh(absl::StrCat("ip link set ", a_, " up")) != 0 ||
        Sh(absl::StrCat("ip -n ", ns_, " link set ", b_, " up")) != 0) {
      return false;
    }
    sim_ = fork();
    if (sim_ == 0) {
      const std::string prio = std::to_string(cpu_priority);
      if (cpu_priority > 0) {
        execlp("ip", "ip", "netns", "exec", ns_.c_str(), "chrt", "-f", prio.c_str(),
               INKCELL_ECAT_SIM, "--interface", b_.c_str(), static_cast<char*>(nullptr));
      } else {
        execlp("ip", "ip", "netns", "exec", ns_.c_str(), INKCELL_ECAT_SIM, "--interface",
               b_.c_str(), static_cast<char*>(nullptr));
      }
      _exit(127);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    return sim_ > 0;
  }
  ~VethSim() {
    if (sim_ > 0) {
      kill(sim_, SIGTERM);
      waitpid(sim_, nullptr, 0);
    }
    if (created_) {
      Sh(absl::StrCat("ip link del ", a_, " 2>/dev/null"));
      Sh(absl::StrCat("ip netns del ", ns_, " 2>/dev/null"));
    }
  }
  const std::string& master_if() const { return a_; }

 private:
  std::string ns_, a_, b_;
  bool created_ = false;
  pid_t sim_ = -1;
};

}  // namespace

ABSL_FLAG(double, seconds, 60, "duration of the cyclic run, s (0..3600]");
ABSL_FLAG(double, cycle_ms, 1, "bus cycle, ms [0.1, 100]");
ABSL_FLAG(std::string, mode, "auto", "auto (veth when root), veth or in-memory");
ABSL_FLAG(int, rt_priority, geteuid() == 0 ? 80 : 0,
          "SCHED_FIFO priority of master and simulator (0 = off; default 80 as root)");

int main(int argc, char** argv) {
  inkcell::CommandLine command_line(
      "ecat_cycle_bench",
      "usage: ecat_cycle_bench [--seconds 60] [--cycle-ms 1] [--mode auto|veth|in-memory]\n\n"
      "Runs the EtherCAT cyclic loop against the slave simulator and prints the cycle-period\n"
      "jitter.\n\n"
      "example:\n  ecat_cycle_bench --seconds 60 --mode veth\n");
  command_line.TakeFlagsDefinedIn(__FILE__);
  if (std::optional<int> exit = command_line.ParseForMain(argc, argv)) return *exit;
  const double seconds = absl::GetFlag(FLAGS_seconds), cycle_ms = absl::GetFlag(FLAGS_cycle_ms);
  std::string mode = absl::GetFlag(FLAGS_mode);
  const std::int64_t rt_priority = absl::GetFlag(FLAGS_rt_priority);
  if (rt_priority < 0 || rt_priority > 99) {
    std::fprintf(stderr, "ecat_cycle_bench: --rt-priority %lld is not 0..99 (see --help)\n",
                 static_cast<long long>(rt_priority));
    return 2;
  }
  if (mode == "auto") mode = geteuid() == 0 ? "veth" : "in-memory";
  if (mode != "veth" && mode != "in-memory") {
    std::fprintf(stderr, "ecat_cycle_bench: --mode %s is not auto, veth or in-memory\n",
                 mode.c_str());
    return 2;
  }
  if (!(seconds > 0 && seconds <= 3600) || !(cycle_ms >= 0.1 && cycle_ms <= 100)) {
    std::fprintf(stderr, "ecat_cycle_bench: --seconds in (0, 3600], --cycle-ms in [0.1, 100]\n");
    return 2;
  }
  const inkcell::motion::Cell cell = inkcell::motion::DefaultCell();
  ec::ExecutorOptions opt;
  opt.cycle_s = cycle_ms / 1000;
  opt.rt_priority = static_cast<int>(rt_priority);
  opt.wkc_error_tolerance = 100;
  opt.overrun_stop_cycles = 1000;
  // A slow sinusoid on every axis (0.2 rad, 4 s period) from 0, the valve on every other second.
  inkcell::motion::Trajectory traj;
  traj.cycle_s = opt.cycle_s;
  const auto n = static_cast<std::size_t>(std::llround(seconds / opt.cycle_s)) + 1;
  traj.samples.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    auto& s = traj.samples[k];
    s.t = k * opt.cycle_s;
    for (int j = 0; j < 7; ++j) s.q[j] = 0.1 * (1 - std::cos(2 * std::numbers::pi * s.t / 4.0));
    s.valve = static_cast<long>(s.t) % 2 == 1;
  }

  std::unique_ptr<VethSim> veth;
  std::unique_ptr<ec::FrameTransport> transport;
  std::unique_ptr<inkcell::ecat_sim::SlaveChain> chain;
  std::unique_ptr<ec::FrameTransport> sim_end;
  std::atomic<bool> stop{false};
  std::thread sim_thread;
  absl::Status served;
  if (mode == "veth") {
    veth = std::make_unique<VethSim>();
    if (!veth->Start(static_cast<int>(rt_priority > 0 ? rt_priority - 5 : 0))) {
      std::fprintf(stderr, "ecat_cycle_bench: could not set up the veth pair / simulator\n");
      return 1;
    }
    absl::StatusOr<std::unique_ptr<ec::FrameTransport>> t = ec::OpenRawSocket(veth->master_if());
    if (!t.ok()) {
      std::fprintf(stderr, "ecat_cycle_bench: %s\n", std::string(t.status().message()).c_str());
      return 1;
    }
    transport = std::move(*t);
  } else {
    absl::StatusOr<std::unique_ptr<inkcell::ecat_sim::SlaveChain>> c =
        inkcell::ecat_sim::SlaveChain::Create(inkcell::ecat_sim::SimOptions{});
    if (!c.ok()) return 1;
    chain = std::move(*c);
    auto [a, b] = ec::CreateInMemoryLink();
    transport = std::move(a);
    sim_end = std::move(b);
    sim_thread = std::thread([&] { served = chain->Serve(*sim_end, stop); });
  }
  std::printf("ecat_cycle_bench: %.0f s at %.3f ms over %s (%s), SCHED_FIFO %lld\n", seconds,
              cycle_ms, mode.c_str(), transport->Name().c_str(),
              static_cast<long long>(rt_priority));
  std::fflush(stdout);
  ec::Master master(*transport);
  absl::StatusOr<ec::ExecutionResult> r = ec::Execute(master, traj, cell, opt);
  if (sim_thread.joinable()) {
    stop = true;
    sim_thread.join();
  }
  if (!r.ok()) {
    std::fprintf(stderr, "ecat_cycle_bench: %s\n", std::string(r.status().message()).c_str());
    return 1;
  }
  const ec::CycleTiming t =
      ec::ComputeCycleTiming(r->wake_ns, static_cast<std::int64_t>(opt.cycle_s * 1e9));
  std::printf("result: %s%s%s\n", r->completed ? "completed" : "stopped", r->completed ? "" : ": ",
              r->reason_text.c_str());
  std::printf("cycles %lld, periods %lld\n", static_cast<long long>(r->cycles),
              static_cast<long long>(t.periods));
  std::printf("cycle-period jitter |period - cycle|: p50 %.1f us, p99 %.1f us, max %.1f us\n",
              t.p50_us, t.p99_us, t.max_us);
  std::printf("late cycles (woke > 0.5 cycle after the slot): %lld (max lateness %.1f us)\n",
              static_cast<long long>(r->late_cycles), r->max_lateness_us);
  std::printf("missed replies: %lld, WKC errors: %lld\n", static_cast<long long>(r->lost_frames),
              static_cast<long long>(r->wkc_errors));
  if (!r->cleanup_error.empty()) std::printf("note: %s\n", r->cleanup_error.c_str());
  std::printf(
      "{\"seconds\":%.1f,\"cycle_ms\":%.3f,\"mode\":\"%s\",\"cycles\":%lld,\"p50_us\":%.2f,"
      "\"p99_us\":%.2f,\"max_us\":%.2f,\"late_cycles\":%lld,\"missed_replies\":%lld,"
      "\"wkc_errors\":%lld}\n",
      seconds, cycle_ms, mode.c_str(), static_cast<long long>(r->cycles), t.p50_us, t.p99_us,
      t.max_us, static_cast<long long>(r->late_cycles), static_cast<long long>(r->lost_frames),
      static_cast<long long>(r->wkc_errors));
  return r->completed ? 0 : 1;
}
