#include "services/motion/execution/execution_bus.h"

#include "gtest/gtest.h"
#include "sim/ecat/execution_simulator.h"

namespace inkcell::motion_exec {
namespace {

const Simulator* const kSim = &ecat_sim::ExecutionSimulator();

TEST(ParseBusSpec, RawWithAnInterfaceAndSim) {
  absl::StatusOr<BusSpec> raw = ParseBusSpec("raw:eth0");
  ASSERT_TRUE(raw.ok()) << raw.status();
  EXPECT_EQ(raw->kind, BusSpec::Kind::kRaw);
  EXPECT_EQ(raw->interface, "eth0");
  absl::StatusOr<BusSpec> sim = ParseBusSpec("sim");
  ASSERT_TRUE(sim.ok()) << sim.status();
  EXPECT_EQ(sim->kind, BusSpec::Kind::kSim);
  EXPECT_EQ(sim->interface, "");
}

TEST(ParseBusSpec, AnythingElseIsInvalidArgumentNamingTheFlagAndTheValue) {
  struct Case {
    const char* text;
    const char* says;
  };
  for (const Case& c : {Case{"", "is empty"}, Case{"raw:", "names no network interface"},
                        Case{"foo", "'foo' is not a bus"}, Case{"raw", "'raw' is not a bus"},
                        Case{"in-memory", "is not a bus"}, Case{"SIM", "is not a bus"},
                        Case{"raw:a/b", "not allowed"}, Case{"raw:eth 0", "not allowed"},
                        Case{"raw:abcdefghijklmnop", "longer than 15"}}) {
    absl::StatusOr<BusSpec> s = ParseBusSpec(c.text);
    ASSERT_FALSE(s.ok()) << c.text;
    EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument) << c.text;
    EXPECT_NE(s.status().message().find("--bus"), absl::string_view::npos) << s.status();
    EXPECT_NE(s.status().message().find(c.says), absl::string_view::npos) << s.status();
    EXPECT_NE(s.status().message().find("'raw:IFNAME' or 'sim'"), absl::string_view::npos)
        << s.status();
  }
}

TEST(TolerancePolicy, DefaultsAreARealCellsAndBadValuesNameTheField) {
  const TolerancePolicy p;
  EXPECT_TRUE(p.Validate().ok());
  EXPECT_EQ(p.reply_timeout_cycles, 0.9);
  EXPECT_EQ(p.overrun_stop_cycles, 50);
  EXPECT_EQ(p.wkc_error_tolerance, 0);
  ethercat::ExecutorOptions o;
  o.reply_timeout_cycles = 7;
  TolerancePolicy{2, 80, 25}.ApplyTo(&o);
  EXPECT_EQ(o.reply_timeout_cycles, 2);
  EXPECT_EQ(o.overrun_stop_cycles, 80);
  EXPECT_EQ(o.wkc_error_tolerance, 25);
  EXPECT_TRUE(o.Validate().ok());
  auto field = [](TolerancePolicy t) { return std::string(t.Validate().message()); };
  EXPECT_NE(field({0, 50, 0}).find("reply_timeout_cycles"), std::string::npos);
  EXPECT_NE(field({60, 50, 0}).find("reply_timeout_cycles"), std::string::npos);
  EXPECT_NE(field({0.9, 0.5, 0}).find("overrun_stop_cycles"), std::string::npos);
  EXPECT_NE(field({0.9, 50, -1}).find("wkc_error_tolerance"), std::string::npos);
  EXPECT_NE(field({0.9, 50, 101}).find("wkc_error_tolerance"), std::string::npos);
}

TEST(BusOptions, SimulatorOptionsOnlyWithTheSimulator) {
  EXPECT_TRUE(
      (BusOptions{.spec = "sim", .sim_faults = "estop@500", .simulator = kSim}).Validate().ok());
  EXPECT_EQ((BusOptions{.spec = "raw:eth0", .sim_faults = "estop@500"}).Validate().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ((BusOptions{.spec = "raw:eth0", .sim_paced = true}).Validate().code(),
            absl::StatusCode::kInvalidArgument);
  const absl::Status bad =
      (BusOptions{.spec = "sim", .sim_faults = "nonsense", .simulator = kSim}).Validate();
  EXPECT_EQ(bad.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.message().find("sim_faults"), absl::string_view::npos) << bad;
  EXPECT_EQ((BusOptions{}).Validate().code(), absl::StatusCode::kInvalidArgument);  // no bus
}

TEST(ExecutionBus, SimRunsOnVirtualTimeAndRawNeedsAnInterfaceThatExists) {
  absl::StatusOr<std::unique_ptr<ExecutionBus>> sim =
      ExecutionBus::Open({.spec = "sim", .simulator = kSim});
  ASSERT_TRUE(sim.ok()) << sim.status();
  EXPECT_TRUE((*sim)->simulated());
  EXPECT_EQ((*sim)->name(), "in-memory");
  ASSERT_NE((*sim)->clock(), nullptr);
  ethercat::ExecutorOptions o;
  o.rt_priority = 60;
  (*sim)->ApplyTo(&o);
  EXPECT_EQ(o.clock, (*sim)->clock());
  EXPECT_EQ(o.rt_priority, 0);  // a cycle on virtual time never sleeps: no SCHED_FIFO
  EXPECT_EQ((*sim)->SimDrives().size(), 7u);

  absl::StatusOr<std::unique_ptr<ExecutionBus>> raw =
      ExecutionBus::Open({.spec = "raw:inkcell-none0"});
  ASSERT_FALSE(raw.ok());
  EXPECT_NE(raw.status().code(), absl::StatusCode::kOk);
  EXPECT_EQ(ExecutionBus::Open({.spec = ""}).status().code(), absl::StatusCode::kInvalidArgument);
  // A program without a simulator says so instead of opening something else.
  const absl::Status none = ExecutionBus::Open({.spec = "sim"}).status();
  EXPECT_EQ(none.code(), absl::StatusCode::kFailedPrecondition) << none;
  EXPECT_NE(none.message().find("no slave simulator"), absl::string_view::npos) << none;
}

}  // namespace
}  // namespace inkcell::motion_exec
