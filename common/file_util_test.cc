#include "common/file_util.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/test_util.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace inkcell {
namespace {

using ::testing::HasSubstr;

TEST(FileUtilTest, WriteThenReadBinaryContent) {
  const std::string path = test::TempPath("file_util", "binary.bin");
  const std::string content("a\0b\xff\r\n\x80z", 8);
  ASSERT_TRUE(WriteFileAtomic(path, content).ok());
  absl::StatusOr<std::string> back = ReadFileToString(path);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(*back, content);
  std::remove(path.c_str());
}

TEST(FileUtilTest, OverwriteReplacesWholeFile) {
  const std::string path = test::TempPath("file_util", "overwrite.txt");
  ASSERT_TRUE(WriteFileAtomic(path, "a much longer first version").ok());
  ASSERT_TRUE(WriteFileAtomic(path, "short").ok());
  absl::StatusOr<std::string> back = ReadFileToString(path);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(*back, "short");
  std::remove(path.c_str());
}

TEST(FileUtilTest, EmptyContent) {
  const std::string path = test::TempPath("file_util", "empty.txt");
  ASSERT_TRUE(WriteFileAtomic(path, "").ok());
  absl::StatusOr<std::string> back = ReadFileToString(path);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_TRUE(back->empty());
  std::remove(path.c_str());
}

TEST(FileUtilTest, NoTemporaryFileLeftBehind) {
  // A directory of its own: the shared temporary directory holds other processes' files.
  const std::filesystem::path dir = test::TempPath("file_util", "clean.d");
  std::filesystem::remove_all(dir);
  ASSERT_TRUE(std::filesystem::create_directory(dir));
  const std::string path = (dir / "clean.txt").string();
  ASSERT_TRUE(WriteFileAtomic(path, "x").ok());
  std::vector<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    names.push_back(e.path().filename().string());
  }
  EXPECT_EQ(names, std::vector<std::string>{"clean.txt"});
  std::filesystem::remove_all(dir);
}

TEST(FileUtilTest, SymlinkAtTheNameIsReplacedNotFollowed) {
  const std::string target = test::TempPath("file_util", "symlink-target.txt");
  const std::string path = test::TempPath("file_util", "symlink.txt");
  ASSERT_TRUE(WriteFileAtomic(target, "outside").ok());
  std::filesystem::remove(path);
  std::filesystem::create_symlink(target, path);
  ASSERT_TRUE(WriteFileAtomic(path, "new").ok());
  EXPECT_FALSE(std::filesystem::is_symlink(path));
  EXPECT_EQ(*ReadFileToString(path), "new");
  EXPECT_EQ(*ReadFileToString(target), "outside");
  std::remove(path.c_str());
  std::remove(target.c_str());
}

TEST(FileUtilTest, MissingDirectoryAndNoFileNameAreRefused) {
  const absl::Status missing =
      WriteFileAtomic(test::TempPath("file_util", "no-such-dir/x.txt"), "x");
  EXPECT_EQ(missing.code(), absl::StatusCode::kNotFound) << missing;
  EXPECT_THAT(std::string(missing.message()), HasSubstr("no-such-dir/x.txt"));
  const absl::Status dir = WriteFileAtomic(test::TempPath("file_util", "a-dir") + "/", "x");
  EXPECT_EQ(dir.code(), absl::StatusCode::kInvalidArgument) << dir;
}

TEST(FileUtilTest, MissingFileIsNotFound) {
  const std::string path = test::TempPath("file_util", "missing.txt");
  absl::StatusOr<std::string> back = ReadFileToString(path);
  EXPECT_EQ(back.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(back.status().message()), HasSubstr(path));
}

TEST(FileUtilTest, SizeLimit) {
  const std::string path = test::TempPath("file_util", "limit.txt");
  ASSERT_TRUE(WriteFileAtomic(path, "0123456789").ok());
  EXPECT_TRUE(ReadFileToString(path, 10).ok());  // the limit is inclusive
  absl::StatusOr<std::string> back = ReadFileToString(path, 9);
  EXPECT_EQ(back.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(back.status().message()), HasSubstr("is 10 bytes, above the limit of 9"));
  EXPECT_THAT(std::string(back.status().message()), HasSubstr(path));
  std::remove(path.c_str());
}

TEST(FileUtilTest, DirectoryIsRefused) {
  EXPECT_FALSE(ReadFileToString(::testing::TempDir()).ok());
}

TEST(FileUtilTest, WriteIntoMissingDirectoryFailsWithoutCreatingAnything) {
  const std::string dir = test::TempPath("file_util", "no_such_dir");
  const std::string path = dir + "/out.txt";
  absl::Status s = WriteFileAtomic(path, "x");
  EXPECT_FALSE(s.ok());
  EXPECT_THAT(std::string(s.message()), HasSubstr(path));
  EXPECT_FALSE(std::filesystem::exists(dir));
}

// What a crash between creating a temporary and renaming it leaves: swept when its writer is
// gone, kept while it lives; other files untouched.
TEST(FileUtilTest, StaleTemporariesOfGoneWritersAreRemoved) {
  const std::filesystem::path d = test::TempPath("file_util", "stale.d");
  std::filesystem::remove_all(d);
  ASSERT_TRUE(std::filesystem::create_directory(d));
  const std::string dir = d.string();
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) ::_exit(0);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);  // a pid whose process is gone
  const std::string dead = dir + "/.inkcell-tmp-" + std::to_string(child) + "-3";
  const std::string live = dir + "/" + TemporaryFileName();  // this process's
  for (const std::string& p : {dead, live, dir + "/record.json", dir + "/.inkcell-tmp-notapid-1"}) {
    ASSERT_TRUE(WriteFileAtomic(p, "{}").ok()) << p;
  }
  EXPECT_THAT(live, ::testing::HasSubstr(absl::StrCat(".inkcell-tmp-", ::getpid(), "-")));
  EXPECT_EQ(RemoveStaleTemporaries(dir), 1);
  EXPECT_FALSE(std::filesystem::exists(dead));
  EXPECT_TRUE(std::filesystem::exists(live));
  EXPECT_TRUE(std::filesystem::exists(dir + "/record.json"));
  EXPECT_TRUE(std::filesystem::exists(dir + "/.inkcell-tmp-notapid-1"));
  EXPECT_EQ(RemoveStaleTemporaries(dir + "/missing"), 0);
  std::filesystem::remove_all(d);
}

}  // namespace
}  // namespace inkcell
