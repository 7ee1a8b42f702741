// The master against chains of different device profiles (sim/ecat/device_profiles.h) on the
// in-process simulator, configured only from the cell file's bus section and what each device
// says about itself: compact drives (other SM and mailbox addresses, fixed PDOs without 0x60F4,
// outputs counted in SAFE-OP), a terminal with process data on SM0/SM1 and no mailbox, and a
// mixed chain with the axes in reverse order. Each runs a trajectory to the end on every axis,
// faults stop it safely, and a cell file naming the wrong device is refused before PRE-OP.
#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>
#include <ostream>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "services/motion/core/cell.h"
#include "services/motion/ethercat/cell_bus.h"
#include "services/motion/ethercat/dc.h"
#include "services/motion/ethercat/executor.h"
#include "services/motion/ethercat/executor_bus_config.h"
#include "services/motion/ethercat/master.h"
#include "services/motion/ethercat/test_trajectory.h"
#include "sim/ecat/device_profiles.h"
#include "sim/ecat/in_process_bus.h"
#include "sim/ecat/master_on_sim.h"

namespace inkcell::ethercat {
namespace {

using ecat_sim::DeviceProfile;
using ecat_sim::SimOptions;

constexpr DeviceProfile kCsp = DeviceProfile::kCspDrive;
constexpr DeviceProfile kCompact = DeviceProfile::kCompactDrive;
constexpr DeviceProfile kValve = DeviceProfile::kValveIo;
constexpr DeviceProfile kTerminal = DeviceProfile::kTerminalIo;

// A chain: 7 drive profiles then the I/O profiles; the I/O at `valve` drives the valve, the
// others are e-stop inputs; axes in chain order, or reversed (chain position 0 = q7).
struct Chain {
  const char* name;
  std::vector<DeviceProfile> profiles;
  int valve = 0;
  bool reversed_axes = false;
  int io() const { return static_cast<int>(profiles.size()) - 7; }
  int SlaveOfAxis(int j) const { return reversed_axes ? 6 - j : j; }
};

void PrintTo(const Chain& c, std::ostream* os) { *os << c.name; }

SimOptions Options(const Chain& c) {
  SimOptions o;
  o.drives = 7;
  o.io = c.io();
  o.profiles = c.profiles;
  o.seed = 11;
  return o;
}

// The cell file's bus section for the chain, identities as each device's ESI would give them.
motion::Cell CellFor(const Chain& c) {
  motion::Cell cell = motion::DefaultCell();
  for (int p = 0; p < static_cast<int>(c.profiles.size()); ++p) {
    const ecat_sim::DeviceDescription d = ecat_sim::ProfileDescription(c.profiles[p], p);
    motion::BusSlave b;
    if (p < 7) {
      b.role = motion::BusSlave::Role::kAxis;
      b.axis = c.reversed_axes ? 7 - p : p + 1;
      // Wanted where configurable; the compact drive's fixed mapping is used as it is.
      b.rx_pdo = {0x60400010, 0x607A0020};
      b.tx_pdo = {0x60410010, 0x60640020, 0x60F40020};
    } else {
      b.role =
          p - 7 == c.valve ? motion::BusSlave::Role::kValveIo : motion::BusSlave::Role::kEstopInput;
    }
    b.vendor = d.esc.vendor;
    b.product = d.esc.product;
    b.revision = d.esc.revision;
    cell.bus.push_back(b);
  }
  return cell;
}

// Every axis moves by its own amplitude and back over `seconds` (a mix-up of two axes' offsets
// shows).
motion::Trajectory AllAxes(double seconds) {
  return OutAndBack(seconds, {0.05, -0.08, 0.11, -0.14, 0.17, -0.20, 0.23});
}

const Chain kChains[] = {
    {"compact_drives",
     {kCompact, kCompact, kCompact, kCompact, kCompact, kCompact, kCompact, kValve}},
    {"csp_drives_terminal", {kCsp, kCsp, kCsp, kCsp, kCsp, kCsp, kCsp, kTerminal}},
    {"mixed_reversed",
     {kCsp, kCompact, kCsp, kCompact, kCsp, kCompact, kCsp, kTerminal, kValve},
     /*valve=*/1,
     /*reversed_axes=*/true},
};

class ProfileChainTest : public ::testing::TestWithParam<Chain> {};

TEST_P(ProfileChainTest, RunsATrajectoryOnEveryAxisFromTheDevicesOwnDescription) {
  const Chain& c = GetParam();
  SimBusRun run = StartSimBus(Options(c));
  const motion::Trajectory traj = AllAxes(0.6);
  absl::StatusOr<ExecutionResult> r = Execute(*run.master, traj, CellFor(c), run.options, nullptr);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->completed) << r->reason_text;
  EXPECT_EQ(r->wkc_errors, 0);
  EXPECT_EQ(r->expected_wkc, 3 * c.profiles.size()) << "every slave reads and writes in OP";
  EXPECT_EQ(r->samples_sent, static_cast<std::int64_t>(traj.samples.size()));
  std::size_t rows = 0;
  for (const FeedbackRow& row : r->feedback) {
    if (row.phase != RowPhase::kRun) continue;
    const motion::TrajectorySample& s = traj.samples[row.sample];
    for (int j = 0; j < 7; ++j) {
      ASSERT_NEAR(row.q[j], s.q[j], 0.012) << "q" << j + 1 << " sample " << row.sample;
    }
    EXPECT_EQ(row.valve, s.valve);
    ++rows;
  }
  EXPECT_EQ(rows, traj.samples.size());
  const ecat_sim::SimStats st = run.sim->Stats();
  ASSERT_EQ(st.drives.size(), 7u);
  for (int j = 0; j < 7; ++j) {
    EXPECT_NEAR(st.drives[c.SlaveOfAxis(j)].position_rad, traj.samples.back().q[j], 6e-4)
        << "q" << j + 1;
    EXPECT_GT(r->max_following_error_counts[j], 0) << "q" << j + 1 << " lags its setpoint";
    EXPECT_LT(r->max_following_error_counts[j], 5000) << "q" << j + 1;
  }
  ASSERT_EQ(st.io.size(), static_cast<std::size_t>(c.io()));
  for (int k = 0; k < c.io(); ++k) {
    EXPECT_EQ(st.io[k].valve_on_transitions, k == c.valve ? 1 : 0) << "I/O " << k;
    EXPECT_FALSE(st.io[k].valve_on);
  }
  // 0x1008 where the drive has it (every profile here), the SII name otherwise.
  EXPECT_EQ(r->device_names[c.SlaveOfAxis(1)],
            ecat_sim::ProfileDescription(c.profiles[1], 1).esc.name);
}

INSTANTIATE_TEST_SUITE_P(Chains, ProfileChainTest, ::testing::ValuesIn(kChains),
                         [](const ::testing::TestParamInfo<Chain>& i) {
                           return std::string(i.param.name);
                         });

TEST(ProfileBringUpTest, WindowsOffsetsAndSyncComeFromTheDevice) {
  const Chain& c = kChains[2];
  SimBusRun run = StartSimBus(Options(c));
  const BusConfig cfg = MakeBusConfig(CellFor(c), run.options);
  ASSERT_EQ(cfg.slaves.size(), 9u);
  EXPECT_EQ(cfg.io_slaves, 2);
  absl::StatusOr<BringUpResult> up = BringUpToSafeOp(*run.master, cfg);
  ASSERT_TRUE(up.ok()) << up.status();
  ASSERT_EQ(up->configured.size(), 9u);
  // Slave 1: csp-drive, the wanted mapping written, 0x60F4 at input byte 6.
  const ConfiguredSlave& csp = up->configured[0];
  EXPECT_EQ(csp.pd.output_start, 0x1100);
  EXPECT_EQ(csp.pd.output_bytes, 6);
  EXPECT_EQ(csp.pd.input_start, 0x1180);
  EXPECT_EQ(csp.pd.input_bytes, 10);
  EXPECT_EQ(csp.following_error, 6);
  EXPECT_EQ(csp.sync_type, 2);
  EXPECT_EQ(csp.sync_types_supported, 0x0007);
  // Slave 2: compact-drive, fixed mapping kept: 6 bytes in, no 0x60F4; its own SM addresses.
  const ConfiguredSlave& compact = up->configured[1];
  EXPECT_EQ(compact.pd.output_start, 0x1000);
  EXPECT_EQ(compact.pd.input_start, 0x1200);
  EXPECT_EQ(compact.pd.input_bytes, 6);
  EXPECT_EQ(compact.following_error, -1);
  EXPECT_EQ(compact.tx_entries, (std::vector<std::uint32_t>{0x60410010, 0x60640020}));
  EXPECT_EQ(up->slaves[1].mailbox_out_start, 0x1800);
  EXPECT_EQ(up->slaves[1].mailbox_in_start, 0x1840);
  EXPECT_EQ(up->slaves[1].mailbox_out_bytes, 64);
  // Slave 8: the terminal, process data on SM0 (outputs at 0x0F00) and SM1 (inputs at 0x1000).
  const ConfiguredSlave& term = up->configured[7];
  EXPECT_EQ(term.pd.output_sm, 0);
  EXPECT_EQ(term.pd.output_start, 0x0F00);
  EXPECT_EQ(term.pd.input_sm, 1);
  EXPECT_EQ(term.pd.input_start, 0x1000);
  EXPECT_EQ(term.pd.output_bytes, 1);
  EXPECT_EQ(term.pd.input_bytes, 1);
  EXPECT_EQ(term.sync_type, -1);
  EXPECT_EQ(up->layout.output_bytes, 4u * 6 + 3u * 6 + 2);
  EXPECT_EQ(up->layout.input_bytes, 4u * 10 + 3u * 6 + 2);
}

TEST(ProfileBringUpTest, AWrongDeviceInTheCellFileIsRefusedBeforePreOp) {
  Chain c = kChains[2];
  SimBusRun run = StartSimBus(Options(c));
  motion::Cell cell = CellFor(c);
  cell.bus[2].product = 0x00402002;  // the cell file says compact drive; a csp drive is there
  cell.bus[2].revision = 0x00000003;
  cell.bus[2].revision_mask = 0x0000FFFF;
  absl::StatusOr<ExecutionResult> r = Execute(*run.master, AllAxes(0.6), cell, run.options);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(r.status().message(),
            "slave 3 (0x1003): found vendor 0x00000ace product 0x00402001 revision 0x00000001, "
            "expected axis q5: vendor 0x00000ace product 0x00402002 revision 0x00000003 (mask "
            "0x0000ffff)");
  for (const ecat_sim::SlaveAlStats& s : run.sim->Stats().slaves) {
    EXPECT_EQ(s.state, AlState::kInit) << "slave " << s.position + 1;
  }
  // The revision mask: the same product with revision 1 under mask 0xFFFF0000 is accepted.
  cell.bus[2].product = 0x00402001;
  cell.bus[2].revision_mask = 0xFFFF0000;
  r = Execute(*run.master, AllAxes(0.6), cell, run.options);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->completed) << r->reason_text;
}

struct ChainFault {
  const char* name;
  const char* fault;
  StopReason reason;
  const char* text;
};

void PrintTo(const ChainFault& f, std::ostream* os) { *os << f.name; }

class MixedChainFaultTest : public ::testing::TestWithParam<ChainFault> {};

// The mixed chain (axes reversed): q2 is on a compact drive at chain position 6.
TEST_P(MixedChainFaultTest, StopsAllAxesValveOff) {
  const ChainFault& f = GetParam();
  const Chain& c = kChains[2];
  SimOptions o = Options(c);
  absl::StatusOr<ecat_sim::FaultSpec> spec = ecat_sim::ParseFaultSpec(f.fault);
  ASSERT_TRUE(spec.ok()) << spec.status();
  o.faults.push_back(*spec);
  SimBusRun run = StartSimBus(o);
  absl::StatusOr<ExecutionResult> r =
      Execute(*run.master, AllAxes(1.0), CellFor(c), run.options, nullptr);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_FALSE(r->completed);
  EXPECT_EQ(r->reason, f.reason) << r->reason_text;
  EXPECT_NE(r->reason_text.find(f.text), std::string::npos) << r->reason_text;
  EXPECT_TRUE(r->stop_confirmed) << r->reason_text;
  EXPECT_LE(r->stopped_row - r->stop_row, 10);
  EXPECT_GT(r->stop_row, 50);
  const ecat_sim::SimStats st = run.sim->Stats();
  for (const auto& d : st.drives) EXPECT_NE(std::string(d.state), "Operation enabled") << d.axis;
  for (const auto& io : st.io) EXPECT_FALSE(io.valve_on);
  EXPECT_LE(st.valve_on_transitions, 1);
  // No new setpoint after the stop.
  const FeedbackRow& first_after = r->feedback[r->stop_row + 1];
  for (std::size_t i = r->stop_row + 1; i < r->feedback.size(); ++i) {
    EXPECT_FALSE(r->feedback[i].valve) << i;
    for (int j = 0; j < 7; ++j) ASSERT_EQ(r->feedback[i].target[j], first_after.target[j]) << i;
  }
}

INSTANTIATE_TEST_SUITE_P(
    Faults, MixedChainFaultTest,
    ::testing::Values(
        // Drive faults are injected by axis number = chain position + 1 in the simulator.
        ChainFault{"drive_fault_compact", "drive-fault:6@200", StopReason::kDriveFault,
                   "drive q2 (slave 6 (0x1006))"},
        ChainFault{"stall_compact", "stall:6@300", StopReason::kFollowingError,
                   "following error on q2 (slave 6 (0x1006))"},
        ChainFault{"safeop_terminal", "safeop:8@200", StopReason::kSlaveLeftOp,
                   "slave 8 (0x1008) left OP"},
        ChainFault{"estop", "estop@200", StopReason::kEstop, "e-stop"}),
    [](const ::testing::TestParamInfo<ChainFault>& i) { return std::string(i.param.name); });

// The propagation delays the master measures from the receive-time latches against the
// simulator's configured delay per hop: drive i is i hops behind the reference (drive 0);
// the DC-less I/O slaves at the end are forwarded through but have no clock.
class DcDelayTest : public ::testing::TestWithParam<std::int64_t> {};

TEST_P(DcDelayTest, MeasuredDelaysMatchTheConfiguredHopsWithin20Ns) {
  const Chain& c = kChains[2];
  SimOptions o = Options(c);
  o.dc_hop_delay_ns = GetParam();
  SimBusRun run = StartSimBus(o);
  const std::int64_t frames_before = run.sim->frames_sent();
  absl::StatusOr<std::vector<SlaveInfo>> slaves = run.master->Scan();
  const std::int64_t scan_frames = run.sim->frames_sent() - frames_before;
  ASSERT_TRUE(slaves.ok()) << slaves.status();
  ASSERT_EQ(slaves->size(), 9u);
  std::string log;
  for (const SlaveInfo& s : *slaves) {
    const bool drive = s.position < 7;
    EXPECT_EQ(s.dc_supported, drive) << s.position;
    if (!drive) continue;
    const std::int64_t truth = s.position * GetParam();
    EXPECT_EQ(s.dc_reference, s.position == 0);
    EXPECT_NEAR(static_cast<double>(s.dc_delay_ns), static_cast<double>(truth), 20.0)
        << "slave " << s.position + 1;
    // Offsets: each simulated drive's clock runs dc_port_delay_ns ahead of the chain's time.
    const std::int64_t clock_ahead =
        ecat_sim::ProfileDescription(c.profiles[s.position], s.position).esc.dc_port_delay_ns;
    EXPECT_NEAR(static_cast<double>(s.dc_offset_ns), static_cast<double>(-clock_ahead), 20.0)
        << "slave " << s.position + 1;
    absl::StrAppend(&log, " ", s.dc_delay_ns, "/", truth);
  }
  std::printf(
      "DC delays at %lld ns per hop, measured/configured ns:%s (Scan of 9 slaves: %lld "
      "frames)\n",
      static_cast<long long>(GetParam()), log.c_str(), static_cast<long long>(scan_frames));
  // And the chain still runs with those clocks.
  absl::StatusOr<ExecutionResult> r = Execute(*run.master, AllAxes(0.6), CellFor(c), run.options);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->completed) << r->reason_text;
}

INSTANTIATE_TEST_SUITE_P(HopDelays, DcDelayTest, ::testing::Values(100, 237, 800));

TEST(DcTimingTest, DelaysFromTheLoopTimesAndOffsetsToTheReference) {
  // Three DC slaves 300 ns apart with a DC-less slave between the 2nd and the 3rd (600 ns):
  // loops 2 × (900, 600, 0); local clocks far apart; port 1 closed at the end.
  std::vector<DcLatch> l(4);
  l[0] = {true, {1000, 1000 + 1800, 0, 0}, 5'000'000'000, 0x0800};
  l[1] = {true, {0xFFFFFF00u, 0xFFFFFF00u + 1200, 0, 0}, 7'000'000'300, 0x0800};
  l[2] = {false, {}, 0, 0x0800};
  l[3] = {true, {42, 42, 0, 0}, 1'000, 0x0400};
  const std::vector<DcTiming> t = ComputeDcTimings(l);
  EXPECT_TRUE(t[0].reference);
  EXPECT_EQ(t[0].loop_ns, 1800);
  EXPECT_EQ(t[1].loop_ns, 1200) << "across the 32-bit wrap";
  EXPECT_EQ(t[3].loop_ns, 0);
  EXPECT_EQ(t[0].delay_ns, 0);
  EXPECT_EQ(t[1].delay_ns, 300);
  EXPECT_FALSE(t[2].dc);
  EXPECT_EQ(t[3].delay_ns, 900);
  EXPECT_EQ(t[0].offset_ns, 0u);
  EXPECT_EQ(static_cast<std::int64_t>(t[1].offset_ns), -2'000'000'000);
  EXPECT_EQ(t[3].offset_ns, 5'000'000'000u + 900 - 1'000);
}

TEST(SyncTypeTest, Sync0WhereSupportedElseFreeRunElseSmSynchronous) {
  EXPECT_EQ(ChooseSyncType(true, 0x0007), 2);
  EXPECT_EQ(ChooseSyncType(false, 0x0007), 0) << "no DC: free run";
  EXPECT_EQ(ChooseSyncType(true, 0x0003), 0) << "no SYNC0 offered: free run";
  EXPECT_EQ(ChooseSyncType(true, 0x0002), 1);
  EXPECT_EQ(ChooseSyncType(false, 0x0004), -1);
  EXPECT_EQ(ChooseSyncType(true, -1), 2) << "0x1C32:04 unreadable, DC: SYNC0";
  EXPECT_EQ(ChooseSyncType(false, -1), 0);
}

TEST(CellImageTest, ValveAndEstopBitsAreWhereTheBusSectionSays) {
  BusConfig cfg;
  cfg.drives = 7;
  BringUpResult up;
  up.layout.output_bytes = 7 * 6 + 2;
  up.layout.input_bytes = 7 * 6 + 2;
  up.configured.resize(8);
  for (int i = 0; i < 8; ++i) {
    ProcessImageLayout::Slave s{i, 6u * i, i < 7 ? 6u : 2u, 6u * i, i < 7 ? 6u : 2u};
    up.layout.slaves.push_back(s);
    ConfiguredSlave& c = up.configured[i];
    if (i < 7) {
      c.spec.axis = i;
      c.controlword = 0;
      c.target_position = 2;
      c.statusword = 0;
      c.position_actual = 2;
    } else {
      c.spec.role = SlaveRole::kValveIo;
      c.spec.valve_bit = 11;
      c.spec.estop_bit = 14;
    }
  }
  CellImage image(cfg, up);
  image.SetValve(true);
  EXPECT_EQ(image.outputs()[42], 0x00);
  EXPECT_EQ(image.outputs()[43], 0x08);
  EXPECT_TRUE(image.valve());
  image.inputs()[43] = 0x01;  // bit 8: not the e-stop
  EXPECT_FALSE(image.Estop());
  image.inputs()[43] = 0x40;
  EXPECT_TRUE(image.Estop());
  // Without 0x60F4 the following error is the setpoint sent minus the actual value.
  image.SetDrive(3, 0x000F, 1000);
  PutU32(image.inputs().data() + 18 + 2, 900);
  EXPECT_EQ(image.Drive(3).following_error_counts, 100);
  EXPECT_EQ(image.safeop_wkc_min(), 8);
  EXPECT_EQ(image.safeop_wkc_max(), 24);
}

}  // namespace
}  // namespace inkcell::ethercat
