#include "common/file_root.h"

#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/client_text.h"
#include "common/file_util.h"
#include "common/test_util.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace inkcell {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;

void Write(const fs::path& p, const std::string& s) { std::ofstream(p, std::ios::binary) << s; }

// A temp dir with root/ (holding inside.txt) and outside.txt beside it. Parameter: force the
// O_NOFOLLOW component walk (the fallback for kernels without openat2).
class FileRootTest : public ::testing::TestWithParam<bool> {
 protected:
  void SetUp() override {
    base_ = fs::path(::testing::TempDir()) /
            absl::StrCat("inkcell_file_root_", ::getpid(), "_", GetParam() ? "walk" : "openat2",
                         "_", ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(base_);
    fs::create_directories(base_ / "root" / "sub");
    Write(base_ / "root" / "inside.txt", "inside");
    Write(base_ / "outside.txt", "SECRET-OUTSIDE");
    absl::StatusOr<FileRoot> r =
        FileRoot::Open((base_ / "root").string(), {.force_component_walk = GetParam()});
    ASSERT_TRUE(r.ok()) << r.status();
    root_ = *std::move(r);
  }
  void TearDown() override { fs::remove_all(base_); }

  fs::path base_;
  FileRoot root_;
};

TEST_P(FileRootTest, ReadsFilesBeneathTheRootByRelativeOrAbsolutePath) {
  EXPECT_EQ(root_.uses_openat2(), !GetParam() && root_.uses_openat2());
  absl::StatusOr<std::string> a = root_.ReadFile("f", "inside.txt", 1 << 20);
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(*a, "inside");
  absl::StatusOr<std::string> b =
      root_.ReadFile("f", (base_ / "root" / "sub" / ".." / "inside.txt").string(), 1 << 20);
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_EQ(*b, "inside");
  // The root's own spelling with doubled slashes and "." is still the root.
  absl::StatusOr<std::string> c =
      root_.ReadFile("f", absl::StrCat(base_.string(), "//root/./inside.txt"), 1 << 20);
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(*c, "inside");
}

TEST_P(FileRootTest, RefusesTraversalAndAbsolutePathsOutsideTheRoot) {
  for (const std::string& p : {std::string("../outside.txt"), std::string("sub/../../outside.txt"),
                               (base_ / "outside.txt").string(), std::string("/etc/passwd")}) {
    absl::StatusOr<std::string> r = root_.ReadFile("file_path", p, 1 << 20);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << p;
    EXPECT_THAT(r.status().message(), HasSubstr("file_path")) << p;
  }
}

TEST_P(FileRootTest, NeverFollowsASymlinkOutOfTheRoot) {
  fs::create_symlink(base_ / "outside.txt", base_ / "root" / "link.txt");
  fs::create_directory_symlink(base_, base_ / "root" / "up");
  for (const char* p : {"link.txt", "up/outside.txt"}) {
    absl::StatusOr<std::string> r = root_.ReadFile("f", p, 1 << 20);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << p << ": " << r.status();
    EXPECT_THAT(r.status().message(), Not(HasSubstr("SECRET")));
  }
}

TEST_P(FileRootTest, SymlinksThatStayBeneathAreFollowedOnlyWithOpenat2) {
  fs::create_symlink("inside.txt", base_ / "root" / "alias.txt");
  absl::StatusOr<std::string> r = root_.ReadFile("f", "alias.txt", 1 << 20);
  if (root_.uses_openat2()) {
    ASSERT_TRUE(r.ok()) << r.status();
    EXPECT_EQ(*r, "inside");
  } else {
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(r.status().message(), HasSubstr("symlink"));
  }
}

TEST_P(FileRootTest, RefusesAFifoWithoutWaitingForAWriter) {
  ASSERT_EQ(::mkfifo((base_ / "root" / "pipe").c_str(), 0600), 0);
  // A blocking open of a FIFO with no writer never returns; this one must refuse at once.
  absl::StatusOr<std::string> r = root_.ReadFile("f", "pipe", 1 << 20);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(), HasSubstr("FIFO"));
  EXPECT_EQ(root_.ReadFile("f", "sub", 1 << 20).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST_P(FileRootTest, SymlinkLoopAndOverlongNamesAreInvalidArguments) {
  fs::create_symlink("b", base_ / "root" / "a");
  fs::create_symlink("a", base_ / "root" / "b");
  EXPECT_EQ(root_.ReadFile("f", "a", 1 << 20).status().code(), absl::StatusCode::kInvalidArgument);
  const std::string long_name(300, 'x');
  absl::StatusOr<std::string> r = root_.ReadFile("f", long_name + "/y", 1 << 20);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_LT(r.status().message().size(), 400u) << "quotes at most 200 characters of the path";
  EXPECT_EQ(root_.ReadFile("f", "missing.txt", 1 << 20).status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(root_.ReadFile("f", "", 1 << 20).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_P(FileRootTest, ASymlinkSwappedInALoopNeverRedirectsARead) {
  // An attacker flips root/race between a file inside and a link to one outside while the
  // daemon reads it: the read is inside, or refused, never the outside file's bytes.
  const fs::path race = base_ / "root" / "race";
  std::atomic<bool> stop{false};
  std::thread flipper([&] {
    const fs::path tmp_in = base_ / "root" / "race.in", tmp_out = base_ / "root" / "race.out";
    for (int i = 0; !stop.load(); ++i) {
      std::error_code ec;
      fs::remove(tmp_in, ec);
      fs::remove(tmp_out, ec);
      if (i % 2 == 0) {
        fs::create_symlink(base_ / "outside.txt", tmp_out, ec);
        fs::rename(tmp_out, race, ec);
      } else {
        fs::create_symlink("inside.txt", tmp_in, ec);
        fs::rename(tmp_in, race, ec);
      }
    }
  });
  int outside = 0, read = 0;
  for (int i = 0; i < 3000; ++i) {
    absl::StatusOr<std::string> r = root_.ReadFile("f", "race", 1 << 20);
    if (r.ok()) {
      ++read;
      if (r->find("SECRET") != std::string::npos) ++outside;
    }
  }
  stop = true;
  flipper.join();
  EXPECT_EQ(outside, 0) << "of " << read << " successful reads";
}

TEST_P(FileRootTest, AtomicWriteReplacesASymlinkInsteadOfFollowingIt) {
  fs::create_symlink(base_ / "outside.txt", base_ / "root" / "overlay.png");
  ASSERT_TRUE(root_.WriteFileAtomic("overlay", "overlay.png", "PNGDATA").ok());
  EXPECT_EQ(ReadFileToString((base_ / "outside.txt").string()).value_or(""), "SECRET-OUTSIDE");
  EXPECT_FALSE(fs::is_symlink(base_ / "root" / "overlay.png"));
  EXPECT_EQ(ReadFileToString((base_ / "root" / "overlay.png").string()).value_or(""), "PNGDATA");
  ASSERT_TRUE(root_.WriteFileAtomic("overlay", "sub/o.png", "x").ok());
  EXPECT_EQ(ReadFileToString((base_ / "root" / "sub" / "o.png").string()).value_or(""), "x");
  // Nothing outside, nothing into a missing directory, no temporary left behind.
  EXPECT_EQ(root_.WriteFileAtomic("overlay", "../o.png", "x").code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(root_.WriteFileAtomic("overlay", (base_ / "o.png").string(), "x").code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(root_.WriteFileAtomic("overlay", "nodir/o.png", "x").code(),
            absl::StatusCode::kNotFound);
  EXPECT_FALSE(fs::exists(base_ / "o.png"));
  for (const auto& e : fs::directory_iterator(base_ / "root")) {
    EXPECT_THAT(e.path().filename().string(), Not(HasSubstr("tmp")));
  }
}

INSTANTIATE_TEST_SUITE_P(Resolution, FileRootTest, ::testing::Bool(),
                         [](const auto& info) { return info.param ? "Walk" : "Openat2"; });

TEST(FileRootOpenTest, RootMustBeAnExistingDirectory) {
  EXPECT_EQ(FileRoot::Open("").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(FileRoot::Open("/nonexistent/inkcell").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(FileRoot::Open("/etc/hostname").status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ReadFileToStringTest, RefusesDevicesAndFifosBeforeReading) {
  absl::StatusOr<std::string> z = ReadFileToString("/dev/zero", 1 << 20);
  EXPECT_EQ(z.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(z.status().message(), HasSubstr("character device"));
  const std::string fifo = absl::StrCat(::testing::TempDir(), "inkcell_fifo_", ::getpid());
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_EQ(ReadFileToString(fifo, 1 << 20).status().code(), absl::StatusCode::kInvalidArgument);
  ::unlink(fifo.c_str());
}

TEST(ClientTextTest, CapsAtTwoHundredBytesAndReplacesControlCharacters) {
  EXPECT_EQ(ClientText("ball-7"), "ball-7");
  const std::string long_id(10000, 'x');
  const std::string capped = ClientText(long_id);
  EXPECT_EQ(capped, std::string(kMaxQuotedClientText, 'x') + "...(10000 bytes)");
  EXPECT_EQ(ClientText("a\nb\x01"
                       "c"),
            "a?b?c");
  // A multi-byte character is never split.
  const std::string euros = std::string(199, 'e') + "\xE2\x82\xAC";
  EXPECT_EQ(ClientText(euros), std::string(199, 'e') + "...(202 bytes)");
  EXPECT_EQ(ClientText("\xff\xfe"), "??");
}

TEST(LexicalPathTest, ComponentsDropEmptyAndDotAndTakeDotDotBack) {
  using V = std::vector<std::string>;
  EXPECT_EQ(LexicalComponents("//a/./b/../c"), (V{"a", "c"}));
  EXPECT_EQ(LexicalComponents("../../a"), (V{"a"}));  // never above the first
  EXPECT_EQ(LexicalComponents("/"), V{});
}

TEST(LexicalPathTest, ComponentsBeneathComparesWholeComponents) {
  using V = std::vector<std::string>;
  EXPECT_EQ(ComponentsBeneath("/srv//files/./a/b.ply", "/srv/files/"), (V{"a", "b.ply"}));
  EXPECT_EQ(ComponentsBeneath("/srv/files", "/srv/files"), V{});  // the root itself
  EXPECT_EQ(ComponentsBeneath("/tmp/x", "/"), (V{"tmp", "x"}));
  EXPECT_EQ(ComponentsBeneath("/srv/filesX/a", "/srv/files"), std::nullopt);
  EXPECT_EQ(ComponentsBeneath("/srv", "/srv/files"), std::nullopt);
  EXPECT_EQ(ComponentsBeneath("/srv/files/../etc/passwd", "/srv/files"), std::nullopt);
  EXPECT_EQ(ComponentsBeneath("/srv/files/a", ""), std::nullopt);
}

}  // namespace
}  // namespace inkcell
