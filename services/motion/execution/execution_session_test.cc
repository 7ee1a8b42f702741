#include "services/motion/execution/execution_session.h"

#include <unistd.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "common/file_util.h"
#include "common/test_util.h"
#include "common/tmpfs_test_util.h"
#include "gtest/gtest.h"
#include "services/motion/core/cell.h"
#include "services/motion/execution/feedback.h"
#include "sim/ecat/bump_trajectory.h"
#include "sim/ecat/execution_simulator.h"

namespace inkcell::motion_exec {
namespace {

namespace fs = std::filesystem;

class ExecutionSessionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("inkcell_session_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    absl::StatusOr<std::unique_ptr<OperationLedger>> l = OperationLedger::Open({dir_.string()});
    ASSERT_TRUE(l.ok()) << l.status();
    ledger_ = *std::move(l);
  }
  void TearDown() override { fs::remove_all(dir_); }
  // Paced: a client must reach the execution while it runs.
  void OpenBus(bool paced) {
    absl::StatusOr<std::unique_ptr<ExecutionBus>> b = ExecutionBus::Open(
        {.spec = "sim", .sim_paced = paced, .simulator = &ecat_sim::ExecutionSimulator()});
    ASSERT_TRUE(b.ok()) << b.status();
    bus_ = *std::move(b);
    SessionOptions o;
    o.progress_period_s = 0.05;
    ASSERT_TRUE(o.Validate().ok());
    session_ = std::make_unique<ExecutionSession>(*bus_, cell_, o, ledger_.get());
  }
  motion::Cell cell_ = motion::DefaultCell();
  fs::path dir_;
  std::unique_ptr<OperationLedger> ledger_;
  std::unique_ptr<ExecutionBus> bus_;
  std::unique_ptr<ExecutionSession> session_;
};

TEST_F(ExecutionSessionTest, RunsToTheEndRecordsItAndNeverRunsTheOperationTwice) {
  OpenBus(false);
  absl::StatusOr<ExecutionOutcome> out =
      session_->Run({.operation_id = "op-1", .trajectory_id = "T-bump", .move_to_start = true},
                    ecat_sim::BumpTrajectory(0.6), nullptr, nullptr);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_TRUE(out->result.completed) << out->result.reason_text;
  EXPECT_EQ(out->stop_reason, "");
  ASSERT_FALSE(out->feedback_csv_path.empty());
  EXPECT_TRUE(fs::is_regular_file(out->feedback_csv_path));
  EXPECT_TRUE(session_->state().operational);
  EXPECT_EQ(session_->state().expected_wkc, 24u);

  absl::StatusOr<ExecutionOutcome> again =
      session_->Run({.operation_id = "op-1", .trajectory_id = "T-bump", .move_to_start = true},
                    ecat_sim::BumpTrajectory(0.6), nullptr, nullptr);
  EXPECT_EQ(again.status().code(), absl::StatusCode::kAlreadyExists) << again.status();
  // A dry run is not recorded: the same id may be used for it any number of times.
  for (int i = 0; i < 2; ++i) {
    absl::StatusOr<ExecutionOutcome> dry =
        session_->Run({.operation_id = "op-dry", .dry_run = true, .move_to_start = true},
                      ecat_sim::BumpTrajectory(0.6), nullptr, nullptr);
    ASSERT_TRUE(dry.ok()) << dry.status();
    EXPECT_TRUE(dry->result.dry_run);
    EXPECT_EQ(dry->feedback_csv_path, "");
  }
}

TEST_F(ExecutionSessionTest, RefusedBeforeAnythingMovesIsRecordedAsRefused) {
  OpenBus(false);
  motion::Trajectory far = ecat_sim::BumpTrajectory(0.6);
  for (motion::TrajectorySample& s : far.samples) s.q[0] += 0.5;  // start 0.5 rad away
  absl::StatusOr<ExecutionOutcome> out =
      session_->Run({.operation_id = "op-far", .trajectory_id = "T-far"}, far, nullptr, nullptr);
  EXPECT_EQ(out.status().code(), absl::StatusCode::kFailedPrecondition) << out.status();
  absl::StatusOr<ExecutionOutcome> again =
      session_->Run({.operation_id = "op-far", .trajectory_id = "T-far", .move_to_start = true},
                    far, nullptr, nullptr);
  EXPECT_EQ(again.status().code(), absl::StatusCode::kAlreadyExists);
  EXPECT_NE(again.status().message().find("already ran (refused)"), absl::string_view::npos)
      << again.status();
  EXPECT_FALSE(session_->busy());
}

TEST_F(ExecutionSessionTest, OneAtATimeWithProgressAndStop) {
  OpenBus(true);
  std::atomic<int> progress{0};
  absl::StatusOr<ExecutionOutcome> first;
  std::thread t([&] {
    first =
        session_->Run({.operation_id = "op-long", .trajectory_id = "T-long", .move_to_start = true},
                      ecat_sim::BumpTrajectory(8.0), nullptr, [&](const ExecutionProgress& p) {
                        if (p.phase == 2 && p.duration_s > 7.9) ++progress;
                      });
  });
  while (progress.load() < 2) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_TRUE(session_->busy());
  absl::StatusOr<ExecutionOutcome> second =
      session_->Run({.operation_id = "op-other", .trajectory_id = "T-short"},
                    ecat_sim::BumpTrajectory(0.6), nullptr, nullptr);
  EXPECT_EQ(second.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(second.status().message(), "another execution is running; wait or Stop it");
  EXPECT_TRUE(session_->Stop("operator pressed stop"));
  t.join();
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_FALSE(first->result.completed);
  EXPECT_EQ(first->stop_reason.rfind("operator pressed stop (", 0), 0u) << first->stop_reason;
  EXPECT_FALSE(session_->Stop("nothing runs"));
  EXPECT_FALSE(session_->state().operational);
  // The refused second one used nothing: its id is still free.
  absl::StatusOr<ExecutionOutcome> after =
      session_->Run({.operation_id = "op-other", .trajectory_id = "T-short", .move_to_start = true},
                    ecat_sim::BumpTrajectory(0.6), nullptr, nullptr);
  ASSERT_TRUE(after.ok()) << after.status();
  EXPECT_TRUE(after->result.completed) << after->result.reason_text;
}

// A run whose caller has asked it to stop (a client gone away) is waited for: the next run
// starts once it has stopped instead of being refused.
TEST_F(ExecutionSessionTest, ARunThatIsStoppingIsWaitedFor) {
  OpenBus(true);
  ethercat::ExecutionControl control;
  std::atomic<int> progress{0};
  absl::StatusOr<ExecutionOutcome> first;
  std::thread t([&] {
    first =
        session_->Run({.operation_id = "op-gone", .trajectory_id = "T-long", .move_to_start = true},
                      ecat_sim::BumpTrajectory(8.0), &control, [&](const ExecutionProgress& p) {
                        if (p.phase == 2 && p.duration_s > 7.9) ++progress;
                      });
  });
  while (progress.load() < 2) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  control.stop = true;  // as the motion service does when the client's call is cancelled
  absl::StatusOr<ExecutionOutcome> next =
      session_->Run({.operation_id = "op-next", .trajectory_id = "T-short", .move_to_start = true},
                    ecat_sim::BumpTrajectory(0.6), nullptr, nullptr);
  t.join();
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_FALSE(first->result.completed);
  ASSERT_TRUE(next.ok()) << next.status();
  EXPECT_TRUE(next->result.completed) << next->result.reason_text;
  EXPECT_FALSE(session_->busy());
}

TEST_F(ExecutionSessionTest, TheCallersControlStopsItsOwnRun) {
  OpenBus(true);
  ethercat::ExecutionControl control;
  absl::StatusOr<ExecutionOutcome> out =
      session_->Run({.operation_id = "op-c", .trajectory_id = "T-long", .move_to_start = true},
                    ecat_sim::BumpTrajectory(8.0), &control, [&](const ExecutionProgress& p) {
                      if (p.phase == 2) control.stop = true;
                    });
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_FALSE(out->result.completed);
  EXPECT_EQ(out->result.reason, ethercat::StopReason::kClientStop);
}

// The feedback's space is taken before anything moves: on a disk that cannot hold it the run is
// refused with RESOURCE_EXHAUSTED naming the directory, recorded as refused, and nothing is left
// in the execution's directory; with the space back a new operation runs and records it.
TEST(ExecutionSessionDiskTest, RefusesToRunWhenTheFeedbackCannotBeRecorded) {
  test::SmallTmpfs tmp(16 << 20);
  if (!tmp.mounted()) GTEST_SKIP() << tmp.why_not();
  absl::StatusOr<std::unique_ptr<OperationLedger>> ledger = OperationLedger::Open({tmp.path()});
  ASSERT_TRUE(ledger.ok()) << ledger.status();
  absl::StatusOr<std::unique_ptr<ExecutionBus>> bus =
      ExecutionBus::Open({.spec = "sim", .simulator = &ecat_sim::ExecutionSimulator()});
  ASSERT_TRUE(bus.ok()) << bus.status();
  const motion::Cell cell = motion::DefaultCell();
  ExecutionSession session(**bus, cell, SessionOptions{}, ledger->get());
  tmp.Fill(1 << 20);  // a 0.6 s run with a move to the start reserves ≈ 8 MB
  absl::StatusOr<ExecutionOutcome> out =
      session.Run({.operation_id = "op-full", .trajectory_id = "T-bump", .move_to_start = true},
                  ecat_sim::BumpTrajectory(0.6), nullptr, nullptr);
  ASSERT_EQ(out.status().code(), absl::StatusCode::kResourceExhausted) << out.status();
  EXPECT_TRUE(test::Contains(out.status().message(), "feedback cannot be recorded, nothing moved"))
      << out.status();
  EXPECT_TRUE(test::Contains(out.status().message(), tmp.path() + "/executions/")) << out.status();
  EXPECT_FALSE(session.busy());
  for (const auto& e : fs::recursive_directory_iterator(tmp.path() + "/executions")) {
    EXPECT_FALSE(e.is_regular_file()) << e.path();  // no reservation or partial record left
  }
  absl::StatusOr<ExecutionOutcome> again =
      session.Run({.operation_id = "op-full", .trajectory_id = "T-bump", .move_to_start = true},
                  ecat_sim::BumpTrajectory(0.6), nullptr, nullptr);
  EXPECT_TRUE(test::Contains(again.status().message(), "already ran (refused)")) << again.status();

  tmp.Unfill();
  absl::StatusOr<ExecutionOutcome> ok =
      session.Run({.operation_id = "op-room", .trajectory_id = "T-bump", .move_to_start = true},
                  ecat_sim::BumpTrajectory(0.6), nullptr, nullptr);
  ASSERT_TRUE(ok.ok()) << ok.status();
  EXPECT_TRUE(ok->result.completed);
  absl::StatusOr<FeedbackRecord> fb = ReadFeedbackCsv(ok->feedback_csv_path);
  ASSERT_TRUE(fb.ok()) << fb.status();
  EXPECT_EQ(fb->rows.size(), ok->result.feedback.size());
  // The reservation was cut to the record's length.
  EXPECT_EQ(fs::file_size(ok->feedback_csv_path), FeedbackCsvText(ok->result).size());
  EXPECT_LT(FeedbackCsvText(ok->result).size(), FeedbackCsvBytesBound(ok->result.feedback.size()));
}

TEST(SessionOptions, Validate) {
  EXPECT_TRUE(SessionOptions().Validate().ok());
  SessionOptions o;
  o.cycle_ms = 0;
  EXPECT_NE(o.Validate().message().find("cycle_ms"), absl::string_view::npos);
  o = {};
  o.progress_period_s = 0;
  EXPECT_NE(o.Validate().message().find("progress_period_s"), absl::string_view::npos);
  o = {};
  o.tolerance.reply_timeout_cycles = -1;
  EXPECT_NE(o.Validate().message().find("reply_timeout_cycles"), absl::string_view::npos);
  o = {};
  o.rt_priority = 100;
  EXPECT_NE(o.Validate().message().find("rt_priority"), absl::string_view::npos);
}

TEST_F(ExecutionSessionTest, KeepsTheBusInOpAcrossExecutions) {
  OpenBus(false);
  std::vector<std::string> events;
  SessionOptions o;
  o.on_bus_event = [&](const std::string& e) { events.push_back(e); };
  session_ = std::make_unique<ExecutionSession>(*bus_, cell_, o, ledger_.get());
  for (int i = 0; i < 2; ++i) {
    absl::StatusOr<ExecutionOutcome> out =
        session_->Run({.operation_id = "op-" + std::to_string(i),
                       .trajectory_id = "T-bump",
                       .move_to_start = true},
                      ecat_sim::BumpTrajectory(0.6), nullptr, nullptr);
    ASSERT_TRUE(out.ok()) << out.status();
    EXPECT_TRUE(out->result.completed) << out->result.reason_text;
    EXPECT_EQ(out->result.brought_up, i == 0);
    EXPECT_TRUE(out->result.holding);
    const BusState st = session_->state();
    EXPECT_TRUE(st.holding);
    EXPECT_EQ(st.bring_ups, 1);
  }
  EXPECT_TRUE(events.empty());
  // Between and after the runs the drives are enabled at the trajectory's end (q = 0).
  for (const SimDriveState& d : bus_->SimDrives()) EXPECT_EQ(d.statusword & 0x6F, 0x27);
  // The session's end disables them.
  session_.reset();
  for (const SimDriveState& d : bus_->SimDrives()) EXPECT_NE(d.statusword & 0x6F, 0x27);
}

}  // namespace
}  // namespace inkcell::motion_exec
