// inkcell-ecat-sim: answers EtherCAT frames on a network interface as a chain of simulated
// slaves (CiA 402 drives in CSP, then ink-valve I/O slaves). See --help.
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "common/command_line.h"
#include "common/file_util.h"
#include "services/motion/ethercat/transport.h"
#include "sim/ecat/slave_chain.h"

namespace {
using Defaults = inkcell::ecat_sim::SimOptions;
}  // namespace

ABSL_FLAG(std::string, interface, "", "network interface to answer on (needs root/CAP_NET_RAW)");
ABSL_FLAG(int, drives, Defaults{}.drives, "number of CiA 402 drives (7: q1..q6 + turntable q7)");
ABSL_FLAG(int, io, Defaults{}.io, "number of I/O slaves after the drives");
ABSL_FLAG(double, drop_rate, Defaults{}.drop_rate,
          "each received frame is lost with probability P in [0,1)");
ABSL_FLAG(std::uint64_t, seed, Defaults{}.seed, "seed of the frame drops and the position noise");
ABSL_FLAG(std::vector<std::string>, fault, {},
          "inject faults. N counts LRW frames from the first LRW at which every drive is in "
          "\"Operation enabled\" (that LRW is 0): drive-fault:AXIS@N, drive AXIS (1-based) faults "
          "(0x603F = 0x5530); stall:AXIS@N, axis AXIS stops moving (following error trips); "
          "safeop:SLAVE@N, the slave at 1-based chain position falls back to SAFE-OP with the "
          "error flag, AL code 0x001B; estop@N, e-stop input pressed on the I/O slave(s); "
          "delay:MS@N, every reply from then on is delayed by MS ms");
ABSL_FLAG(std::int64_t, counts_per_rev, Defaults{}.counts_per_rev,
          "encoder counts per revolution on every axis");
ABSL_FLAG(std::string, initial_position, "",
          "comma-separated start positions, rad, one per drive (default all 0)");
ABSL_FLAG(double, velocity_limit, Defaults{}.velocity_limit_rad_s, "drive velocity limit, rad/s");
ABSL_FLAG(double, time_constant, Defaults{}.time_constant_s, "drive lag time constant, s");
ABSL_FLAG(double, noise, Defaults{}.noise_counts, "position noise sigma, counts");
ABSL_FLAG(double, quick_stop_decel, Defaults{}.quick_stop_decel_rad_s2,
          "quick stop / fault reaction deceleration, rad/s^2");
ABSL_FLAG(std::int64_t, dc_hop_delay, Defaults{}.dc_hop_delay_ns,
          "propagation delay per hop between neighbouring slaves, ns (0..100000): what a master "
          "measures from the DC receive times 0x0900/0x0904");
ABSL_FLAG(std::vector<std::string>, profile, {},
          "device profile of the slave at a 1-based chain position, POSITION=PROFILE, repeatable "
          "(or A,B): csp-drive (default drive), compact-drive (mailbox 0x1800/0x1840 x 64, SM2 "
          "0x1000, SM3 0x1200, fixed PDOs without 0x60F4), valve-io (default I/O), terminal-io "
          "(no mailbox, process data on SM0 0x0F00 / SM1 0x1000), or esi:FILE[#PRODUCT/REVISION] "
          "for a device from an ESI (ETG.2000 XML) file");
ABSL_FLAG(std::vector<std::string>, dc_drift_ppm, {},
          "frequency error of each slave's DC clock, ppm, one per slave (e.g. 0,40,-25,...): the "
          "slaves' time control loops must follow the reference clock");
ABSL_FLAG(std::string, stats, "",
          "write JSON stats on exit (frames, LRWs, per-drive final position, max following "
          "error, valve transitions/cycles, faults, AL states)");

namespace {

std::atomic<bool> g_stop{false};

void OnSignal(int) { g_stop.store(true); }

constexpr char kUsage[] = R"(usage: inkcell-ecat-sim --interface IF [flags]

Answers EtherCAT frames (EtherType 0x88A4) on network interface IF as a chain of simulated
slaves: D CiA 402 drives (cyclic synchronous position, CoE mailbox, DC SYNC0) at positions
0..D-1, then the I/O slave(s) carrying the ink valve (output bit 0) and the e-stop (input
bit 0). Prints "inkcell-ecat-sim: D drives + N I/O on IF" when ready; SIGTERM/SIGINT stop it
(stats are written, exit 0).

exit status: 0 after a signal, 1 on a bus/link error, 2 on a usage error.

example:
  inkcell-ecat-sim --interface veth-sim --fault estop@500 --stats stats.json
  inkcell-ecat-sim --interface veth-sim --dc-hop-delay 400 --profile 2=compact-drive
)";

int Usage(const std::string& why) {
  std::cerr << "inkcell-ecat-sim: " << why << "\n(see inkcell-ecat-sim --help)\n";
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  inkcell::CommandLine command_line("inkcell-ecat-sim", kUsage);
  command_line.TakeFlagsDefinedIn(__FILE__).Require(FLAGS_interface);
  if (absl::Status s = command_line.Parse(argc, argv); !s.ok()) {
    return Usage(std::string(s.message()));
  }
  if (command_line.help()) {
    std::cout << command_line.Help();
    return 0;
  }
  using inkcell::ecat_sim::SimOptions;
  SimOptions o;
  const std::string interface = absl::GetFlag(FLAGS_interface);
  const std::string stats_path = absl::GetFlag(FLAGS_stats);
  o.drives = absl::GetFlag(FLAGS_drives);
  o.io = absl::GetFlag(FLAGS_io);
  o.drop_rate = absl::GetFlag(FLAGS_drop_rate);
  o.seed = absl::GetFlag(FLAGS_seed);
  for (const std::string& spec : absl::GetFlag(FLAGS_fault)) {
    absl::StatusOr<inkcell::ecat_sim::FaultSpec> f = inkcell::ecat_sim::ParseFaultSpec(spec);
    if (!f.ok()) return Usage(std::string(f.status().message()));
    o.faults.push_back(*f);
  }
  o.counts_per_rev = absl::GetFlag(FLAGS_counts_per_rev);
  if (const std::string q = absl::GetFlag(FLAGS_initial_position); !q.empty()) {
    absl::StatusOr<std::vector<double>> list = inkcell::ecat_sim::ParsePositionList(q);
    if (!list.ok()) return Usage(std::string(list.status().message()));
    o.initial_position_rad = *list;
  }
  o.velocity_limit_rad_s = absl::GetFlag(FLAGS_velocity_limit);
  o.time_constant_s = absl::GetFlag(FLAGS_time_constant);
  o.noise_counts = absl::GetFlag(FLAGS_noise);
  o.quick_stop_decel_rad_s2 = absl::GetFlag(FLAGS_quick_stop_decel);
  o.dc_hop_delay_ns = absl::GetFlag(FLAGS_dc_hop_delay);
  for (const std::string& spec : absl::GetFlag(FLAGS_profile)) {
    if (absl::Status s = inkcell::ecat_sim::ParseProfileSpec(spec, o); !s.ok()) {
      return Usage(std::string(s.message()));
    }
  }
  for (const std::string& ppm : absl::GetFlag(FLAGS_dc_drift_ppm)) {
    double v = 0;
    if (!absl::SimpleAtod(ppm, &v)) return Usage(absl::StrCat("--dc_drift_ppm: '", ppm, "'"));
    o.dc_drift_ppm.push_back(v);
  }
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
