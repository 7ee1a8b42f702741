#include "common/atomic_dir.h"

#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace inkcell {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// A fill that writes one file `result.txt` holding `text`.
auto WriteResult(const std::string& text) {
  return [text](const std::string& dir) {
    std::ofstream(dir + "/result.txt", std::ios::binary) << text;
    return absl::OkStatus();
  };
}

class AtomicDirTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) /
           absl::StrCat("inkcell_atomic_dir_", ::getpid(), "_",
                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // The names in dir_, sorted.
  std::vector<std::string> Entries() const {
    std::vector<std::string> out;
    for (const fs::directory_entry& e : fs::directory_iterator(dir_)) {
      out.push_back(e.path().filename().string());
    }
    std::sort(out.begin(), out.end());
    return out;
  }

  fs::path dir_;
};

TEST_F(AtomicDirTest, PublishesTheFilledDirectoryUnderItsName) {
  const absl::StatusOr<Published> p = PublishDirectory(dir_.string(), "sr-1", WriteResult("one"));
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_EQ(*p, Published::kCreated);
  EXPECT_EQ(ReadFileToString((dir_ / "sr-1" / "result.txt").string()).value_or(""), "one");
  EXPECT_EQ(Entries(), std::vector<std::string>{"sr-1"});  // no temporary directory left
}

TEST_F(AtomicDirTest, SecondPublishOfTheSameNameKeepsTheFirstUnlessAskedToReplace) {
  ASSERT_TRUE(PublishDirectory(dir_.string(), "sr-1", WriteResult("one")).ok());
  absl::StatusOr<Published> again = PublishDirectory(dir_.string(), "sr-1", WriteResult("two"));
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(*again, Published::kExisting);
  EXPECT_EQ(ReadFileToString((dir_ / "sr-1" / "result.txt").string()).value_or(""), "one");
  EXPECT_EQ(Entries(), std::vector<std::string>{"sr-1"});

  again = PublishDirectory(dir_.string(), "sr-1", WriteResult("three"), {.replace = true});
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(*again, Published::kReplaced);
  EXPECT_EQ(ReadFileToString((dir_ / "sr-1" / "result.txt").string()).value_or(""), "three");
  EXPECT_EQ(Entries(), std::vector<std::string>{"sr-1"});  // the old copy is gone
}

TEST_F(AtomicDirTest, AnEmptyDirectoryAtTheNameIsReportedNotReplaced) {
  fs::create_directory(dir_ / "sr-1");
  const absl::StatusOr<Published> p = PublishDirectory(dir_.string(), "sr-1", WriteResult("one"));
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_EQ(*p, Published::kExisting);
  EXPECT_TRUE(fs::is_empty(dir_ / "sr-1"));
}

TEST_F(AtomicDirTest, AFailureWhileFillingLeavesNothing) {
  const absl::StatusOr<Published> p =
      PublishDirectory(dir_.string(), "sr-1", [](const std::string& tmp) {
        std::ofstream(tmp + "/half.ply") << "ply\n";
        return absl::ResourceExhaustedError("disk full");
      });
  EXPECT_EQ(p.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(p.status().message(), HasSubstr("disk full"));
  EXPECT_TRUE(fs::is_empty(dir_));  // neither the target nor the temporary directory
}

TEST_F(AtomicDirTest, ALeftoverTemporaryDirectoryIsNotAResult) {
  // What a crash while filling leaves behind.
  const std::string leftover = absl::StrCat(kPublishTempPrefix, "sr-1-", ::getpid(), "-99");
  fs::create_directory(dir_ / leftover);
  std::ofstream(dir_ / leftover / "result.txt") << "half";
  EXPECT_TRUE(IsPublishTempName(leftover));
  EXPECT_FALSE(IsPublishTempName("sr-1"));
  EXPECT_FALSE(fs::exists(dir_ / "sr-1"));

  const absl::StatusOr<Published> p = PublishDirectory(dir_.string(), "sr-1", WriteResult("one"));
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_EQ(*p, Published::kCreated);
  EXPECT_EQ(ReadFileToString((dir_ / "sr-1" / "result.txt").string()).value_or(""), "one");
  EXPECT_EQ(ReadFileToString((dir_ / leftover / "result.txt").string()).value_or(""),
            "half");  // left alone, not taken over
}

TEST_F(AtomicDirTest, RefusesNamesThatAreNotOneDirectoryEntry) {
  for (const char* name : {"", ".", "..", "a/b", ".tmp-x"}) {
    const absl::StatusOr<Published> p = PublishDirectory(dir_.string(), name, WriteResult("x"));
    EXPECT_EQ(p.status().code(), absl::StatusCode::kInvalidArgument) << name;
  }
  EXPECT_TRUE(fs::is_empty(dir_));
}

TEST_F(AtomicDirTest, AMissingParentIsNotFound) {
  const absl::StatusOr<Published> p =
      PublishDirectory((dir_ / "missing").string(), "sr-1", WriteResult("x"));
  EXPECT_EQ(p.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(p.status().message(), HasSubstr("missing"));
}

}  // namespace
}  // namespace inkcell
