// The master against the slave simulator in-process (sim/ecat over CreateInMemoryLink):
// SDO client, bring-up to OP, the cyclic executor, its refusals and its fault reactions.
#include "services/motion/ethercat/master.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <memory>
#include <numbers>
#include <thread>

#include "common/random.h"
#include "gtest/gtest.h"
#include "services/motion/core/cell.h"
#include "services/motion/ethercat/cell_bus.h"
#include "services/motion/ethercat/cia402.h"
#include "services/motion/ethercat/clock.h"
#include "services/motion/ethercat/executor.h"
#include "services/motion/ethercat/repeatability.h"
#include "services/motion/ethercat/test_trajectory.h"
#include "services/motion/ethercat/transport.h"
#include "sim/ecat/in_process_bus.h"
#include "sim/ecat/slave_chain.h"

namespace inkcell::ethercat {
namespace {

using ecat_sim::SimOptions;
using ecat_sim::SimStats;
using ecat_sim::SlaveChain;

// A simulator and a master on it: over the in-memory link with the simulator's Serve() thread
// (threaded, wall clock), or synchronously (ecat_sim::InProcessBus: the simulator answers inside
// Send(), deterministic on a loaded machine; seeded drops and the delay fault applied there; on
// virtual time unless `time` says otherwise).
class SimBus {
 public:
  explicit SimBus(const SimOptions& options, bool threaded = false,
                  ecat_sim::SimTime time = ecat_sim::SimTime::kVirtual) {
    if (threaded) {
      absl::StatusOr<std::unique_ptr<SlaveChain>> sim = SlaveChain::Create(options);
      EXPECT_TRUE(sim.ok()) << sim.status();
      sim_ = std::move(*sim);
      auto [a, b] = CreateInMemoryLink();
      master_end_ = std::move(a);
      sim_end_ = std::move(b);
      thread_ = std::thread([this] { served_ = sim_->Serve(*sim_end_, stop_); });
      // The simulator answers from its own thread on the wall clock: on a loaded machine it can
      // be descheduled past the production 900 µs (a CI run failed "no reply within 900us").
      // These tests are about frames, mailboxes and counters; the deadline is tested on virtual
      // time.
      MasterOptions mo;
      mo.cycle_timeout = absl::Milliseconds(50);
      master_ = std::make_unique<Master>(*master_end_, mo);
    } else {
      absl::StatusOr<std::unique_ptr<ecat_sim::InProcessBus>> bus =
          ecat_sim::InProcessBus::Start(options, time);
      EXPECT_TRUE(bus.ok()) << bus.status();
      sync_ = *std::move(bus);
      clock_ = &sync_->clock();
      MasterOptions mo;
      mo.clock = clock_;
      master_ = std::make_unique<Master>(sync_->transport(), mo);
    }
  }
  ~SimBus() {
    if (thread_.joinable()) {
      stop_ = true;
      thread_.join();
      EXPECT_TRUE(served_.ok()) << served_;
    }
  }
  Master& master() { return *master_; }
  /// The bus's clock (nullptr = the wall: the threaded simulator).
  Clock* clock() const { return clock_; }
  /// Executor options on the bus's clock.
  ExecutorOptions Options() const {
    ExecutorOptions o;
    o.clock = clock_;
    return o;
  }
  SimStats Stats() const { return sync_ ? sync_->Stats() : sim_->Stats(); }
  /// Frames the master sent (synchronous mode).
  std::int64_t frames_sent() const { return sync_ ? sync_->frames_sent() : Stats().frames_seen; }

 private:
  std::unique_ptr<SlaveChain> sim_;
  std::unique_ptr<FrameTransport> master_end_, sim_end_;
  std::unique_ptr<ecat_sim::InProcessBus> sync_;
  Clock* clock_ = nullptr;
  std::atomic<bool> stop_{false};
  absl::Status served_;
  std::thread thread_;
  std::unique_ptr<Master> master_;
};

// Replies come synchronously; the delay fault (5 ms) is beyond this timeout.
constexpr double kTestReplyTimeoutCycles = 0.9;

std::vector<std::uint8_t> Bytes(std::initializer_list<std::uint8_t> b) { return b; }

TEST(SdoClientTest, ExpeditedSegmentedAndAbortsAgainstTheSimulator) {
  SimOptions o;
  SimBus bus(o, /*threaded=*/true);
  Master& m = bus.master();
  absl::StatusOr<std::vector<SlaveInfo>> slaves = m.Scan();
  ASSERT_TRUE(slaves.ok()) << slaves.status();
  ASSERT_EQ(slaves->size(), 8u);
  EXPECT_EQ((*slaves)[2].station, 0x1003);
  EXPECT_EQ((*slaves)[0].identity, kDriveIdentity);
  EXPECT_EQ((*slaves)[7].identity, kIoIdentity);
  EXPECT_TRUE((*slaves)[0].has_coe());
  EXPECT_FALSE((*slaves)[7].has_coe());
  EXPECT_TRUE((*slaves)[0].dc_supported);
  EXPECT_EQ((*slaves)[0].mailbox_out_start, 0x1000);
  EXPECT_EQ((*slaves)[0].mailbox_in_bytes, 128);
  ASSERT_TRUE(WaitForState(m, kAllSlaves, AlState::kPreOp, absl::Seconds(2), {}, bus.clock()).ok());

  // Expedited upload and download, both ways.
  absl::StatusOr<std::vector<std::uint8_t>> type = m.SdoUpload(2, obj::kDeviceType, 0);
  ASSERT_TRUE(type.ok()) << type.status();
  ASSERT_EQ(type->size(), 4u);
  EXPECT_EQ(GetU32(type->data()), kDriveDeviceType);
  ASSERT_TRUE(m.SdoDownload(2, obj::kFollowingErrorWindow, 0, Bytes({0x34, 0x12, 0, 0})).ok());
  absl::StatusOr<std::vector<std::uint8_t>> w = m.SdoUpload(2, obj::kFollowingErrorWindow, 0);
  ASSERT_TRUE(w.ok()) << w.status();
  EXPECT_EQ(GetU32(w->data()), 0x1234u);

  // Segmented upload (17 bytes) and segmented download, read back.
  absl::StatusOr<std::vector<std::uint8_t>> name = m.SdoUpload(0, 0x1008, 0);
  ASSERT_TRUE(name.ok()) << name.status();
  EXPECT_EQ(std::string(name->begin(), name->end()), "inkcell CSP drive");
  for (const std::string axis : {"q3", "turntable q7, the long name!"}) {
    const std::vector<std::uint8_t> a(axis.begin(), axis.end());
    ASSERT_TRUE(m.SdoDownload(2, 0x2000, 0, a, /*segmented=*/true).ok());
    absl::StatusOr<std::vector<std::uint8_t>> back = m.SdoUpload(2, 0x2000, 0);
    ASSERT_TRUE(back.ok()) << back.status();
    EXPECT_EQ(std::string(back->begin(), back->end()), axis);
  }
  // A normal (non-forced) download longer than 4 bytes carries the data in the init message.
  const std::string longer = "axis seven";
  ASSERT_TRUE(
      m.SdoDownload(6, 0x2000, 0, std::vector<std::uint8_t>(longer.begin(), longer.end())).ok());

  // Aborts surface with their code and text.
  absl::Status s = m.SdoDownload(2, obj::kModesOfOperation, 0, Bytes({1}));
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(s.message().find("slave 3 (0x1003)"), std::string::npos) << s;
  EXPECT_NE(s.message().find("0x6060:00"), std::string::npos) << s;
  EXPECT_NE(s.message().find("0x06090030"), std::string::npos) << s;
  EXPECT_NE(s.message().find("value range"), std::string::npos) << s;
  s = m.SdoDownload(1, obj::kDeviceType, 0, Bytes({1, 2, 3, 4}));
  EXPECT_NE(s.message().find("0x06010002"), std::string::npos) << s;
  absl::StatusOr<std::vector<std::uint8_t>> none = m.SdoUpload(1, 0x5FFF, 0);
  EXPECT_EQ(none.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(none.status().message().find("0x06020000"), std::string::npos) << none.status();
  // The I/O slave has no mailbox.
  EXPECT_EQ(m.SdoUpload(7, 0x1000, 0).status().code(), absl::StatusCode::kFailedPrecondition);
  // 8 is accepted, and the master keeps working after aborts.
  EXPECT_TRUE(m.SdoDownload(2, obj::kModesOfOperation, 0, Bytes({8})).ok());
}

TEST(BringUpTest, ReachesOpWithWorkingCounter24) {
  SimOptions o;
  SimBus bus(o, /*threaded=*/true);
  Master& m = bus.master();
  BusConfig cfg;
  absl::StatusOr<BringUpResult> up = BringUpToSafeOp(m, cfg);
  ASSERT_TRUE(up.ok()) << up.status();
  EXPECT_EQ(up->layout.expected_wkc, 24);
  EXPECT_EQ(up->layout.output_bytes, 7u * 6 + 1);
  EXPECT_EQ(up->layout.input_bytes, 7u * 10 + 1);
  ASSERT_EQ(up->device_names.size(), 7u);
  EXPECT_EQ(up->device_names[0], "inkcell CSP drive");
  EXPECT_EQ(up->axis_names[2], "q3");
  CellImage image(cfg, *up);
  ASSERT_TRUE(EnterOp(m, cfg, image, [](CellImage& im) {
                for (int j = 0; j < 7; ++j) im.SetDrive(j, 0, im.Drive(j).position_counts);
              }).ok());
  for (int i = 0; i < 20; ++i) {
    absl::StatusOr<CycleResult> r = m.Exchange(image.outputs(), image.inputs());
    ASSERT_TRUE(r.ok()) << r.status();
    EXPECT_EQ(r->wkc, 24);
    EXPECT_EQ(r->al_status, 0x0008);
    EXPECT_EQ(r->al_status_wkc, 8);
  }
  EXPECT_EQ(m.ExpectedWkc(), 24);
  EXPECT_EQ(DecodeStatusword(image.Drive(0).statusword), DriveState::kSwitchOnDisabled);
  const SimStats st = bus.Stats();
  for (const auto& s : st.slaves) EXPECT_EQ(s.state, AlState::kOp);
}

// The simulator's SM watchdog (100 ms without output writes in OP) runs on the bus's virtual
// clock: a master stalled for longer in wall time trips nothing, while 150 ms of bus time
// without a frame does (SAFE-OP with AL code 0x001B), as on real drives.
TEST(BringUpTest, TheWatchdogFollowsTheVirtualClockNotTheHost) {
  SimOptions o;
  SimBus bus(o);
  Master& m = bus.master();
  BusConfig cfg;
  cfg.clock = bus.clock();
  absl::StatusOr<BringUpResult> up = BringUpToSafeOp(m, cfg);
  ASSERT_TRUE(up.ok()) << up.status();
  CellImage image(cfg, *up);
  auto hold = [](CellImage& im) {
    for (int j = 0; j < 7; ++j) im.SetDrive(j, 0, im.Drive(j).position_counts);
  };
  ASSERT_TRUE(EnterOp(m, cfg, image, hold).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(150));  // the host stalls
  absl::StatusOr<CycleResult> r = m.Exchange(image.outputs(), image.inputs());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->al_status, 0x0008);       // still OP: no bus time passed
  bus.clock()->SleepForNs(150'000'000);  // 150 ms of bus time without a frame
  r = m.Exchange(image.outputs(), image.inputs());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_NE(r->al_status, 0x0008);
  absl::StatusOr<SlaveState> st = m.ReadState(0);
  ASSERT_TRUE(st.ok()) << st.status();
  EXPECT_EQ(st->state, AlState::kSafeOp);
  EXPECT_TRUE(st->error);
  EXPECT_EQ(st->al_code, al_code::kSmWatchdog);
}

TEST(BringUpTest, WrongOutputSizeIsRefusedAtSafeOpWithTheAlCode) {
  SimOptions o;
  o.drives = 1;
  o.io = 0;
  SimBus bus(o);
  Master& m = bus.master();
  ASSERT_TRUE(m.Scan().ok());
  ASSERT_TRUE(WaitForState(m, kAllSlaves, AlState::kPreOp, absl::Seconds(2), {}, bus.clock()).ok());
  // The default mapping (6/10 bytes) against an SM2 of 4 bytes.
  const SlaveProcessData pd[] = {{0, kDriveSm2Start, 4, kDriveSm3Start, kDriveInputBytes}};
  ASSERT_TRUE(m.ConfigureProcessImage(pd).ok());
  absl::Status s = WaitForState(m, kAllSlaves, AlState::kSafeOp, absl::Seconds(2), {}, bus.clock());
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(s.message().find("slave 1 (0x1001) refused SAFE-OP: AL status code 0x001d invalid "
                             "output configuration"),
            std::string::npos)
      << s;
}

TEST(BringUpTest, WrongChainIsRefusedWithTheCounts) {
  SimOptions o;
  o.drives = 5;
  SimBus bus(o);
  absl::StatusOr<BringUpResult> up = BringUpToSafeOp(bus.master(), BusConfig{});
  EXPECT_EQ(up.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(up.status().message().find("expected 8 slaves (7 drives + 1 I/O), found 6"),
            std::string::npos)
      << up.status();
}

// A smooth move of every axis by `amplitude` rad (−0.8 × on the odd ones) and back over
// `seconds`, starting at 0, with the valve on between 10 % and 90 % of the time.
motion::Trajectory TestTrajectory(double seconds, double amplitude) {
  const double a = amplitude;
  const double b = -0.8 * amplitude;
  return OutAndBack(seconds, {a, b, a, b, a, b, a});
}

TEST(ExecutorTest, RunsATrajectoryToTheEndAndFollowsIt) {
  SimOptions o;
  SimBus bus(o);
  const motion::Trajectory traj = TestTrajectory(0.6, 0.2);
  ExecutorOptions opt = bus.Options();
  opt.reply_timeout_cycles = kTestReplyTimeoutCycles;
  ExecutionControl control;
  absl::StatusOr<ExecutionResult> r =
      Execute(bus.master(), traj, motion::DefaultCell(), opt, &control);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->completed) << r->reason_text;
  EXPECT_EQ(r->reason, StopReason::kNone);
  EXPECT_EQ(r->samples_sent, static_cast<std::int64_t>(traj.samples.size()));
  EXPECT_EQ(r->wkc_errors, 0);
  EXPECT_EQ(r->lost_frames, 0);
  EXPECT_EQ(r->expected_wkc, 24);
  EXPECT_EQ(control.phase.load(), 4);
  // Every run row: target = the trajectory sample, actual within the lag of the target.
  // Lag: the first-order 2 ms time constant plus ~2 cycles of transport at ≤ 2 rad/s.
  std::size_t run_rows = 0;
  for (const FeedbackRow& row : r->feedback) {
    if (row.phase != RowPhase::kRun) continue;
    ASSERT_GE(row.sample, 0);
    const motion::TrajectorySample& s = traj.samples[row.sample];
    EXPECT_EQ(row.valve, s.valve) << row.sample;
    EXPECT_EQ(row.wkc, 24);
    for (int j = 0; j < 7; ++j) {
      EXPECT_NEAR(row.target[j], s.q[j], 1e-5) << "q" << j + 1 << " sample " << row.sample;
      EXPECT_NEAR(row.q[j], s.q[j], 0.012) << "q" << j + 1 << " sample " << row.sample;
    }
    ++run_rows;
  }
  EXPECT_EQ(run_rows, traj.samples.size());
  // The end position is reached (settled within 0.5 mrad) and the valve ends off, inked once.
  const SimStats st = bus.Stats();
  ASSERT_EQ(st.drives.size(), 7u);
  for (int j = 0; j < 7; ++j) {
    EXPECT_NEAR(st.drives[j].position_rad, traj.samples.back().q[j], 6e-4) << j;
    EXPECT_LT(r->max_following_error_counts[j], 5000) << j;
    // The same maximum in radians, as the motion service reports it (it stayed 0 once).
    EXPECT_DOUBLE_EQ(r->max_following_error_rad[j],
                     r->max_following_error_counts[j] / opt.counts_per_rad[j])
        << j;
    // A drive that follows a moving setpoint lags it (the simulator's drive model does).
    if (traj.samples.front().q[j] != traj.samples.back().q[j]) {
      EXPECT_GT(r->max_following_error_counts[j], 0) << j;
    }
  }
  EXPECT_EQ(st.valve_on_transitions, 1);
  ASSERT_EQ(st.io.size(), 1u);
  EXPECT_FALSE(st.io[0].valve_on);
  EXPECT_NEAR(r->valve_on_s, 0.8 * 0.6, 0.003);
}

TEST(ExecutorTest, RefusesLimitPlusOnePercentBeforeTouchingTheBus) {
  SimOptions o;
  SimBus bus(o);
  motion::Cell cell = motion::DefaultCell();
  // A ramp at 101 % of q2's velocity limit.
  motion::Trajectory t;
  for (int k = 0; k < 100; ++k) {
    motion::TrajectorySample s;
    s.t = k * 0.001;
    s.q[1] = 1.01 * cell.limits.vel[1] * s.t;
    t.samples.push_back(s);
  }
  // The acceleration of the first step is also beyond the limit: use a gentle ramp-up check
  // by allowing a huge acceleration limit, so the velocity is what is refused.
  cell.limits.acc[1] = 1e9;
  absl::StatusOr<ExecutionResult> r = Execute(bus.master(), t, cell, bus.Options());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("q2 velocity"), std::string::npos) << r.status();
  // The position, acceleration and cycle checks and the 99 % pass: preflight_test.cc.
  EXPECT_EQ(bus.frames_sent(), 0);  // nothing was sent at all
}

TEST(ExecutorTest, RefusesAStartFarFromTheActualPositionWithZeroSetpoints) {
  SimOptions o;
  o.initial_position_rad = {0, 0.5, 0, 0, 0, 0, 0};
  SimBus bus(o);
  absl::StatusOr<ExecutionResult> r =
      Execute(bus.master(), TestTrajectory(0.5, 0.1), motion::DefaultCell(), bus.Options());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(r.status().message().find("on q2"), std::string::npos) << r.status();
  const SimStats st = bus.Stats();
  EXPECT_EQ(st.lrw_in_op, 0);
  EXPECT_EQ(st.enabled_lrw, -1);
  EXPECT_NEAR(st.drives[1].position_rad, 0.5, 1e-4);
}

TEST(ExecutorTest, MovesToStartWhenAsked) {
  SimOptions o;
  o.initial_position_rad = {0.05, -0.05, 0, 0, 0, 0, 0.1};
  SimBus bus(o);
  ExecutorOptions opt = bus.Options();
  opt.reply_timeout_cycles = kTestReplyTimeoutCycles;
  opt.move_to_start = true;
  const motion::Trajectory traj = TestTrajectory(0.5, 0.1);
  absl::StatusOr<ExecutionResult> r = Execute(bus.master(), traj, motion::DefaultCell(), opt);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->completed) << r->reason_text;
  EXPECT_GT(r->move_samples, 10);
  EXPECT_EQ(r->samples_sent, r->move_samples + static_cast<std::int64_t>(traj.samples.size()));
  EXPECT_NEAR(bus.Stats().drives[6].position_rad, traj.samples.back().q[6], 6e-4);
}

// The turntable turns without end: a table standing two turns away runs the trajectory two
// turns on, with a move as short as from the nearby angle — it does not unwind first.
TEST(ExecutorTest, MoveToStartTakesTheNearestTurnOfTheTable) {
  constexpr double kTwoTurns = 4 * 3.14159265358979323846;
  const motion::Trajectory traj = TestTrajectory(0.5, 0.1);
  std::int64_t move_near = 0;
  {
    SimOptions o;
    o.initial_position_rad = {0.05, -0.05, 0, 0, 0, 0, 0.1};
    SimBus bus(o);
    ExecutorOptions opt = bus.Options();
    opt.reply_timeout_cycles = kTestReplyTimeoutCycles;
    opt.move_to_start = true;
    absl::StatusOr<ExecutionResult> r = Execute(bus.master(), traj, motion::DefaultCell(), opt);
    ASSERT_TRUE(r.ok()) << r.status();
    move_near = r->move_samples;
  }
  SimOptions o;
  o.initial_position_rad = {0.05, -0.05, 0, 0, 0, 0, 0.1 + kTwoTurns};
  SimBus bus(o);
  ExecutorOptions opt = bus.Options();
  opt.reply_timeout_cycles = kTestReplyTimeoutCycles;
  opt.move_to_start = true;
  absl::StatusOr<ExecutionResult> r = Execute(bus.master(), traj, motion::DefaultCell(), opt);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->completed) << r->reason_text;
  EXPECT_EQ(r->move_samples, move_near);
  EXPECT_NEAR(bus.Stats().drives[6].position_rad, traj.samples.back().q[6] + kTwoTurns, 6e-4);
  // (Without wrap_turntable the table would first unwind two turns: a move of ~15 s.)
}

TEST(ExecutorTest, DryRunReachesOpAndNeverEnables) {
  SimOptions o;
  SimBus bus(o);
  ExecutorOptions opt = bus.Options();
  opt.reply_timeout_cycles = kTestReplyTimeoutCycles;
  opt.dry_run = true;
  absl::StatusOr<ExecutionResult> r =
      Execute(bus.master(), TestTrajectory(0.5, 0.1), motion::DefaultCell(), opt);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->completed) << r->reason_text;
  EXPECT_TRUE(r->dry_run);
  EXPECT_EQ(r->samples_sent, 0);
  EXPECT_EQ(r->wkc_errors, 0);
  const SimStats st = bus.Stats();
  EXPECT_GT(st.lrw_in_op, 50);
  EXPECT_EQ(st.enabled_lrw, -1);  // never enabled
  for (const auto& d : st.drives) EXPECT_NEAR(d.position_rad, 0, 1e-4);
}

// The common checks of a stopped run: reason, stop within 10 cycles, valve off from the stop,
// no new setpoint after it, the simulator's axes still at the end. With `replies_lost` (every
// reply late from the fault on) the stop cannot be seen in the feedback; the simulator's end
// state then shows it: axes within 10 cycles of travel at full speed of the last known
// position.
void ExpectSafeStop(const ExecutionResult& r, const SimStats& st, StopReason reason,
                    const std::string& text, bool replies_lost) {
  EXPECT_FALSE(r.completed);
  EXPECT_EQ(r.reason, reason) << StopReasonName(r.reason) << ": " << r.reason_text;
  EXPECT_NE(r.reason_text.find(text), std::string::npos) << r.reason_text;
  ASSERT_GE(r.stop_row, 0);
  const auto n = static_cast<std::int64_t>(r.feedback.size());
  ASSERT_EQ(st.drives.size(), 7u);
  for (const auto& d : st.drives) {
    EXPECT_NE(std::string(d.state), "Operation enabled") << d.axis;
  }
  if (replies_lost) {
    EXPECT_FALSE(r.stop_confirmed);
    EXPECT_NE(r.reason_text.find("NOT confirmed"), std::string::npos) << r.reason_text;
    ASSERT_GT(r.stop_row, 0);
    for (int j = 0; j < 7; ++j) {
      EXPECT_NEAR(st.drives[j].position_rad, r.feedback[r.stop_row - 1].q[j], 10 * 0.001 * 1.3)
          << "q" << j + 1;
    }
    EXPECT_FALSE(st.io[0].valve_on);
    EXPECT_LE(st.valve_on_transitions, 1);
    return;
  }
  EXPECT_TRUE(r.stop_confirmed) << r.reason_text;
  EXPECT_LE(r.stopped_row - r.stop_row, 10);
  ASSERT_GT(n, r.stop_row + 1);
  const FeedbackRow& first_after = r.feedback[r.stop_row + 1];
  for (std::int64_t i = r.stop_row + 1; i < n; ++i) {
    const FeedbackRow& row = r.feedback[i];
    EXPECT_FALSE(row.valve) << i;
    EXPECT_TRUE(row.phase == RowPhase::kStop || row.phase == RowPhase::kDisable) << i;
    for (int j = 0; j < 7; ++j) EXPECT_EQ(row.target[j], first_after.target[j]) << i;
  }
  // Still within 10 cycles: the actual positions 10 rows after the stop equal the end ones.
  const std::int64_t k = std::min(n - 1, r.stop_row + 10);
  for (int j = 0; j < 7; ++j) {
    EXPECT_NEAR(r.feedback[k].q[j], r.feedback[n - 1].q[j], 2e-4) << "q" << j + 1;
  }
  ASSERT_EQ(st.io.size(), 1u);
  EXPECT_FALSE(st.io[0].valve_on);
  EXPECT_LE(st.valve_on_transitions, 1);
  // The simulator ends where the feedback ended.
  for (int j = 0; j < 7; ++j) {
    EXPECT_NEAR(st.drives[j].position_rad, r.feedback[n - 1].q[j], 2e-4) << "q" << j + 1;
  }
}

struct FaultCase {
  const char* name;
  const char* fault;  // --fault spec ("" = none)
  double drop_rate;
  bool client_stop;
  StopReason reason;
  const char* text;
  bool replies_lost = false;
};

class FaultTest : public ::testing::TestWithParam<FaultCase> {};

TEST_P(FaultTest, StopsAllAxesWithinTenCyclesValveOff) {
  const FaultCase& c = GetParam();
  SimOptions o;
  o.seed = 7;
  o.drop_rate = c.drop_rate;
  if (*c.fault) {
    absl::StatusOr<ecat_sim::FaultSpec> f = ecat_sim::ParseFaultSpec(c.fault);
    ASSERT_TRUE(f.ok()) << f.status();
    o.faults.push_back(*f);
  }
  // A client stop comes from another thread at a moment of the wall clock: wall time there.
  SimBus bus(o, /*threaded=*/false,
             c.client_stop ? ecat_sim::SimTime::kWall : ecat_sim::SimTime::kVirtual);
  ExecutionControl control;
  std::thread stopper;
  if (c.client_stop) {
    stopper = std::thread([&] {
      while (control.sample.load() < 250) std::this_thread::sleep_for(std::chrono::milliseconds(1));
      control.stop = true;
    });
  }
  ExecutorOptions opt = bus.Options();
  opt.reply_timeout_cycles = kTestReplyTimeoutCycles;
  absl::StatusOr<ExecutionResult> r =
      Execute(bus.master(), TestTrajectory(1.0, 0.4), motion::DefaultCell(), opt, &control);
  if (stopper.joinable()) stopper.join();
  ASSERT_TRUE(r.ok()) << r.status();
  ExpectSafeStop(*r, bus.Stats(), c.reason, c.text, c.replies_lost);
  // The stop came during the run, after some setpoints, well before the end.
  EXPECT_GT(r->stop_row, 50);
  EXPECT_LT(r->samples_sent, 1001);
}

INSTANTIATE_TEST_SUITE_P(
    Faults, FaultTest,
    ::testing::Values(
        FaultCase{"drive_fault", "drive-fault:3@200", 0, false, StopReason::kDriveFault,
                  "drive q3 (slave 3 (0x1003))"},
        FaultCase{"stall", "stall:2@300", 0, false, StopReason::kFollowingError, "q2"},
        FaultCase{"safeop", "safeop:4@200", 0, false, StopReason::kSlaveLeftOp,
                  "slave 4 (0x1004) left OP"},
        FaultCase{"estop", "estop@200", 0, false, StopReason::kEstop, "e-stop"},
        FaultCase{"delay", "delay:5@200", 0, false, StopReason::kLostFrame, "lost or late", true},
        FaultCase{"drops", "", 0.01, false, StopReason::kLostFrame, "lost or late"},
        FaultCase{"drop_burst", "drop:3@200", 0, false, StopReason::kLostFrame, "lost or late"},
        FaultCase{"client_stop", "", 0, true, StopReason::kClientStop, "client"}),
    [](const ::testing::TestParamInfo<FaultCase>& i) { return std::string(i.param.name); });

TEST(VirtualClockTest, SleepingMovesTimeOnlyForwardAndNeverWaits) {
  VirtualClock clock(5'000);
  EXPECT_EQ(clock.NowNs(), 5'000);
  clock.SleepUntilNs(1'000);  // in the past: nothing
  EXPECT_EQ(clock.NowNs(), 5'000);
  const auto t0 = std::chrono::steady_clock::now();
  clock.SleepUntilNs(3'600'000'000'000);  // an hour on
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(1));
  EXPECT_EQ(clock.NowNs(), 3'600'000'000'000);
  clock.SleepForNs(10);
  clock.AdvanceNs(5);
  clock.AdvanceNs(-100);  // ignored
  EXPECT_EQ(clock.NowNs(), 3'600'000'000'015);
  // Concurrent sleepers leave it at the latest deadline, and no reader sees it go back.
  VirtualClock shared(0);
  std::atomic<bool> went_back{false};
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      std::int64_t seen = 0;
      for (std::int64_t k = 1; k <= 20'000; ++k) {
        shared.SleepUntilNs(k * 4 + t);
        const std::int64_t now = shared.NowNs();
        if (now < seen) went_back = true;
        seen = now;
      }
    });
  }
  for (std::thread& th : threads) th.join();
  EXPECT_FALSE(went_back.load());
  EXPECT_EQ(shared.NowNs(), 20'000 * 4 + 3);
}

TEST(MonotonicClockTest, SleepsToAnAbsoluteDeadline) {
  MonotonicClock clock;
  const std::int64_t t0 = clock.NowNs();
  clock.SleepUntilNs(t0 + 2'000'000);
  EXPECT_GE(clock.NowNs(), t0 + 2'000'000);
  clock.SleepUntilNs(t0);  // in the past: returns at once
}

// The same seeded run on the wall clock and on the bus's virtual clock: identical feedback
// (every row's actual and target positions, valve, working counter, phase and sample) and the
// same following errors; only the wall time it takes differs (printed, not asserted). With
// seeded frame drops too: the same frames are lost, in bring-up and in the cycle.
struct SameFeedbackCase {
  const char* name;
  double drop_rate;
  int wkc_error_tolerance;
};
class VirtualTimeTest : public ::testing::TestWithParam<SameFeedbackCase> {};

TEST_P(VirtualTimeTest, ExecutionGivesTheSameFeedbackAsOnTheWallClock) {
  const SameFeedbackCase& c = GetParam();
  SimOptions o;
  o.seed = 11;
  o.drop_rate = c.drop_rate;
  o.initial_position_rad = {0.02, -0.03, 0, 0.01, 0, 0, 0.05};
  const motion::Trajectory traj = TestTrajectory(0.8, 0.3);
  struct Run {
    ExecutionResult result;
    SimStats stats;
    std::int64_t frames_sent = 0;
    double wall_s = 0;
    std::int64_t bus_ns = 0;  // time on the bus's clock from bring-up to the end
  };
  auto run = [&](ecat_sim::SimTime time) {
    SimBus bus(o, /*threaded=*/false, time);
    ExecutorOptions opt = bus.Options();
    opt.move_to_start = true;
    opt.wkc_error_tolerance = c.wkc_error_tolerance;
    Run out;
    const std::int64_t bus0 = bus.clock()->NowNs();
    const auto t0 = std::chrono::steady_clock::now();
    absl::StatusOr<ExecutionResult> r = Execute(bus.master(), traj, motion::DefaultCell(), opt);
    out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    out.bus_ns = bus.clock()->NowNs() - bus0;
    EXPECT_TRUE(r.ok()) << r.status();
    if (r.ok()) out.result = *std::move(r);
    out.stats = bus.Stats();
    out.frames_sent = bus.frames_sent();
    return out;
  };
  // A wall-clock run the machine stalled (its cycle thread woke too late: a fresh CI run saw
  // 100 ms while the fuzz targets built beside the tests) says nothing about virtual time: it
  // is run again, at most twice more.
  Run wall = run(ecat_sim::SimTime::kWall);
  for (int again = 0;
       again < 2 && !wall.result.completed && wall.result.reason == StopReason::kCycleOverrun;
       ++again) {
    wall = run(ecat_sim::SimTime::kWall);
  }
  const Run virt = run(ecat_sim::SimTime::kVirtual);
  for (const Run* r : {static_cast<const Run*>(&wall), &virt}) {
    EXPECT_TRUE(r->result.completed) << r->result.reason_text;
    EXPECT_EQ(r->result.wkc_errors, 0);
    if (c.drop_rate == 0) {
      EXPECT_EQ(r->result.lost_frames, 0);
    }
  }
  if (c.drop_rate > 0) {
    EXPECT_GT(virt.result.lost_frames, 0);
  }
  EXPECT_EQ(virt.result.late_cycles, 0);  // nothing is late on virtual time
  EXPECT_EQ(virt.result.max_lateness_us, 0);
  EXPECT_EQ(virt.frames_sent, wall.frames_sent);
  EXPECT_EQ(virt.result.lost_frames, wall.result.lost_frames);
  EXPECT_EQ(virt.result.cycles, wall.result.cycles);
  EXPECT_EQ(virt.result.samples_sent, wall.result.samples_sent);
  EXPECT_EQ(virt.result.move_samples, wall.result.move_samples);
  EXPECT_EQ(virt.result.max_following_error_counts, wall.result.max_following_error_counts);
  EXPECT_EQ(virt.result.max_following_error_rad, wall.result.max_following_error_rad);
  EXPECT_EQ(virt.result.valve_on_s, wall.result.valve_on_s);
  ASSERT_EQ(virt.result.feedback.size(), wall.result.feedback.size());
  for (std::size_t i = 0; i < wall.result.feedback.size(); ++i) {
    const FeedbackRow& a = wall.result.feedback[i];
    const FeedbackRow& b = virt.result.feedback[i];
    ASSERT_EQ(a.t, b.t) << i;
    ASSERT_EQ(a.q, b.q) << "row " << i;
    ASSERT_EQ(a.target, b.target) << "row " << i;
    ASSERT_EQ(a.valve, b.valve) << i;
    ASSERT_EQ(a.wkc, b.wkc) << i;
    ASSERT_EQ(a.phase, b.phase) << i;
    ASSERT_EQ(a.sample, b.sample) << i;
  }
  ASSERT_EQ(virt.stats.drives.size(), wall.stats.drives.size());
  for (std::size_t j = 0; j < wall.stats.drives.size(); ++j) {
    EXPECT_EQ(virt.stats.drives[j].position_counts, wall.stats.drives[j].position_counts) << j;
    EXPECT_EQ(virt.stats.drives[j].max_following_error_counts,
              wall.stats.drives[j].max_following_error_counts)
        << j;
  }
  EXPECT_EQ(virt.stats.lrw_count, wall.stats.lrw_count);
  EXPECT_EQ(virt.stats.frames_dropped, wall.stats.frames_dropped);
  EXPECT_EQ(virt.stats.valve_on_cycles, wall.stats.valve_on_cycles);
  // The virtual run spans at least its cycles on its own clock.
  EXPECT_GE(virt.bus_ns, virt.result.cycles * 1'000'000);
  std::printf(
      "benchmark (%s): %lld cycles (%.2f s of bus time): wall clock %.3f s, virtual clock "
      "%.3f s (%.0fx)\n",
      c.name, static_cast<long long>(virt.result.cycles), static_cast<double>(virt.bus_ns) * 1e-9,
      wall.wall_s, virt.wall_s, wall.wall_s / std::max(virt.wall_s, 1e-9));
}

INSTANTIATE_TEST_SUITE_P(Runs, VirtualTimeTest,
                         ::testing::Values(SameFeedbackCase{"clean", 0, 0},
                                           SameFeedbackCase{"drops", 0.002, 2}),
                         [](const ::testing::TestParamInfo<SameFeedbackCase>& i) {
                           return std::string(i.param.name);
                         });

TEST(RepeatabilityTest, SigmasOfThePenTip) {
  const motion::Cell cell = motion::DefaultCell();
  std::vector<std::vector<std::array<double, 7>>> runs(3, std::vector<std::array<double, 7>>(5));
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 5; ++k) {
      runs[r][k] = {0.1 * k, -1.2, 1.0, -1.4, -1.57, 0, 0};
      runs[r][k][0] += (r - 1) * 1e-4;  // q1 spread: moves the tip sideways
    }
  }
  absl::StatusOr<RepeatabilityReport> rep = ComputeRepeatability(runs, cell);
  ASSERT_TRUE(rep.ok()) << rep.status();
  EXPECT_EQ(rep->points, 5u);
  EXPECT_EQ(rep->middle.sample, 2u);
  EXPECT_GT(rep->start.spatial_mm, 0.01);
  EXPECT_LT(rep->start.spatial_mm, 0.2);
  EXPECT_NEAR(rep->start.spatial_mm,
              std::sqrt(rep->start.sigma_x_mm * rep->start.sigma_x_mm +
                        rep->start.sigma_y_mm * rep->start.sigma_y_mm +
                        rep->start.sigma_z_mm * rep->start.sigma_z_mm),
              1e-12);
  EXPECT_NEAR(rep->start.sigma_z_mm, 0, 1e-9);  // q1 turns about z
  runs[1].pop_back();
  EXPECT_EQ(ComputeRepeatability(runs, cell).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace inkcell::ethercat
