// Distributed clocks and watchdogs of the master against the simulator's ESC model: each slave's
// DC oscillator has its own frequency error and a time control loop (sim/ecat/esc.h); the
// master's static drift compensation (ARMW of 0x0910 in Scan) and the reference clock it sends
// in every cyclic frame (FRMW) must bring every slave's system time onto the reference's. The
// truth is the simulator's own clocks compared at one instant; 0x092C is what the ESCs report.
// SM watchdogs: the master's 0x0400/0x0420 decide when a slave whose process data stop leaves
// OP (AL status code 0x001B), and the stop text names it.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "services/motion/ethercat/cell_bus.h"
#include "services/motion/ethercat/master.h"
#include "services/motion/ethercat/stop_text.h"
#include "sim/ecat/esc.h"
#include "sim/ecat/in_process_bus.h"

namespace inkcell::ethercat {
namespace {

// 7 drives with DC (the first is the reference clock), one I/O slave without.
const std::vector<double> kDriftPpm = {0, 40, -25, 60, -10, 15, -45, 0};

struct DcRig {
  std::unique_ptr<ecat_sim::InProcessBus> sim;
  std::unique_ptr<Master> master;
  BusConfig cfg;
};

DcRig StartDc(int compensation_frames, absl::Duration watchdog = absl::Milliseconds(100)) {
  ecat_sim::SimOptions o;
  o.dc_hop_delay_ns = 237;
  o.dc_drift_ppm = kDriftPpm;
  DcRig rig;
  absl::StatusOr<std::unique_ptr<ecat_sim::InProcessBus>> sim = ecat_sim::InProcessBus::Start(o);
  EXPECT_TRUE(sim.ok()) << sim.status();
  rig.sim = *std::move(sim);
  MasterOptions mo;
  mo.clock = &rig.sim->clock();
  mo.dc_drift_compensation_frames = compensation_frames;
  mo.sm_watchdog = watchdog;
  rig.master = std::make_unique<Master>(rig.sim->transport(), mo);
  rig.cfg.clock = &rig.sim->clock();
  return rig;
}

// The largest |system time − the reference's| over the DC slaves at one instant, ns.
std::int64_t TrueSyncError(DcRig& rig) {
  const std::int64_t t = rig.sim->clock().NowNs() + 10'000;
  const std::int64_t ref = rig.sim->chain().slave(0).SystemTimeAt(t);
  std::int64_t worst = 0;
  for (int i = 1; i < 7; ++i) {
    worst = std::max(worst, std::abs(rig.sim->chain().slave(i).SystemTimeAt(t) - ref));
  }
  return worst;
}

std::int64_t WorstReported(const std::vector<std::int64_t>& d) {
  std::int64_t worst = 0;
  for (std::int64_t v : d) worst = std::max(worst, std::abs(v));
  return worst;
}

struct Convergence {
  std::int64_t after_scan_reported = 0;  // max |0x092C| right after Scan
  std::vector<std::int64_t> truth;       // max true error at the sample cycles
  std::vector<std::int64_t> reported;    // max |0x092C| there
};

const std::vector<int> kSampleCycles = {0, 10, 100, 300, 1000, 2000};

// Bring-up to SAFE-OP, then cycles of the 1 ms frame (FRMW + LRW + BRD) on the virtual clock.
Convergence RunCycles(DcRig& rig) {
  Convergence c;
  absl::StatusOr<BringUpResult> up = BringUpToSafeOp(*rig.master, rig.cfg);
  EXPECT_TRUE(up.ok()) << up.status();
  if (!up.ok()) return c;
  for (const SlaveInfo& s : up->slaves) {
    c.after_scan_reported = std::max(c.after_scan_reported, std::abs(s.dc_time_difference_ns));
  }
  CellImage image(rig.cfg, *up);
  Clock& clock = rig.sim->clock();
  std::int64_t next = clock.NowNs();
  for (int k = 0; k <= kSampleCycles.back(); ++k) {
    if (std::find(kSampleCycles.begin(), kSampleCycles.end(), k) != kSampleCycles.end()) {
      c.truth.push_back(TrueSyncError(rig));
      absl::StatusOr<std::vector<std::int64_t>> d = rig.master->ReadDcTimeDifferences();
      EXPECT_TRUE(d.ok()) << d.status();
      c.reported.push_back(d.ok() ? WorstReported(*d) : -1);
    }
    next += rig.cfg.cycle_ns;
    clock.SleepUntilNs(next);
    absl::StatusOr<CycleResult> r = rig.master->Exchange(image.outputs(), image.inputs());
    EXPECT_TRUE(r.ok()) << r.status();
  }
  return c;
}

std::string Text(const Convergence& c) {
  std::string t = absl::StrCat("after scan |0x092C| <= ", c.after_scan_reported, " ns; cycles");
  for (std::size_t i = 0; i < c.truth.size(); ++i) {
    absl::StrAppend(&t, " ", kSampleCycles[i], ": ", c.truth[i], "/", c.reported[i]);
  }
  return absl::StrCat(t, " (max true error / max |0x092C|, ns)");
}

TEST(DcSyncTest, StaticDriftCompensationLocksTheClocksBeforeTheCyclesStart) {
  DcRig rig = StartDc(15000);
  const Convergence c = RunCycles(rig);
  std::printf("DC drift %s ppm, with static drift compensation (15000 ARMW): %s\n",
              "0/40/-25/60/-10/15/-45", Text(c).c_str());
  ASSERT_EQ(c.truth.size(), kSampleCycles.size());
  EXPECT_LE(c.after_scan_reported, 20);
  // The bring-up between Scan and the first cycle takes a while; the learnt drift holds the
  // clocks together meanwhile.
  EXPECT_LE(c.truth[0], 500);
  for (std::size_t i = 2; i < c.truth.size(); ++i) {
    EXPECT_LE(c.truth[i], 30) << "cycle " << kSampleCycles[i];
    EXPECT_LE(c.reported[i], 30) << "cycle " << kSampleCycles[i];
  }
}

TEST(DcSyncTest, WithoutCompensationTheCyclicFrmwConvergesLater) {
  DcRig rig = StartDc(0);
  const Convergence c = RunCycles(rig);
  std::printf("DC drift %s ppm, without static drift compensation: %s\n", "0/40/-25/60/-10/15/-45",
              Text(c).c_str());
  ASSERT_EQ(c.truth.size(), kSampleCycles.size());
  // The drift since the offsets were written (up to 60 ppm over the bring-up) is still there
  // after 10 cycles, while the loops learn it; from 100 cycles on they have.
  EXPECT_GT(c.truth[0], 500);
  EXPECT_GT(c.truth[1], 500) << "10 cycles";
  for (std::size_t i = 2; i < c.truth.size(); ++i) {
    EXPECT_LE(c.truth[i], 30) << "cycle " << kSampleCycles[i];
  }
  EXPECT_LE(c.reported.back(), 30);
}

TEST(DcSyncTest, SmWatchdogTimeIsTheMastersAndTheStopNamesTheSlave) {
  // 50 ms: the ESC's own default (100 ms) would not trip in the 60 ms pause below.
  for (const absl::Duration watchdog : {absl::Milliseconds(50), absl::Milliseconds(100)}) {
    DcRig rig = StartDc(0, watchdog);
    absl::StatusOr<BringUpResult> up = BringUpToSafeOp(*rig.master, rig.cfg);
    ASSERT_TRUE(up.ok()) << up.status();
    CellImage image(rig.cfg, *up);
    ASSERT_TRUE(EnterOp(*rig.master, rig.cfg, image, [](CellImage&) {}).ok());
    rig.sim->clock().SleepForNs(60'000'000);  // the process data stop for 60 ms
    absl::StatusOr<CycleResult> r = rig.master->Exchange(image.outputs(), image.inputs());
    ASSERT_TRUE(r.ok()) << r.status();
    absl::StatusOr<SlaveState> st = rig.master->ReadState(0);
    ASSERT_TRUE(st.ok()) << st.status();
    if (watchdog == absl::Milliseconds(100)) {
      EXPECT_EQ(st->state, AlState::kOp);
      EXPECT_FALSE(st->error);
      continue;
    }
    EXPECT_EQ(st->state, AlState::kSafeOp);
    EXPECT_TRUE(st->error);
    EXPECT_EQ(st->al_code, al_code::kSmWatchdog);
    StopEvent e;
    e.reason = StopReason::kSlaveLeftOp;
    e.value = r->al_status;
    ExecutorOptions opt;
    const std::string text = StopText(*rig.master, e, true, up->slaves, rig.cfg, opt);
    EXPECT_EQ(text,
              "slave 1 (0x1001) left OP: now SAFE-OP with error, AL status code 0x001b sync "
              "manager watchdog");
  }
}

}  // namespace
}  // namespace inkcell::ethercat
