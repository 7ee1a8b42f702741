// The bus held in OP between executions (held_bus.h), against the in-process slave simulator on
// virtual time: one bring-up for two runs, the drives enabled at the end position between them,
// and a bus brought up again after a fault in a run or a slave leaving OP during the hold.
#include "services/motion/ethercat/held_bus.h"

#include <string>

#include "gtest/gtest.h"
#include "services/motion/core/cell.h"
#include "services/motion/ethercat/cia402.h"
#include "services/motion/ethercat/executor.h"
#include "services/motion/ethercat/test_trajectory.h"
#include "sim/ecat/master_on_sim.h"
#include "sim/ecat/slave_chain.h"

namespace inkcell::ethercat {
namespace {

constexpr std::array<double, 7> kOut = {0.2, -0.16, 0.2, -0.16, 0.2, -0.16, 0.2};

// A trajectory that starts where OutAndBack(0.6, kOut) is at its middle sample and ends at rest
// there: a hold of `seconds`.
motion::Trajectory StayAt(const std::array<double, 7>& q, double seconds) {
  motion::Trajectory t;
  t.cycle_s = 0.001;
  for (int k = 0; k < static_cast<int>(seconds / t.cycle_s); ++k) {
    motion::TrajectorySample s;
    s.t = k * t.cycle_s;
    s.q = q;
    t.samples.push_back(s);
  }
  return t;
}

// A raised cosine 0 → amplitude (not back), at rest at both ends.
motion::Trajectory OutOnly(double seconds) {
  motion::Trajectory t = OutAndBack(2 * seconds, kOut);
  t.samples.resize(t.samples.size() / 2 + 1);
  return t;
}

// A simulator with `fault` ("KIND@N") placed `after` LRWs past the end of a first run of `out`
// (the fault clock counts LRWs since the drives were first enabled): a first pass without
// faults gives that count.
SimBusRun StartWithFaultAfterFirstRun(const motion::Trajectory& out, const std::string& fault,
                                      std::int64_t after) {
  std::int64_t lrw_after_first = 0;
  {
    SimBusRun run = StartSimBus({});
    HeldBus held;
    EXPECT_TRUE(Execute(*run.master, out, motion::DefaultCell(), run.options, nullptr, &held).ok());
    lrw_after_first = run.sim->Stats().enabled_lrw;
  }
  ecat_sim::SimOptions o;
  absl::StatusOr<ecat_sim::FaultSpec> f =
      ecat_sim::ParseFaultSpec(fault + "@" + std::to_string(lrw_after_first + after));
  EXPECT_TRUE(f.ok()) << f.status();
  if (f.ok()) o.faults.push_back(*f);
  return StartSimBus(o);
}

TEST(HeldBusTest, TwoRunsOneBringUpDrivesHeldEnabledAtTheEnd) {
  SimBusRun run = StartSimBus({});
  ASSERT_NE(run.sim, nullptr);
  HeldBus held;
  const motion::Cell cell = motion::DefaultCell();
  const motion::Trajectory out = OutOnly(0.4);
  absl::StatusOr<ExecutionResult> a = Execute(*run.master, out, cell, run.options, nullptr, &held);
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_TRUE(a->completed) << a->reason_text;
  EXPECT_TRUE(a->brought_up);
  EXPECT_GT(a->bring_up_s, 0.0);
  EXPECT_TRUE(a->holding);
  EXPECT_TRUE(held.in_op);
  EXPECT_EQ(held.bring_ups, 1);
  // Between the runs: 300 hold cycles; every drive stays in Operation enabled at the end.
  for (int k = 0; k < 300; ++k) HoldCycle(*run.master, held, run.options);
  ASSERT_TRUE(held.in_op) << held.dropped;
  const ecat_sim::SimStats st = run.sim->Stats();
  for (int j = 0; j < 7; ++j) {
    EXPECT_NEAR(st.drives[j].position_rad, out.samples.back().q[j], 5e-5) << "q" << j + 1;
    EXPECT_EQ(DecodeStatusword(st.drives[j].statusword), DriveState::kOperationEnabled)
        << "q" << j + 1;
  }
  for (const ecat_sim::SlaveAlStats& s : st.slaves) EXPECT_EQ(s.state, AlState::kOp);
  // The second run starts where the first ended: no bring-up, no move, OP throughout.
  absl::StatusOr<ExecutionResult> b =
      Execute(*run.master, StayAt(out.samples.back().q, 0.2), cell, run.options, nullptr, &held);
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_TRUE(b->completed) << b->reason_text;
  EXPECT_FALSE(b->brought_up);
  EXPECT_EQ(b->bring_up_s, 0.0);
  EXPECT_EQ(b->bring_up_reason, "");
  EXPECT_EQ(b->move_samples, 0);
  EXPECT_EQ(held.bring_ups, 1);
  EXPECT_TRUE(held.in_op);
  // Its time on the bus is its own samples plus the settle, no bring-up.
  EXPECT_LT(b->bus_time_s, 0.2 + 0.05);
  // Released: quick stop, disabled, INIT.
  DropHeld(*run.master, held, run.options, "");
  EXPECT_FALSE(held.in_op);
  for (const ecat_sim::DriveStats& d : run.sim->Stats().drives) {
    EXPECT_NE(DecodeStatusword(d.statusword), DriveState::kOperationEnabled);
  }
}

TEST(HeldBusTest, AFaultInARunDisablesAndTheNextRunBringsTheBusUpAgain) {
  const motion::Cell cell = motion::DefaultCell();
  const motion::Trajectory out = OutOnly(0.4);
  const motion::Trajectory stay = StayAt(out.samples.back().q, 0.5);
  // 200 cycles into the second run.
  SimBusRun run = StartWithFaultAfterFirstRun(out, "drive-fault:3", 200);
  ASSERT_NE(run.sim, nullptr);
  HeldBus held;
  absl::StatusOr<ExecutionResult> a = Execute(*run.master, out, cell, run.options, nullptr, &held);
  ASSERT_TRUE(a.ok() && a->completed);
  absl::StatusOr<ExecutionResult> b = Execute(*run.master, stay, cell, run.options, nullptr, &held);
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_FALSE(b->completed);
  EXPECT_EQ(b->reason, StopReason::kDriveFault) << b->reason_text;
  EXPECT_FALSE(b->holding);
  EXPECT_FALSE(held.in_op);
  EXPECT_EQ(held.bring_ups, 1);
  // Everything stopped: no drive enabled.
  for (const ecat_sim::DriveStats& d : run.sim->Stats().drives) {
    EXPECT_NE(DecodeStatusword(d.statusword), DriveState::kOperationEnabled);
  }
  absl::StatusOr<ExecutionResult> c = Execute(*run.master, stay, cell, run.options, nullptr, &held);
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_TRUE(c->completed) << c->reason_text;
  EXPECT_TRUE(c->brought_up);
  EXPECT_EQ(held.bring_ups, 2);
  EXPECT_NE(c->bring_up_reason.find("the execution stopped: "), std::string::npos)
      << c->bring_up_reason;
  EXPECT_TRUE(held.in_op);
}

TEST(HeldBusTest, ASlaveLeavingOpDuringTheHoldDropsTheBusAndIsBroughtUpAgain) {
  const motion::Cell cell = motion::DefaultCell();
  const motion::Trajectory out = OutOnly(0.4);
  // 50 hold cycles after the first run.
  SimBusRun run = StartWithFaultAfterFirstRun(out, "safeop:4", 50);
  ASSERT_NE(run.sim, nullptr);
  HeldBus held;
  ASSERT_TRUE(Execute(*run.master, out, cell, run.options, nullptr, &held).ok());
  int cycles = 0;
  while (held.in_op && cycles < 200) {
    HoldCycle(*run.master, held, run.options);
    ++cycles;
  }
  EXPECT_FALSE(held.in_op);
  EXPECT_NEAR(cycles, 50, 3);
  EXPECT_NE(held.dropped.find("hold: a slave left OP"), std::string::npos) << held.dropped;
  for (const ecat_sim::DriveStats& d : run.sim->Stats().drives) {
    EXPECT_NE(DecodeStatusword(d.statusword), DriveState::kOperationEnabled);
  }
  absl::StatusOr<ExecutionResult> b =
      Execute(*run.master, StayAt(out.samples.back().q, 0.2), cell, run.options, nullptr, &held);
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_TRUE(b->completed) << b->reason_text;
  EXPECT_TRUE(b->brought_up);
  EXPECT_EQ(held.bring_ups, 2);
  EXPECT_EQ(b->bring_up_reason, held.dropped);
}

}  // namespace
}  // namespace inkcell::ethercat
