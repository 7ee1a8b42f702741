// feedback.csv: what the executor's record writes reads back the same; another schema, another
// header and every malformed field are refused, naming line and column.
#include "services/motion/execution/feedback.h"

#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>

#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/file_util.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace inkcell::motion_exec {
namespace {

using ethercat::ExecutionResult;
using ethercat::FeedbackRow;
using ethercat::RowPhase;
using motion::kAxes;

using ::testing::HasSubstr;

ExecutionResult Example() {
  ExecutionResult r;
  const RowPhase phases[] = {RowPhase::kMove, RowPhase::kRun, RowPhase::kSettle, RowPhase::kStop,
                             RowPhase::kDisable};
  for (int i = 0; i < 10; ++i) {
    FeedbackRow row;
    row.t = 0.001 * i;
    for (int j = 0; j < kAxes; ++j) {
      row.q[j] = 0.1 * j - 0.123456789 * i;
      row.target[j] = row.q[j] + 1e-6 * j;
    }
    row.valve = i % 3 == 1;
    row.wkc = static_cast<std::uint16_t>(i == 4 ? 0 : 21);
    row.phase = phases[i % 5];
    row.sample = i;
    r.feedback.push_back(row);
  }
  return r;
}

class FeedbackTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char dir[] = "/tmp/feedback_test-XXXXXX";
    ASSERT_NE(::mkdtemp(dir), nullptr);
    dir_ = dir;
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Path() const { return dir_ + "/feedback.csv"; }
  std::string Written() {
    EXPECT_TRUE(WriteFeedbackCsv(Path(), Example()).ok());
    return ReadFileToString(Path()).value_or("");
  }
  std::string dir_;
};

TEST_F(FeedbackTest, RoundTrip) {
  const ExecutionResult w = Example();
  ASSERT_TRUE(WriteFeedbackCsv(Path(), w).ok());
  const absl::StatusOr<FeedbackRecord> r = ReadFeedbackCsv(Path());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_FALSE(r->schema_inferred);
  ASSERT_EQ(r->rows.size(), w.feedback.size());
  for (std::size_t i = 0; i < w.feedback.size(); ++i) {
    const FeedbackRow& a = w.feedback[i];
    const FeedbackRow& b = r->rows[i];
    EXPECT_NEAR(b.t, a.t, 5e-7);
    for (int j = 0; j < kAxes; ++j) {
      EXPECT_NEAR(b.q[j], a.q[j], 5e-10) << i << " q" << j + 1;
      EXPECT_NEAR(b.target[j], a.target[j], 5e-10) << i << " target_q" << j + 1;
    }
    EXPECT_EQ(b.valve, a.valve) << i;
    EXPECT_EQ(b.wkc, a.wkc) << i;
    EXPECT_EQ(b.phase, a.phase) << i;
    EXPECT_EQ(b.sample, -1);  // not stored
  }
}

TEST_F(FeedbackTest, TheFirstLineCarriesTheSchemaAndTheSecondTheHeader) {
  const std::string text = Written();
  EXPECT_EQ(text.rfind("# inkcell.feedback/1\nt,q1,q2,q3,q4,q5,q6,q7,valve,target_q1,", 0), 0u);
  EXPECT_TRUE(LooksLikeFeedbackCsv(text));
  EXPECT_FALSE(LooksLikeFeedbackCsv("t,q1,q2,q3,q4,q5,q6,q7,valve\n0,0,0,0,0,0,0,0,0\n"));
}

TEST_F(FeedbackTest, AnEmptyRecordIsARecord) {
  ASSERT_TRUE(WriteFeedbackCsv(Path(), ExecutionResult{}).ok());
  const absl::StatusOr<FeedbackRecord> r = ReadFeedbackCsv(Path());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->rows.empty());
}

// A ball-like record is formatted a buffer at a time: the file (through a path or a reservation)
// is FeedbackCsvText byte for byte, one line per row.
TEST_F(FeedbackTest, ARecordOfManyBuffersIsWrittenWhole) {
  ExecutionResult big;
  for (int i = 0; i < 4000; ++i) {
    FeedbackRow row = Example().feedback[static_cast<std::size_t>(i % 10)];
    row.t = 0.001 * i;
    row.q[0] += 1e-4 * i;
    big.feedback.push_back(row);
  }
  const std::string text = FeedbackCsvText(big);
  ASSERT_GT(text.size(), std::size_t{8} * (64 << 10));  // several buffers
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 4002);
  ASSERT_TRUE(WriteFeedbackCsv(Path(), big).ok());
  EXPECT_EQ(ReadFileToString(Path()).value_or(""), text);
  absl::StatusOr<ReservedFile> f = ReservedFile::Create(dir_, "reserved.csv", 64 << 10);
  ASSERT_TRUE(f.ok()) << f.status();
  ASSERT_TRUE(WriteFeedbackCsv(*f, big).ok());
  EXPECT_EQ(ReadFileToString(dir_ + "/reserved.csv").value_or(""), text);
  const absl::StatusOr<FeedbackRecord> r = ReadFeedbackCsv(Path());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->rows.size(), big.feedback.size());
}

// Nothing is published on an error: a missing directory is NOT_FOUND naming it, and a path
// that names no file is refused.
TEST_F(FeedbackTest, AWriteThatFailsPublishesNothing) {
  const absl::Status missing = WriteFeedbackCsv(dir_ + "/no/feedback.csv", Example());
  EXPECT_EQ(missing.code(), absl::StatusCode::kNotFound) << missing;
  EXPECT_THAT(missing.message(), HasSubstr(dir_ + "/no")) << missing;
  EXPECT_EQ(WriteFeedbackCsv(dir_ + "/", Example()).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(std::filesystem::is_empty(dir_));
}

TEST_F(FeedbackTest, WithoutTheSchemaLineItIsReadAsVersionOne) {
  const std::string text = Written();
  const absl::StatusOr<FeedbackRecord> r =
      ParseFeedbackCsv(text.substr(text.find('\n') + 1), "old.csv");
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->schema_inferred);
  EXPECT_EQ(r->rows.size(), 10u);
  EXPECT_TRUE(LooksLikeFeedbackCsv(text.substr(text.find('\n') + 1)));
}

TEST_F(FeedbackTest, RefusalsNameLineAndColumn) {
  const std::string text = Written();
  const std::size_t header_end = text.find('\n', text.find('\n') + 1) + 1;
  const std::string head = text.substr(0, header_end);
  const std::string row = text.substr(header_end, text.find('\n', header_end) - header_end);
  struct Case {
    std::string text, want;
  };
  auto replace_field = [&](int column, const std::string& value) {
    std::vector<std::string> f = absl::StrSplit(row, ',');
    f[column - 1] = value;
    return head + absl::StrJoin(f, ",") + "\n";
  };
  const Case cases[] = {
      {"# inkcell.feedback/2\n" + text.substr(text.find('\n') + 1), "inkcell.feedback/2"},
      {"# inkcell.feedback/1\nt,q1,valve\n", ":2: header must be"},
      {"", ":1: header must be"},
      {head + row + ",1\n", ":3: row has 19 columns, need 18"},
      {replace_field(3, "x"), ":3: column 3 (q2): 'x' is not a finite number"},
      {replace_field(12, "nan"), ":3: column 12 (target_q3)"},
      {replace_field(9, "2"), ":3: column 9 (valve): 2 is not 0 or 1"},
      {replace_field(17, "70000"), ":3: column 17 (wkc)"},
      {replace_field(17, "1.5"), ":3: column 17 (wkc)"},
      {replace_field(18, "dance"), ":3: column 18 (status): 'dance'"},
      {head + row + "\n" + row + "\n", ":4: time 0 s does not increase"},
  };
  for (const Case& c : cases) {
    const absl::Status s = ParseFeedbackCsv(c.text, "fb.csv").status();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << c.want;
    EXPECT_THAT(s.message(), HasSubstr(c.want)) << s;
  }
  EXPECT_EQ(ReadFeedbackCsv(dir_ + "/none.csv").status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace inkcell::motion_exec
