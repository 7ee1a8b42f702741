#include "services/motion/execution/operation_ledger.h"

#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <thread>
#include <vector>

#include "common/file_util.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"

namespace inkcell::motion_exec {
namespace {

namespace fs = std::filesystem;

class OperationLedgerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("inkcell_ledger_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::unique_ptr<OperationLedger> Open() {
    absl::StatusOr<std::unique_ptr<OperationLedger>> l = OperationLedger::Open({dir_.string()});
    EXPECT_TRUE(l.ok()) << l.status();
    return l.ok() ? *std::move(l) : nullptr;
  }
  nlohmann::json Record(const OperationLedger::Entry& e) {
    absl::StatusOr<std::string> text = ReadFileToString(e.record_path);
    EXPECT_TRUE(text.ok()) << text.status();
    return nlohmann::json::parse(text.ok() ? *text : "{}");
  }
  fs::path dir_;
};

TEST_F(OperationLedgerTest, NeverTheSameOperationTwiceAlsoAfterReopening) {
  std::unique_ptr<OperationLedger> ledger = Open();
  ASSERT_NE(ledger, nullptr);
  absl::StatusOr<OperationLedger::Entry> e = ledger->Begin("op-17", "T-1");
  ASSERT_TRUE(e.ok()) << e.status();
  EXPECT_EQ(Record(*e)["state"], "started");  // durable before anything moves
  EXPECT_TRUE(fs::is_directory(fs::path(e->feedback_csv_path).parent_path()));

  absl::StatusOr<OperationLedger::Entry> again = ledger->Begin("op-17", "T-2");
  EXPECT_EQ(again.status().code(), absl::StatusCode::kAlreadyExists);
  EXPECT_NE(again.status().message().find("already ran (started)"), absl::string_view::npos)
      << again.status();

  ASSERT_TRUE(ledger->Finish(*e, "completed", "", e->feedback_csv_path).ok());
  EXPECT_EQ(Record(*e)["state"], "completed");
  EXPECT_EQ(Record(*e)["trajectory_id"], "T-1");

  // A restart: a new ledger over the same directory still knows it.
  ledger.reset();
  std::unique_ptr<OperationLedger> reopened = Open();
  ASSERT_NE(reopened, nullptr);
  absl::StatusOr<OperationLedger::Entry> after = reopened->Begin("op-17", "T-1");
  EXPECT_EQ(after.status().code(), absl::StatusCode::kAlreadyExists);
  EXPECT_NE(after.status().message().find("already ran (completed)"), absl::string_view::npos)
      << after.status();
  // Other ids are free, and a refused one stays used.
  absl::StatusOr<OperationLedger::Entry> other = reopened->Begin("op-18", "T-1");
  ASSERT_TRUE(other.ok()) << other.status();
  ASSERT_TRUE(reopened->Finish(*other, "refused", "start too far").ok());
  EXPECT_EQ(reopened->Begin("op-18", "T-1").status().code(), absl::StatusCode::kAlreadyExists);
  // No temporary files are left beside the records.
  for (const fs::directory_entry& f : fs::directory_iterator(dir_ / "ops")) {
    EXPECT_EQ(f.path().extension(), ".json") << f.path();
  }
}

// A motion service killed while it rewrote a record leaves the temporary copy among the records
// (the soak test once counted one as a second execution of its job); the next Open sweeps it.
TEST_F(OperationLedgerTest, OpenSweepsTheTemporaryCopiesACrashLeft) {
  std::unique_ptr<OperationLedger> ledger = Open();
  ASSERT_NE(ledger, nullptr);
  absl::StatusOr<OperationLedger::Entry> e = ledger->Begin("op-5", "T-1");
  ASSERT_TRUE(e.ok()) << e.status();
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) ::_exit(0);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  const fs::path left = dir_ / "ops" / (".inkcell-tmp-" + std::to_string(child) + "-0");
  ASSERT_TRUE(WriteFileAtomic(left.string(), *ReadFileToString(e->record_path)).ok());
  ASSERT_NE(Open(), nullptr);
  EXPECT_FALSE(fs::exists(left));
  EXPECT_TRUE(fs::exists(e->record_path));
}

TEST_F(OperationLedgerTest, OfConcurrentCallersExactlyOneWins) {
  std::unique_ptr<OperationLedger> ledger = Open();
  ASSERT_NE(ledger, nullptr);
  std::unique_ptr<OperationLedger> second = Open();  // as if another process
  ASSERT_NE(second, nullptr);
  std::atomic<int> won{0}, refused{0};
  std::vector<std::thread> threads;
  for (int i = 0; i < 8; ++i) {
    threads.emplace_back([&, i] {
      absl::StatusOr<OperationLedger::Entry> e =
          (i % 2 == 0 ? ledger : second)->Begin("op-race", "T-1");
      if (e.ok()) ++won;
      if (e.status().code() == absl::StatusCode::kAlreadyExists) ++refused;
    });
  }
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(won.load(), 1);
  EXPECT_EQ(refused.load(), 7);
}

TEST_F(OperationLedgerTest, BadIdsAndDirectories) {
  std::unique_ptr<OperationLedger> ledger = Open();
  ASSERT_NE(ledger, nullptr);
  EXPECT_EQ(ledger->Begin("", "T-1").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ledger->Begin(std::string(257, 'x'), "T-1").status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(ledger->Begin(std::string(256, 'x'), "T-1").ok());
  EXPECT_TRUE(ledger->Begin("../../etc/passwd", "T-1").ok());  // hashed: never a path
  EXPECT_EQ(OperationLedger::Open({""}).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace inkcell::motion_exec
