// inkcell-ecat-sim: answers EtherCAT frames on a network interface as a chain of simulated
// slaves (CiA 402 drives in CSP, then ink-valve I/O slaves). See --help.
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "services/motion/ethercat/transport.h"
#include "sim/ecat/slave_chain.h"

namespace {

std::atomic<bool> g_stop{false};

void OnSignal(int) { g_stop.store(true); }

constexpr char kHelp[] = R"(usage: inkcell-ecat-sim --interface IF [options]

Answers EtherCAT frames (EtherType 0x88A4) on network interface IF as a chain of simulated
slaves: D CiA 402 drives (cyclic synchronous position, CoE mailbox, DC SYNC0) at positions
0..D-1, then the I/O slave(s) carrying the ink valve (output bit 0) and the e-stop (input
bit 0). Prints "inkcell-ecat-sim: D drives + N I/O on IF" when ready; SIGTERM/SIGINT stop it
(stats are written, exit 0).

options:
  --interface IF          network interface to answer on (required; needs root/CAP_NET_RAW)
  --drives D              number of CiA 402 drives (default 7: q1..q6 + turntable q7)
  --io N                  number of I/O slaves after the drives (default 1)
  --drop-rate P           each received frame is lost with probability P in [0,1) (default 0)
  --seed S                seed of the frame drops and the position noise (default 1)
  --fault SPEC            inject a fault; repeatable. N counts LRW frames from the first LRW
                          at which every drive is in "Operation enabled" (that LRW is 0):
                            drive-fault:AXIS@N  drive AXIS (1-based) faults (0x603F = 0x5530)
                            stall:AXIS@N        axis AXIS stops moving (following error trips)
                            safeop:SLAVE@N      slave at 1-based chain position falls back to
                                                SAFE-OP with the error flag, AL code 0x001B
                            estop@N             e-stop input pressed on the I/O slave(s)
                            delay:MS@N          every reply from then on is delayed by MS ms
  --counts-per-rev C      encoder counts per revolution on every axis (default 1048576)
  --initial-position Q    comma-separated start positions, rad, one per drive (default all 0)
  --velocity-limit V      drive velocity limit, rad/s (default 12.56)
  --time-constant T       drive lag time constant, s (default 0.002)
  --noise N               position noise sigma, counts (default 1)
  --quick-stop-decel A    quick stop / fault reaction deceleration, rad/s^2 (default 500)
  --stats FILE            write JSON stats on exit (frames, LRWs, per-drive final position,
                          max following error, valve transitions/cycles, faults, AL states)
  --help                  this text
exit status: 0 after a signal, 1 on a bus/link error, 2 on a usage error.
)";

int Usage(const std::string& why) {
  std::cerr << "inkcell-ecat-sim: " << why << "\n(see inkcell-ecat-sim --help)\n";
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  using inkcell::ecat_sim::SimOptions;
  SimOptions o;
  std::string interface;
  std::string stats_path;
  std::vector<std::string> args(argv + 1, argv + argc);
  for (std::size_t i = 0; i < args.size(); ++i) {
    std::string name = args[i];
    std::string value;
    bool has_value = false;
    if (const auto eq = name.find('='); name.rfind("--", 0) == 0 && eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
      has_value = true;
    }
    if (name == "--help" || name == "-h") {
      std::cout << kHelp;
      return 0;
    }
    auto next = [&]() -> bool {
      if (has_value) return true;
      if (i + 1 >= args.size()) return false;
      value = args[++i];
      return true;
    };
    if (!next()) return Usage(absl::StrCat(name, ": missing value or unknown option"));
    bool ok = true;
    std::int64_t n = 0;
    if (name == "--interface") {
      interface = value;
    } else if (name == "--drives") {
      ok = absl::SimpleAtoi(value, &n);
      o.drives = static_cast<int>(n);
    } else if (name == "--io") {
      ok = absl::SimpleAtoi(value, &n);
      o.io = static_cast<int>(n);
    } else if (name == "--drop-rate") {
      ok = absl::SimpleAtod(value, &o.drop_rate);
    } else if (name == "--seed") {
      ok = absl::SimpleAtoi(value, &o.seed);
    } else if (name == "--fault") {
      absl::StatusOr<inkcell::ecat_sim::FaultSpec> f = inkcell::ecat_sim::ParseFaultSpec(value);
      if (!f.ok()) return Usage(std::string(f.status().message()));
      o.faults.push_back(*f);
    } else if (name == "--counts-per-rev") {
      ok = absl::SimpleAtoi(value, &o.counts_per_rev);
    } else if (name == "--initial-position") {
      absl::StatusOr<std::vector<double>> q = inkcell::ecat_sim::ParsePositionList(value);
      if (!q.ok()) return Usage(std::string(q.status().message()));
      o.initial_position_rad = *q;
    } else if (name == "--velocity-limit") {
      ok = absl::SimpleAtod(value, &o.velocity_limit_rad_s);
    } else if (name == "--time-constant") {
      ok = absl::SimpleAtod(value, &o.time_constant_s);
    } else if (name == "--noise") {
      ok = absl::SimpleAtod(value, &o.noise_counts);
    } else if (name == "--quick-stop-decel") {
      ok = absl::SimpleAtod(value, &o.quick_stop_decel_rad_s2);
    } else if (name == "--stats") {
      stats_path = value;
    } else {
      return Usage(absl::StrCat("unknown option '", name, "'"));
    }
    if (!ok) return Usage(absl::StrCat(name, ": '", value, "' is not a valid number"));
  }
  if (interface.empty()) return Usage("--interface IF is required");
  absl::StatusOr<std::unique_ptr<inkcell::ecat_sim::SlaveChain>> chain =
      inkcell::ecat_sim::SlaveChain::Create(o);
  if (!chain.ok()) return Usage(std::string(chain.status().message()));
  absl::StatusOr<std::unique_ptr<inkcell::ethercat::FrameTransport>> transport =
      inkcell::ethercat::OpenRawSocket(interface);
  if (!transport.ok()) {
    std::cerr << "inkcell-ecat-sim: " << transport.status().message() << "\n";
    return 2;
  }
  struct sigaction sa {};
  sa.sa_handler = OnSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  std::cout << "inkcell-ecat-sim: " << o.drives << " drives + " << o.io << " I/O on "
            << interface << std::endl;
  const absl::Status served = (*chain)->Serve(**transport, g_stop);
  int rc = 0;
  if (!served.ok()) {
    std::cerr << "inkcell-ecat-sim: " << served.message() << "\n";
    rc = 1;
  }
  if (!stats_path.empty()) {
    const std::string json = inkcell::ecat_sim::StatsToJson((*chain)->Stats(), o.counts_per_rev);
    if (absl::Status s = inkcell::WriteFileAtomic(stats_path, json); !s.ok()) {
      std::cerr << "inkcell-ecat-sim: --stats " << stats_path << ": " << s.message() << "\n";
      rc = 1;
    }
  }
  return rc;
}
