// The whole chain: bring-up and CSP motion over LRW, faults firing at their LRW (drive fault,
// stall, SAFE-OP fallback, e-stop, delay), Serve() over the in-memory link (drops, delays,
// stats), initial positions, options and fault-spec validation, the stats JSON.
#include "sim/ecat/slave_chain.h"

#include <chrono>
#include <cmath>
#include <numbers>
#include <thread>

#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "sim/ecat/drive_slave.h"
#include "sim/ecat/io_slave.h"
#include "sim/ecat/test_bus.h"

namespace inkcell::ecat_sim {
namespace {

using testing::BringUp;
using testing::Image;
using testing::Station;
using testing::TestBus;
namespace e = ::inkcell::ethercat;

// Drives a chain in OP cycle by cycle with per-axis controlword/target and the valve.
class Cell {
 public:
  explicit Cell(const SimOptions& o) : o_(o) {
    chain_ = std::move(*SlaveChain::Create(o));
    bus_ = std::make_unique<TestBus>(*chain_);
    img_ = BringUp(*bus_, o.drives, o.io);
    image_.assign(img_.out_bytes + img_.in_bytes, 0);
    cw_.assign(o.drives, 0);
    target_.assign(o.drives, 0);
  }
  // One LRW; returns its WKC.
  int Cycle() {
    for (int a = 0; a < o_.drives; ++a) {
      e::PutU16(image_.data() + img_.DriveOut(a), cw_[a]);
      e::PutU32(image_.data() + img_.DriveOut(a) + 2, static_cast<std::uint32_t>(target_[a]));
    }
    if (o_.io > 0) image_[img_.IoOut(o_.drives)] = valve_ ? 1 : 0;
    testing::Reply r = testing::Lrw(*bus_, image_);
    in_ = r.data;
    return r.wkc;
  }
  std::uint16_t Status(int a) const { return e::GetU16(in_.data() + img_.DriveIn(a)); }
  std::int32_t Actual(int a) const {
    return static_cast<std::int32_t>(e::GetU32(in_.data() + img_.DriveIn(a) + 2));
  }
  std::int32_t FollowingError(int a) const {
    return static_cast<std::int32_t>(e::GetU32(in_.data() + img_.DriveIn(a) + 6));
  }
  std::uint8_t IoIn() const { return in_[img_.IoIn(o_.drives)]; }
  // Target = actual, then shutdown / switch on / enable, as a master does.
  void Enable() {
    Cycle();
    for (int a = 0; a < o_.drives; ++a) target_[a] = Actual(a);
    for (std::uint16_t cw : {0x06, 0x07, 0x0F}) {
      std::fill(cw_.begin(), cw_.end(), cw);
      Cycle();
    }
    Cycle();
    for (int a = 0; a < o_.drives; ++a) {
      ASSERT_EQ(Status(a) & 0x6F, 0x27) << "axis " << a + 1 << " enabled";
    }
  }
  SimOptions o_;
  std::unique_ptr<SlaveChain> chain_;
  std::unique_ptr<TestBus> bus_;
  Image img_;
  std::vector<std::uint8_t> image_, in_;
  std::vector<std::uint16_t> cw_;
  std::vector<std::int32_t> target_;
  bool valve_ = false;
};

SimOptions Defaults() {
  SimOptions o;
  o.noise_counts = 1.0;
  o.seed = 3;
  return o;
}

TEST(SlaveChainTest, CspMotionOverLrwFollowsTheTargets) {
  Cell c(Defaults());
  c.Enable();
  EXPECT_EQ(c.chain_->Stats().enabled_lrw, 0);
  // 1 rad/s on every axis for 200 ms, valve on in the middle.
  const double cpr = c.o_.CountsPerRad();
  std::vector<std::int32_t> start = c.target_;
  for (int k = 1; k <= 200; ++k) {
    for (int a = 0; a < 7; ++a) {
      c.target_[a] = start[a] + static_cast<std::int32_t>(std::lround(k * 0.001 * cpr));
    }
    c.valve_ = k > 50 && k <= 150;
    EXPECT_EQ(c.Cycle(), 24);
  }
  for (int i = 0; i < 20; ++i) c.Cycle();  // settle
  const SimStats s = c.chain_->Stats();
  for (int a = 0; a < 7; ++a) {
    EXPECT_NEAR(c.Actual(a), c.target_[a], 4) << "axis " << a + 1;
    EXPECT_NEAR(s.drives[a].position_rad, 0.2, 1e-4);
    // Discrete lag at 1 rad/s ≈ 1.5 ms of travel ≈ 257 counts (+ noise).
    EXPECT_GT(s.drives[a].max_following_error_counts, 200);
    EXPECT_LT(s.drives[a].max_following_error_counts, 300);
  }
  EXPECT_EQ(s.valve_on_transitions, 1);
  EXPECT_EQ(s.valve_on_cycles, 100);
  EXPECT_FALSE(s.io[0].valve_on);
  EXPECT_EQ(s.lrw_in_op, s.lrw_count);
  for (const SlaveAlStats& sl : s.slaves) EXPECT_EQ(sl.state, e::AlState::kOp);
}

TEST(SlaveChainTest, InitialPositionsAreReportedBeforeEnabling) {
  SimOptions o = Defaults();
  o.noise_counts = 0.0;
  o.initial_position_rad = {1.0, -0.5, 0, 0, 0, 0, 3.0};
  Cell c(o);
  c.Cycle();
  EXPECT_EQ(c.Actual(0), std::lround(1.0 * (1 << 20) / (2 * std::numbers::pi)));
  EXPECT_EQ(c.Actual(1), std::lround(-0.5 * (1 << 20) / (2 * std::numbers::pi)));
  EXPECT_EQ(c.Actual(6), std::lround(3.0 * (1 << 20) / (2 * std::numbers::pi)));
  // In SAFE-OP (before OP) the inputs are already there.
  SlaveChain& chain = *c.chain_;
  EXPECT_EQ(chain.drive(6).od().GetInt(e::obj::kPositionActual, 0), c.Actual(6));
}

TEST(SlaveChainTest, DriveFaultFiresAtItsLrw) {
  SimOptions o = Defaults();
  o.faults = {*ParseFaultSpec("drive-fault:3@5")};
  Cell c(o);
  c.Enable();
  for (int k = 1; k <= 5; ++k) {
    c.Cycle();
    EXPECT_EQ(c.Status(2) & 0x08, 0) << "no fault before LRW 5, at " << k;
  }
  c.Cycle();  // LRW 6 reports what happened in LRW 5's cycle
  EXPECT_EQ(c.Status(2) & 0x4F, 0x08) << "Fault";
  EXPECT_EQ(c.Status(1) & 0x6F, 0x27) << "other axes untouched";
  const SimStats s = c.chain_->Stats();
  ASSERT_EQ(s.faults_fired.size(), 1u);
  EXPECT_EQ(s.faults_fired[0].spec, "drive-fault:3@5");
  EXPECT_EQ(s.faults_fired[0].lrw, 5);
  EXPECT_EQ(s.drives[2].error_code, drive_error::kInjected);
  EXPECT_EQ(c.chain_->drive(2).od().GetInt(e::obj::kErrorCode, 0), drive_error::kInjected);
  // Fault reset (rising edge of bit 7) brings it back to Switch on disabled.
  c.cw_[2] = 0x80;
  c.Cycle();
  c.Cycle();
  EXPECT_EQ(c.Status(2) & 0x4F, 0x40);
}

TEST(SlaveChainTest, StallBuildsFollowingErrorThenFault) {
  SimOptions o = Defaults();
  o.faults = {*ParseFaultSpec("stall:2@10")};
  Cell c(o);
  c.Enable();
  const double step = 0.002 * c.o_.CountsPerRad();  // 2 rad/s
  int fault_at = -1;
  bool bit13 = false;
  for (int k = 1; k <= 300 && fault_at < 0; ++k) {
    for (int a = 0; a < 7; ++a) c.target_[a] += static_cast<std::int32_t>(step);
    c.Cycle();
    bit13 = bit13 || (c.Status(1) & 0x2000);
    if ((c.Status(1) & 0x4F) == 0x08 || (c.Status(1) & 0x4F) == 0x0F) fault_at = k;
  }
  // Window 10000 counts at 333 counts/cycle: ~30 cycles + 10 ms timeout after LRW 10.
  EXPECT_GT(fault_at, 40);
  EXPECT_LT(fault_at, 60);
  EXPECT_TRUE(bit13);
  EXPECT_GT(std::abs(c.FollowingError(1)), 10000);
  EXPECT_EQ(c.chain_->Stats().drives[1].error_code, drive_error::kFollowingError);
}

TEST(SlaveChainTest, SafeOpFallbackDropsWkcAndClosesTheValve) {
  SimOptions o = Defaults();
  o.faults = {*ParseFaultSpec("safeop:8@3")};
  Cell c(o);
  c.Enable();
  c.valve_ = true;
  EXPECT_EQ(c.Cycle(), 24);  // 1
  EXPECT_EQ(c.Cycle(), 24);  // 2
  EXPECT_TRUE(c.chain_->io(0).valve_on());
  EXPECT_EQ(c.Cycle(), 22) << "the I/O slave's outputs no longer count";  // 3
  EXPECT_FALSE(c.chain_->io(0).valve_on());
  EXPECT_EQ(c.IoIn() & kIoValveEchoBit, 0);
  std::uint16_t st = c.bus_->Fprd(Station(7), e::reg::kAlStatus, 2).u16();
  EXPECT_EQ(st, 0x14);
  EXPECT_EQ(c.bus_->Fprd(Station(7), e::reg::kAlStatusCode, 2).u16(), e::al_code::kSmWatchdog);
  const SimStats s = c.chain_->Stats();
  EXPECT_EQ(s.slaves[7].state, e::AlState::kSafeOp);
  EXPECT_TRUE(s.slaves[7].error);
  EXPECT_EQ(s.valve_on_transitions, 1);
}

TEST(SlaveChainTest, SafeOpFallbackOfADriveFaultsIt) {
  SimOptions o = Defaults();
  o.faults = {*ParseFaultSpec("safeop:4@0")};
  Cell c(o);
  c.Enable();
  // Fired in Enable()'s last LRW (LRW 0): the drive in SAFE-OP still counts +1 for its inputs.
  EXPECT_EQ(c.Cycle(), 22);
  c.Cycle();
  EXPECT_EQ(c.Status(3) & 0x4F, 0x08);
  EXPECT_EQ(c.chain_->Stats().drives[3].error_code, drive_error::kCommunication);
}

TEST(SlaveChainTest, EstopSetsTheInputBitAtItsLrw) {
  SimOptions o = Defaults();
  o.faults = {*ParseFaultSpec("estop@2")};
  Cell c(o);
  c.Enable();  // its last LRW is LRW 0
  EXPECT_EQ(c.IoIn() & kIoEstopBit, 0);
  c.Cycle();  // LRW 1
  EXPECT_EQ(c.IoIn() & kIoEstopBit, 0);
  c.Cycle();  // LRW 2
  EXPECT_EQ(c.IoIn() & kIoEstopBit, kIoEstopBit);
  EXPECT_TRUE(c.chain_->Stats().io[0].estop);
}

TEST(SlaveChainTest, FaultsWaitForAllDrivesEnabled) {
  SimOptions o = Defaults();
  o.faults = {*ParseFaultSpec("estop@0")};
  Cell c(o);
  for (int i = 0; i < 50; ++i) c.Cycle();
  EXPECT_EQ(c.chain_->Stats().enabled_lrw, -1);
  EXPECT_TRUE(c.chain_->Stats().faults_fired.empty());
  c.Enable();
  EXPECT_EQ(c.chain_->Stats().faults_fired.size(), 1u);
}

// Serve() over the in-memory link with a real thread: the way the master's tests use it.
struct Served {
  explicit Served(const SimOptions& o) {
    chain = std::move(*SlaveChain::Create(o));
    auto link = e::CreateInMemoryLink();
    master = std::move(link.first);
    sim_end = std::move(link.second);
    thread = std::thread([this] { status = chain->Serve(*sim_end, stop); });
  }
  ~Served() {
    stop = true;
    thread.join();
  }
  // Sends a BRD of the type register; returns its WKC or -1 when no reply within `timeout`.
  int Brd(absl::Duration timeout, std::uint8_t index = 1) {
    e::Frame f;
    e::Datagram& d = f.datagrams.emplace_back();
    d.command = e::Command::kBrd;
    d.index = index;
    d.data.resize(2);
    EXPECT_TRUE(master->Send(*e::EncodeFrame(f)).ok());
    std::array<std::uint8_t, e::kMaxFrameBytes> buf{};
    absl::StatusOr<std::size_t> n = master->Receive(buf, timeout);
    if (!n.ok()) return -1;
    absl::StatusOr<e::Frame> back = e::DecodeFrame(std::span<const std::uint8_t>(buf.data(), *n));
    EXPECT_TRUE(back.ok());
    EXPECT_EQ(back->datagrams[0].index, index);
    return back->datagrams[0].wkc;
  }
  std::unique_ptr<SlaveChain> chain;
  std::unique_ptr<e::FrameTransport> master, sim_end;
  std::atomic<bool> stop{false};
  absl::Status status;
  std::thread thread;
};

TEST(SlaveChainTest, ServeAnswersOverTheInMemoryLink) {
  Served s(Defaults());
  for (int i = 0; i < 20; ++i) EXPECT_EQ(s.Brd(absl::Seconds(1), static_cast<std::uint8_t>(i)), 8);
  // Malformed frames are counted, not answered.
  std::vector<std::uint8_t> junk(60, 0);
  junk[12] = 0x88;
  junk[13] = 0xA4;
  EXPECT_TRUE(s.master->Send(junk).ok());
  std::array<std::uint8_t, e::kMaxFrameBytes> buf{};
  EXPECT_TRUE(absl::IsDeadlineExceeded(s.master->Receive(buf, absl::Milliseconds(50)).status()));
  const SimStats st = s.chain->Stats();  // read while serving
  EXPECT_EQ(st.frames_seen, 21);
  EXPECT_EQ(st.frames_answered, 20);
  EXPECT_EQ(st.frames_malformed, 1);
}

TEST(SlaveChainTest, ServeDropsFramesDeterministically) {
  SimOptions o = Defaults();
  o.drop_rate = 0.3;
  o.seed = 11;
  std::vector<int> pattern[2];
  for (int run = 0; run < 2; ++run) {
    Served s(o);
    for (int i = 0; i < 60; ++i) {
      pattern[run].push_back(s.Brd(absl::Milliseconds(20), static_cast<std::uint8_t>(i)));
    }
    const SimStats st = s.chain->Stats();
    EXPECT_EQ(st.frames_seen, 60);
    EXPECT_EQ(st.frames_dropped + st.frames_answered, 60);
    EXPECT_GT(st.frames_dropped, 8);
    EXPECT_LT(st.frames_dropped, 28);
  }
  EXPECT_EQ(pattern[0], pattern[1]) << "same seed, same drops";
}

TEST(SlaveChainTest, DelayFaultDelaysEveryReplyFromItsLrw) {
  SimOptions o = Defaults();
  o.drives = 0;
  o.faults = {*ParseFaultSpec("delay:30@0")};
  Served s(o);
  auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(s.Brd(absl::Seconds(1)), 1);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(25));
  // One LRW (no drives: the fault clock starts at once) fires the delay.
  e::Frame f;
  e::Datagram& d = f.datagrams.emplace_back();
  d.command = e::Command::kLrw;
  d.address = testing::kLogicalBase;
  d.data.resize(2);
  ASSERT_TRUE(s.master->Send(*e::EncodeFrame(f)).ok());
  std::array<std::uint8_t, e::kMaxFrameBytes> buf{};
  ASSERT_TRUE(s.master->Receive(buf, absl::Seconds(1)).ok());
  t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(s.Brd(absl::Seconds(1), 2), 1);
  EXPECT_GE(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(30));
  EXPECT_EQ(s.Brd(absl::Milliseconds(10), 3), -1) << "later than a 10 ms deadline";
  EXPECT_EQ(s.chain->Stats().faults_fired.size(), 1u);
}

TEST(SlaveChainTest, ServeReturnsUnavailableWhenTheLinkCloses) {
  Served s(Defaults());
  s.master.reset();
  s.thread.join();
  EXPECT_TRUE(absl::IsUnavailable(s.status)) << s.status;
  s.thread = std::thread([] {});
}

TEST(SimOptionsTest, FaultSpecsParseAndValidate) {
  EXPECT_EQ(ParseFaultSpec("stall:3@200")->ToString(), "stall:3@200");
  EXPECT_EQ(ParseFaultSpec("estop@7")->kind, FaultKind::kEstop);
  EXPECT_EQ(ParseFaultSpec("delay:5@0")->target, 5);
  EXPECT_EQ(ParseFaultSpec("safeop:8@1")->kind, FaultKind::kSafeOp);
  for (const char* bad : {"stall:3", "stall@3", "jam:1@2", "stall:x@1", "stall:1@-2", "estop"}) {
    EXPECT_TRUE(absl::IsInvalidArgument(ParseFaultSpec(bad).status())) << bad;
  }
  SimOptions o;
  EXPECT_TRUE(o.Validate().ok());
  o.faults = {*ParseFaultSpec("stall:8@1")};
  EXPECT_TRUE(absl::IsInvalidArgument(o.Validate())) << "axis 8 of 7";
  o.faults = {*ParseFaultSpec("safeop:8@1")};
  EXPECT_TRUE(o.Validate().ok()) << "slave 8 = the I/O slave";
  o.io = 0;
  o.faults = {*ParseFaultSpec("estop@1")};
  EXPECT_TRUE(absl::IsInvalidArgument(o.Validate()));
  o = SimOptions();
  o.initial_position_rad = {0, 0};
  EXPECT_TRUE(absl::IsInvalidArgument(o.Validate()));
  o = SimOptions();
  o.drop_rate = 1.0;
  EXPECT_TRUE(absl::IsInvalidArgument(o.Validate()));
  o = SimOptions();
  o.drives = 0;
  o.io = 0;
  EXPECT_TRUE(absl::IsInvalidArgument(o.Validate()));
  EXPECT_FALSE(SlaveChain::Create(o).ok());
  EXPECT_EQ(*ParsePositionList("0.5,-1,2"), (std::vector<double>{0.5, -1, 2}));
  EXPECT_FALSE(ParsePositionList("0.5,,2").ok());
}

TEST(SimStatsTest, JsonCarriesWhatTestsAssert) {
  Cell c(Defaults());
  c.Enable();
  c.valve_ = true;
  c.Cycle();
  c.valve_ = false;
  c.Cycle();
  const nlohmann::json j = nlohmann::json::parse(StatsToJson(c.chain_->Stats(), 1 << 20));
  EXPECT_EQ(j["drives"].size(), 7u);
  EXPECT_EQ(j["valve_on_transitions"], 1);
  EXPECT_EQ(j["valve_on_cycles"], 1);
  EXPECT_EQ(j["valve_on"], false);
  EXPECT_EQ(j["slaves"][7]["al_state"], "OP");
  EXPECT_EQ(j["drives"][0]["state"], "Operation enabled");
  EXPECT_TRUE(j.contains("max_following_error_rad"));
  EXPECT_TRUE(j["faults_fired"].is_array());
}

}  // namespace
}  // namespace inkcell::ecat_sim
