// The reason text of a stopped run, one case per StopReason, against a bus that answers the few
// diagnostic reads (0x603F, AL states) as the test says: slave and axis named, the evidence
// formatted, the unconfirmed quick stop appended.
#include "services/motion/ethercat/stop_text.h"

#include <map>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "gtest/gtest.h"
#include "services/motion/core/cell.h"
#include "services/motion/ethercat/executor_bus_config.h"
#include "services/motion/ethercat/registers.h"

namespace inkcell::ethercat {
namespace {

// Answers SdoUpload with `error_code` (or `sdo_error`), ReadState from `states` (OP otherwise);
// everything a stop text does not read fails the test.
class DiagnosticsBus : public EthercatBus {
 public:
  absl::StatusOr<std::vector<SlaveInfo>> Scan() override { return Unexpected("Scan"); }
  const std::vector<SlaveInfo>& slaves() const override { return slaves_; }
  absl::Status SdoDownload(int, std::uint16_t, std::uint8_t, std::span<const std::uint8_t>,
                           bool) override {
    return Unexpected("SdoDownload");
  }
  absl::StatusOr<std::vector<std::uint8_t>> SdoUpload(int slave, std::uint16_t index,
                                                      std::uint8_t subindex) override {
    uploads.push_back({slave, index, subindex});
    if (!sdo_error.ok()) return sdo_error;
    return error_code;
  }
  absl::StatusOr<ProcessImageLayout> ConfigureProcessImage(
      std::span<const SlaveProcessData>) override {
    return Unexpected("ConfigureProcessImage");
  }
  absl::Status ConfigureSync0(int, const DcSyncSettings&) override {
    return Unexpected("ConfigureSync0");
  }
  absl::Status RequestState(int, AlState, bool) override { return Unexpected("RequestState"); }
  absl::StatusOr<SlaveState> ReadState(int slave) override {
    ++state_reads;
    auto it = states.find(slave);
    return it != states.end() ? it->second : SlaveState{AlState::kOp, false, 0};
  }
  absl::StatusOr<CycleResult> Exchange(std::span<const std::uint8_t>,
                                       std::span<std::uint8_t>) override {
    return Unexpected("Exchange");
  }
  std::uint16_t ExpectedWkc() const override { return 24; }
  void SetCycleTimeout(absl::Duration) override { ADD_FAILURE() << "SetCycleTimeout"; }
  std::string StatsText() const override { return "frames 900, replies 890, timeouts 10"; }

  struct Upload {
    int slave;
    std::uint16_t index;
    std::uint8_t subindex;
  };
  std::vector<Upload> uploads;
  std::vector<std::uint8_t> error_code = {0x10, 0x23};  // 0x2310, little-endian
  absl::Status sdo_error;
  std::map<int, SlaveState> states;
  int state_reads = 0;

 private:
  static absl::Status Unexpected(const char* what) {
    ADD_FAILURE() << "a stop text does not call " << what;
    return absl::InternalError(what);
  }
  std::vector<SlaveInfo> slaves_;
};

// The cell's chain as a bring-up finds it: 7 drives and the I/O slave at stations 0x1001...
std::vector<SlaveInfo> Chain(int n = 8) {
  std::vector<SlaveInfo> s(n);
  for (int i = 0; i < n; ++i) {
    s[i].position = i;
    s[i].station = static_cast<std::uint16_t>(0x1001 + i);
  }
  return s;
}

class StopTextTest : public ::testing::Test {
 protected:
  std::string Text(const StopEvent& e, bool confirmed = true) {
    return StopText(bus_, e, confirmed, Chain(), MakeBusConfig(motion::DefaultCell(), opt_), opt_);
  }
  static StopEvent Event(StopReason reason, int axis = -1, std::int64_t value = 0) {
    StopEvent e;
    e.reason = reason;
    e.axis = axis;
    e.value = value;
    return e;
  }
  DiagnosticsBus bus_;
  ExecutorOptions opt_;
};

TEST_F(StopTextTest, ACompletedRunHasNoText) {
  EXPECT_EQ(Text(Event(StopReason::kNone), /*confirmed=*/false), "");
}

TEST_F(StopTextTest, FixedTexts) {
  EXPECT_EQ(Text(Event(StopReason::kClientStop)), "stop requested by the client");
  EXPECT_EQ(Text(Event(StopReason::kEstop)), "e-stop input pressed (slave 8 (0x1008) input bit 0)");
}

// A cell file's bus section: the axes in reverse order, the e-stop on bit 5 of slave 9.
TEST_F(StopTextTest, ABusSectionNamesItsOwnSlavesAndBits) {
  motion::Cell cell = motion::DefaultCell();
  for (int p = 0; p < 7; ++p) {
    motion::BusSlave b;
    b.axis = 7 - p;
    cell.bus.push_back(b);
  }
  motion::BusSlave valve;
  valve.role = motion::BusSlave::Role::kValveIo;
  valve.estop_bit = -1;
  cell.bus.push_back(valve);
  motion::BusSlave estop;
  estop.role = motion::BusSlave::Role::kEstopInput;
  estop.estop_bit = 5;
  cell.bus.push_back(estop);
  const BusConfig cfg = MakeBusConfig(cell, opt_);
  EXPECT_EQ(StopText(bus_, Event(StopReason::kEstop), true, Chain(9), cfg, opt_),
            "e-stop input pressed (slave 9 (0x1009) input bit 5)");
  EXPECT_EQ(StopText(bus_, Event(StopReason::kFollowingError, 1, 6000), true, Chain(9), cfg, opt_)
                .substr(0, 41),
            "following error on q2 (slave 6 (0x1006)):");
}

TEST_F(StopTextTest, AnUnconfirmedQuickStopIsSaid) {
  EXPECT_EQ(Text(Event(StopReason::kClientStop), /*confirmed=*/false),
            "stop requested by the client; quick stop NOT confirmed within 10 cycles (the "
            "slaves' SM watchdog stops the outputs)");
  opt_.quick_stop_budget_cycles = 3;
  EXPECT_NE(Text(Event(StopReason::kEstop), false).find("within 3 cycles"), std::string::npos);
}

TEST_F(StopTextTest, FollowingErrorNamesTheAxisCountsRadAndWindow) {
  // 6000 counts at 2^20 counts per turn = 0.035953 rad; window round(0.03 rad) = 5007 counts.
  EXPECT_EQ(Text(Event(StopReason::kFollowingError, 1, 6000)),
            "following error on q2 (slave 2 (0x1002)): 6000 counts (0.03595 rad), window 5007 "
            "counts for 10 ms");
  EXPECT_EQ(Text(Event(StopReason::kFollowingError, 0, -6000)).substr(0, 48),
            "following error on q1 (slave 1 (0x1001)): -6000 ");
}

TEST_F(StopTextTest, DriveFaultReadsTheErrorCodeOfThatDrive) {
  const std::string t = Text(Event(StopReason::kDriveFault, 2, 0x0008));
  EXPECT_EQ(t.rfind("drive q3 (slave 3 (0x1003)) left Operation enabled: statusword 0x0008 (", 0),
            0u)
      << t;
  EXPECT_NE(t.find("fault"), std::string::npos) << t;
  EXPECT_TRUE(absl::EndsWith(t, "), error code 0x603F = 0x2310")) << t;
  ASSERT_EQ(bus_.uploads.size(), 1u);
  EXPECT_EQ(bus_.uploads[0].slave, 2);
  EXPECT_EQ(bus_.uploads[0].index, 0x603F);
  EXPECT_EQ(bus_.uploads[0].subindex, 0);
}

TEST_F(StopTextTest, DriveFaultWithAnUnreadableErrorCode) {
  bus_.sdo_error = absl::DeadlineExceededError("no mailbox answer");
  const std::string t = Text(Event(StopReason::kDriveFault, 0, 0x0237));
  EXPECT_NE(t.find(", error code unreadable: no mailbox answer"), std::string::npos) << t;
  bus_.sdo_error = absl::OkStatus();
  bus_.error_code = {0x10};  // too short for a U16
  EXPECT_NE(Text(Event(StopReason::kDriveFault, 0, 0x0237)).find("error code unreadable"),
            std::string::npos);
}

TEST_F(StopTextTest, DrivesThatNeverEnabledSaySoWithoutReadingTheBus) {
  StopEvent e = Event(StopReason::kDriveFault);
  e.enable_failed = true;
  EXPECT_EQ(Text(e), "drives did not reach Operation enabled within 1000 cycles");
  EXPECT_TRUE(bus_.uploads.empty());
}

TEST_F(StopTextTest, SlaveLeftOpNamesTheFirstSlaveNotInOp) {
  bus_.states[4] = SlaveState{AlState::kSafeOp, true, al_code::kSmWatchdog};
  bus_.states[6] = SlaveState{AlState::kInit, false, 0};
  const std::string t = Text(Event(StopReason::kSlaveLeftOp, -1, 0x0014));
  EXPECT_EQ(t.rfind("slave 5 (0x1005) left OP: now SAFE-OP with error, AL status code 0x001b ", 0),
            0u)
      << t;
  EXPECT_EQ(bus_.state_reads, 5);  // stops at the first one
}

TEST_F(StopTextTest, SlaveLeftOpWhenEverySlaveReadsOpAgain) {
  EXPECT_EQ(Text(Event(StopReason::kSlaveLeftOp, -1, 0x0014)),
            "a slave left OP (AL status OR 0x0014)");
  EXPECT_EQ(bus_.state_reads, 8);
}

TEST_F(StopTextTest, BusEvidence) {
  EXPECT_EQ(Text(Event(StopReason::kWkcError, -1, 20)), "working counter 20, expected 24");
  EXPECT_EQ(Text(Event(StopReason::kLostFrame)),
            "cyclic frame lost or late (no reply within 0.9 cycle); frames 900, replies 890, "
            "timeouts 10");
  EXPECT_EQ(Text(Event(StopReason::kCycleOverrun, -1, 60'000'000)),
            "cycle thread woke 60.0 ms late (limit 50.0 cycles)");
  StopEvent link = Event(StopReason::kLinkError);
  link.link_error = absl::UnavailableError("sendto: network is down");
  EXPECT_EQ(Text(link), "link error: sendto: network is down");
}

}  // namespace
}  // namespace inkcell::ethercat
