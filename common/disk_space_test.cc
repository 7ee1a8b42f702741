// The common write paths on a full disk (a tmpfs the test mounts and fills): each fails with
// RESOURCE_EXHAUSTED naming the directory and leaves nothing behind; a reservation made before
// the disk filled still holds its content, also when it is streamed in pieces.
#include "common/disk_space.h"

#include <filesystem>
#include <string>
#include <vector>

#include "common/atomic_dir.h"
#include "common/file_util.h"
#include "common/status_macros.h"
#include "common/test_util.h"
#include "common/tmpfs_test_util.h"
#include "gtest/gtest.h"

namespace inkcell {
namespace {

namespace fs = std::filesystem;

// The names in `dir` other than the test's filler.
std::vector<std::string> EntriesOf(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (name != ".filler") out.push_back(name);
  }
  return out;
}

constexpr std::uint64_t kFsBytes = 4 << 20;

TEST(DiskSpaceTest, QueriesTheFileSystemAndNamesTheDirectoryBelowTheFloor) {
  test::SmallTmpfs tmp(kFsBytes);
  if (!tmp.mounted()) GTEST_SKIP() << tmp.why_not();
  absl::StatusOr<DiskSpace> d = QueryDiskSpace(tmp.path());
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->total_bytes, kFsBytes);
  EXPECT_EQ(d->free_bytes, kFsBytes);
  EXPECT_EQ(BelowFreeFloor(tmp.path(), 1 << 20), std::nullopt);
  tmp.Fill(64 << 10);
  const std::optional<std::string> low = BelowFreeFloor(tmp.path(), 1 << 20);
  ASSERT_TRUE(low.has_value());
  EXPECT_TRUE(test::Contains(*low, tmp.path())) << *low;
  EXPECT_TRUE(test::Contains(*low, "below the floor of 1048576")) << *low;
  EXPECT_EQ(QueryDiskSpace(tmp.path() + "/missing").status().code(), absl::StatusCode::kNotFound);
}

TEST(DiskSpaceTest, AtomicWritesOnAFullDiskAreResourceExhaustedAndLeaveNothing) {
  test::SmallTmpfs tmp(kFsBytes);
  if (!tmp.mounted()) GTEST_SKIP() << tmp.why_not();
  ASSERT_TRUE(WriteFileAtomic(tmp.path() + "/kept.json", "old\n").ok());
  tmp.Fill(16 << 10);
  const std::string big(1 << 20, 'x');
  const absl::Status s = WriteFileAtomic(tmp.path() + "/kept.json", big);
  EXPECT_EQ(s.code(), absl::StatusCode::kResourceExhausted) << s;
  EXPECT_TRUE(test::Contains(s.message(), tmp.path())) << s;
  // The old content stays; no temporary file is left.
  EXPECT_EQ(ReadFileToString(tmp.path() + "/kept.json").value_or(""), "old\n");
  EXPECT_EQ(EntriesOf(tmp.path()), std::vector<std::string>{"kept.json"});

  // A result directory: nothing at the target, no temporary directory beside it.
  absl::StatusOr<Published> p = PublishDirectory(tmp.path(), "result", [&](const std::string& d) {
    INKCELL_RETURN_IF_ERROR(WriteFileAtomic(d + "/a.json", "{}\n"));
    return WriteFileAtomic(d + "/b.ply", big);
  });
  EXPECT_EQ(p.status().code(), absl::StatusCode::kResourceExhausted) << p.status();
  EXPECT_TRUE(test::Contains(p.status().message(), tmp.path())) << p.status();
  EXPECT_EQ(EntriesOf(tmp.path()), std::vector<std::string>{"kept.json"});

  // With the space back the same writes succeed.
  tmp.Unfill();
  EXPECT_TRUE(WriteFileAtomic(tmp.path() + "/kept.json", big).ok());
}

TEST(DiskSpaceTest, AReservationRefusedUpFrontLeavesNothing) {
  test::SmallTmpfs tmp(kFsBytes);
  if (!tmp.mounted()) GTEST_SKIP() << tmp.why_not();
  tmp.Fill(512 << 10);
  absl::StatusOr<ReservedFile> f = ReservedFile::Create(tmp.path(), "feedback.csv", 1 << 20);
  EXPECT_EQ(f.status().code(), absl::StatusCode::kResourceExhausted) << f.status();
  EXPECT_TRUE(test::Contains(f.status().message(), tmp.path())) << f.status();
  EXPECT_TRUE(test::Contains(f.status().message(), "cannot reserve 1048576 bytes")) << f.status();
  EXPECT_TRUE(EntriesOf(tmp.path()).empty());
  EXPECT_GE(tmp.FreeBytes(), std::uint64_t{500} << 10);  // the partial allocation was given back
}

TEST(DiskSpaceTest, AReservationHoldsItsContentAfterTheDiskFilled) {
  test::SmallTmpfs tmp(kFsBytes);
  if (!tmp.mounted()) GTEST_SKIP() << tmp.why_not();
  absl::StatusOr<ReservedFile> f = ReservedFile::Create(tmp.path(), "feedback.csv", 1 << 20);
  ASSERT_TRUE(f.ok()) << f.status();
  EXPECT_EQ(f->path(), tmp.path() + "/feedback.csv");
  tmp.Fill(0);
  EXPECT_LT(tmp.FreeBytes(), std::uint64_t{4096});
  // Another writer now finds the disk full ...
  EXPECT_EQ(WriteFileAtomic(tmp.path() + "/other", std::string(64 << 10, 'o')).code(),
            absl::StatusCode::kResourceExhausted);
  // ... but the reserved record is written whole, at its own length.
  const std::string content(700 << 10, 'r');
  ASSERT_TRUE(f->Commit(content).ok());
  EXPECT_EQ(ReadFileToString(tmp.path() + "/feedback.csv").value_or(""), content);
  EXPECT_EQ(EntriesOf(tmp.path()), std::vector<std::string>{"feedback.csv"});
  EXPECT_EQ(f->Commit("again").code(), absl::StatusCode::kFailedPrecondition);
}

// A record streamed in pieces: what was appended is published at its length; a piece the disk
// cannot hold fails with RESOURCE_EXHAUSTED naming the directory, removes the reservation and
// leaves the old file as it was.
TEST(DiskSpaceTest, AStreamedRecordIsPublishedWholeOrNotAtAll) {
  test::SmallTmpfs tmp(kFsBytes);
  if (!tmp.mounted()) GTEST_SKIP() << tmp.why_not();
  absl::StatusOr<ReservedFile> f = ReservedFile::Create(tmp.path(), "feedback.csv", 256 << 10);
  ASSERT_TRUE(f.ok()) << f.status();
  std::string whole;
  for (char c : {'a', 'b', 'c'}) {
    const std::string piece(50 << 10, c);
    ASSERT_TRUE(f->Append(piece).ok());
    whole += piece;
  }
  ASSERT_TRUE(f->Commit().ok());
  EXPECT_EQ(ReadFileToString(tmp.path() + "/feedback.csv").value_or(""), whole);
  EXPECT_EQ(f->Append("x").code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(f->Commit().code(), absl::StatusCode::kFailedPrecondition);

  absl::StatusOr<ReservedFile> g = ReservedFile::Create(tmp.path(), "feedback.csv", 64 << 10);
  ASSERT_TRUE(g.ok()) << g.status();
  tmp.Fill(16 << 10);
  absl::Status s;
  for (int k = 0; k < 64 && s.ok(); ++k) s = g->Append(std::string(32 << 10, 'n'));
  EXPECT_EQ(s.code(), absl::StatusCode::kResourceExhausted) << s;
  EXPECT_TRUE(test::Contains(s.message(), tmp.path())) << s;
  EXPECT_EQ(g->Append("more").code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(g->Commit().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(ReadFileToString(tmp.path() + "/feedback.csv").value_or(""), whole);
  EXPECT_EQ(EntriesOf(tmp.path()), std::vector<std::string>{"feedback.csv"});
}

TEST(DiskSpaceTest, AnUncommittedReservationIsRemoved) {
  const std::string dir = test::TempPath("reserve", "dir");
  fs::create_directories(dir);
  {
    absl::StatusOr<ReservedFile> f = ReservedFile::Create(dir, "x.csv", 4096);
    ASSERT_TRUE(f.ok()) << f.status();
    EXPECT_EQ(EntriesOf(dir).size(), 1u);
    ReservedFile moved = *std::move(f);
    EXPECT_EQ(moved.reserved_bytes(), 4096u);
  }
  EXPECT_TRUE(EntriesOf(dir).empty());
  EXPECT_EQ(ReservedFile::Create(dir, "a/b", 1).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ReservedFile::Create(dir + "/missing", "x", 1).status().code(),
            absl::StatusCode::kNotFound);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace inkcell
