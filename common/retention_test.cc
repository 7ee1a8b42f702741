// The janitor against exact state: which artifacts remain after a run, by count, age and bytes,
// with leases and holds respected, file groups removed record first, and the report's figures.
#include "common/retention.h"

#include <fcntl.h>
#include <sys/stat.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "common/file_util.h"
#include "common/test_util.h"
#include "gtest/gtest.h"

namespace inkcell {
namespace {

namespace fs = std::filesystem;

const absl::Time kNow = absl::FromUnixSeconds(1'800'000'000);

// DIR/NAME/data with `bytes` bytes, modified `age_s` before kNow.
void MakeDirArtifact(const std::string& dir, const std::string& name, std::size_t bytes,
                     double age_s, absl::Time now = kNow) {
  fs::create_directories(dir + "/" + name);
  ASSERT_TRUE(WriteFileAtomic(dir + "/" + name + "/data", std::string(bytes, 'd')).ok());
  const timespec t[2] = {absl::ToTimespec(now - absl::Seconds(age_s)),
                         absl::ToTimespec(now - absl::Seconds(age_s))};
  ASSERT_EQ(::utimensat(AT_FDCWD, (dir + "/" + name).c_str(), t, 0), 0);
  ASSERT_EQ(::utimensat(AT_FDCWD, (dir + "/" + name + "/data").c_str(), t, 0), 0);
}

std::set<std::string> Names(const std::string& dir) {
  std::set<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) out.insert(e.path().filename().string());
  return out;
}

class RetentionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = test::TempPath("retention",
                          ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string dir_;
};

TEST_F(RetentionTest, KeepsTheNewestByCountAndNeverALeasedOrHeldOne) {
  // a0 newest ... a5 oldest, one hour apart; a5 is held, a0 within the lease anyway.
  for (int i = 0; i < 6; ++i)
    MakeDirArtifact(dir_, "a" + std::to_string(i), 1000, 3600.0 * (i + 1));
  ASSERT_TRUE(HoldArtifact(dir_, "a5", "job j-5 REJECTED").ok());
  RetentionPolicies p = *ParseRetention("scans:last=2,lease_hours=1.5");
  std::vector<std::string> lines;
  Janitor j({{.kind = "scans", .dir = dir_}}, p,
            [&](absl::string_view l) { lines.emplace_back(l); });
  const JanitorReport r = j.RunOnce(kNow);
  EXPECT_EQ(Names(dir_), (std::set<std::string>{".holds", "a0", "a1", "a5"}));
  ASSERT_EQ(r.removed.size(), 3u);
  EXPECT_EQ(r.removed[0].name, "a2");
  EXPECT_EQ(r.removed[0].why, "count");
  EXPECT_EQ(r.kinds[0].artifacts_held, 3);
  EXPECT_EQ(r.kinds[0].held_by_hold, 1);
  EXPECT_EQ(r.kinds[0].held_by_lease, 0);
  EXPECT_EQ(r.kinds[0].bytes_held, 3 * 4096u);  // one block each
  EXPECT_EQ(r.bytes_removed, 3 * 4096u);
  ASSERT_EQ(lines.size(), 4u);
  EXPECT_EQ(lines[0], "retention: removed scans a2 (4096 bytes, outside the policy's count limit)");
  EXPECT_TRUE(test::Contains(lines[3], "removed 3 artifacts, 12288 bytes; held: scans 3"))
      << lines[3];
  EXPECT_TRUE(r.errors.empty());

  // Released, the held one goes on the next run; a second run otherwise changes nothing.
  ASSERT_TRUE(ReleaseArtifact(dir_, "a5").ok());
  const JanitorReport r2 = j.RunOnce(kNow);
  ASSERT_EQ(r2.removed.size(), 1u);
  EXPECT_EQ(r2.removed[0].name, "a5");
  EXPECT_EQ(Names(dir_), (std::set<std::string>{".holds", "a0", "a1"}));
  EXPECT_TRUE(j.RunOnce(kNow).removed.empty());

  // A lease longer than everything's age keeps all: nothing in use is ever taken.
  MakeDirArtifact(dir_, "b", 1000, 60);
  Janitor strict({{.kind = "scans", .dir = dir_}}, *ParseRetention("scans:last=1,lease_hours=2.5"));
  const JanitorReport r3 = strict.RunOnce(kNow);
  EXPECT_TRUE(r3.removed.empty());
  EXPECT_EQ(r3.kinds[0].held_by_lease, 2);
}

TEST_F(RetentionTest, AgeAndBytesLimitsAndFileGroupsRecordFirst) {
  for (int i = 0; i < 4; ++i)
    MakeDirArtifact(dir_, "p" + std::to_string(i), 10000, 86400.0 * i + 10);
  Janitor by_age({{.kind = "plans", .dir = dir_}}, *ParseRetention("plans:days=1.5,lease_hours=0"));
  EXPECT_EQ(by_age.RunOnce(kNow).removed.size(), 2u);
  EXPECT_EQ(Names(dir_), (std::set<std::string>{"p0", "p1"}));
  // 12288 bytes each on disk: a 20000-byte budget keeps the newest one.
  Janitor by_bytes({{.kind = "plans", .dir = dir_}},
                   *ParseRetention("plans:bytes=20000,lease_hours=0"));
  const JanitorReport rb = by_bytes.RunOnce(kNow);
  ASSERT_EQ(rb.removed.size(), 1u);
  EXPECT_EQ(rb.removed[0].why, "bytes");
  EXPECT_EQ(Names(dir_), (std::set<std::string>{"p0"}));

  // Uploads: KEY.bin + KEY.json, one artifact; temporary files are not artifacts.
  const std::string up = dir_ + "/uploads";
  fs::create_directories(up);
  for (const char* k : {"k1", "k2"}) {
    ASSERT_TRUE(WriteFileAtomic(up + "/" + k + ".bin", std::string(5000, 'b')).ok());
    ASSERT_TRUE(WriteFileAtomic(up + "/" + k + ".json", "{}").ok());
  }
  const timespec old[2] = {absl::ToTimespec(kNow - absl::Hours(50)),
                           absl::ToTimespec(kNow - absl::Hours(50))};
  ASSERT_EQ(::utimensat(AT_FDCWD, (up + "/k1.bin").c_str(), old, 0), 0);
  ASSERT_EQ(::utimensat(AT_FDCWD, (up + "/k1.json").c_str(), old, 0), 0);
  const timespec recent[2] = {absl::ToTimespec(kNow - absl::Hours(1)),
                              absl::ToTimespec(kNow - absl::Hours(1))};
  ASSERT_EQ(::utimensat(AT_FDCWD, (up + "/k2.bin").c_str(), recent, 0), 0);
  ASSERT_EQ(::utimensat(AT_FDCWD, (up + "/k2.json").c_str(), recent, 0), 0);
  ASSERT_TRUE(WriteFileAtomic(up + "/.tmp-k3-1-0", "partial").ok());
  Janitor uploads({{.kind = "uploads", .dir = up, .record_suffix = ".json"}},
                  *ParseRetention("uploads:last=1,lease_hours=0"));
  const JanitorReport ru = uploads.RunOnce(kNow);
  ASSERT_EQ(ru.removed.size(), 1u);
  EXPECT_EQ(ru.removed[0].name, "k1");
  EXPECT_EQ(ru.removed[0].bytes, 8192u + 4096u);
  EXPECT_EQ(Names(up), (std::set<std::string>{".tmp-k3-1-0", "k2.bin", "k2.json"}));
}

TEST_F(RetentionTest, NoPolicyKeepsEverythingAndAMissingDirectoryIsReported) {
  MakeDirArtifact(dir_, "x", 10, 1e6);
  Janitor j({{.kind = "scans", .dir = dir_}, {.kind = "plans", .dir = dir_ + "/missing"}}, {});
  const JanitorReport r = j.RunOnce(kNow);
  EXPECT_TRUE(r.removed.empty());
  EXPECT_EQ(r.kinds[0].artifacts_held, 1);
  ASSERT_EQ(r.errors.size(), 1u);
  EXPECT_TRUE(test::Contains(r.errors[0], dir_ + "/missing")) << r.errors[0];
}

TEST_F(RetentionTest, TheLoopRunsAtOnceAndOnDemandAndStopsPromptly) {
  MakeDirArtifact(dir_, "old", 10, 1e6, absl::Now());  // the loop runs on the wall clock
  MakeDirArtifact(dir_, "new", 10, 0, absl::Now());
  {
    JanitorLoop loop(
        Janitor({{.kind = "scans", .dir = dir_}}, *ParseRetention("scans:last=1,lease_hours=0")),
        3600);
    // The first run happens at start, on the loop's thread.
    while (loop.last().kinds.empty()) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    EXPECT_EQ(Names(dir_), (std::set<std::string>{"new"}));
    EXPECT_EQ(loop.last().removed.size(), 1u);
    // RunNow after it finds nothing more to do.
    const JanitorReport r = loop.RunNow();
    EXPECT_TRUE(r.removed.empty());
    EXPECT_EQ(r.kinds[0].artifacts_held, 1);
    EXPECT_TRUE(loop.last().removed.empty());
  }  // returns without waiting for the hour
  EXPECT_EQ(Names(dir_), (std::set<std::string>{"new"}));
}

// A store renews "x" and hands it on while a janitor keeps removing what is beyond its count:
// once a renewal has returned OK, x must still be there (the janitor may have listed it as the
// oldest just before, and its re-check and removal must not straddle the renewal).
TEST_F(RetentionTest, ARenewedArtifactIsNeverRemovedAfterItsRenewalReturned) {
  const Janitor janitor({{.kind = "scans", .dir = dir_}},
                        *ParseRetention("scans:last=1,lease_hours=0"));
  // Like MakeDirArtifact, but the janitor may take the artifact at any moment meanwhile.
  auto make = [&](const std::string& name, double age_s) {
    std::error_code ec;
    fs::create_directories(dir_ + "/" + name, ec);
    (void)WriteFileAtomic(dir_ + "/" + name + "/data", "d");
    const timespec t[2] = {absl::ToTimespec(absl::Now() - absl::Seconds(age_s)),
                           absl::ToTimespec(absl::Now() - absl::Seconds(age_s))};
    (void)::utimensat(AT_FDCWD, (dir_ + "/" + name + "/data").c_str(), t, 0);
    (void)::utimensat(AT_FDCWD, (dir_ + "/" + name).c_str(), t, 0);
  };
  std::atomic<bool> stop{false};
  std::thread cleaner([&] {
    while (!stop.load()) {
      // "y" newer than an unrenewed x: x is the one beyond the count.
      if (!fs::exists(dir_ + "/y")) make("y", 0.5);
      (void)janitor.RunOnce(absl::Now());
    }
  });
  int renewed = 0, lost = 0;
  const absl::Time until = absl::Now() + absl::Seconds(1.5);
  while (absl::Now() < until) {
    if (!fs::exists(dir_ + "/x")) make("x", 5);
    if (TouchArtifact(dir_, "x").ok()) {
      ++renewed;
      if (!fs::exists(dir_ + "/x")) ++lost;
      // Old again, for the next round.
      const absl::Time old = absl::Now() - absl::Seconds(5);
      const timespec t[2] = {absl::ToTimespec(old), absl::ToTimespec(old)};
      (void)::utimensat(AT_FDCWD, (dir_ + "/x").c_str(), t, 0);
    }
  }
  stop = true;
  cleaner.join();
  EXPECT_GT(renewed, 100);
  EXPECT_EQ(lost, 0) << "of " << renewed << " renewals";
}

TEST_F(RetentionTest, AHoldIsASetOfReasonsAndGoesWithItsLast) {
  MakeDirArtifact(dir_, "scan-x", 1000, 7200);
  MakeDirArtifact(dir_, "scan-y", 1000, 7200);
  ASSERT_TRUE(HoldArtifact(dir_, "scan-x", "job j-1 in use").ok());
  ASSERT_TRUE(HoldArtifact(dir_, "scan-x", "job j-10 in use").ok());
  ASSERT_TRUE(HoldArtifact(dir_, "scan-x", "job j-1 in use").ok());  // not repeated
  EXPECT_EQ(*HoldReasons(dir_, "scan-x"),
            (std::vector<std::string>{"job j-1 in use", "job j-10 in use"}));
  // j-1 fails: its reason replaces its own, j-10's stays (the prefix ends at the space).
  ASSERT_TRUE(HoldArtifact(dir_, "scan-x", "job j-1 FAILED", "job j-1 ").ok());
  EXPECT_EQ(*HoldReasons(dir_, "scan-x"),
            (std::vector<std::string>{"job j-10 in use", "job j-1 FAILED"}));
  EXPECT_EQ(*ReadFileToString(dir_ + "/.holds/scan-x"), "job j-10 in use\njob j-1 FAILED\n");
  ASSERT_TRUE(HoldArtifact(dir_, "scan-y", "one\nline").ok());  // a reason is one line
  EXPECT_EQ(*HoldReasons(dir_, "scan-y"), std::vector<std::string>{"one line"});
  EXPECT_EQ(*ListHolds(dir_), (std::vector<std::string>{"scan-x", "scan-y"}));

  RetentionPolicies p = *ParseRetention("scans:last=0,hours=1,lease_hours=0");
  Janitor j({{.kind = "scans", .dir = dir_}}, p);
  ASSERT_TRUE(ReleaseHold(dir_, "scan-x", "job j-10 ").ok());
  ASSERT_TRUE(ReleaseHold(dir_, "scan-y", "nobody").ok());  // no such reason: still held
  EXPECT_TRUE(j.RunOnce(kNow).removed.empty());
  ASSERT_TRUE(ReleaseHold(dir_, "scan-x", "job j-1 ").ok());  // the last reason: the hold goes
  EXPECT_EQ(HoldReasons(dir_, "scan-x").status().code(), absl::StatusCode::kNotFound);
  const JanitorReport r = j.RunOnce(kNow);
  ASSERT_EQ(r.removed.size(), 1u);
  EXPECT_EQ(r.removed[0].name, "scan-x");
  ASSERT_TRUE(ReleaseArtifact(dir_, "scan-y").ok());  // every reason at once
  EXPECT_TRUE(ListHolds(dir_)->empty());
  EXPECT_TRUE(ListHolds(dir_ + "/none")->empty());
  EXPECT_EQ(ReleaseHold(dir_, "../x", "a").code(), absl::StatusCode::kInvalidArgument);
}

TEST(ParseRetentionTest, ParsesEveryKeyAndNamesWhatIsWrong) {
  absl::StatusOr<RetentionPolicies> p =
      ParseRetention("scans:last=500,days=7; uploads:bytes=20G,hours=12,lease_hours=2");
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_EQ(p->at("scans").keep_last, 500);
  EXPECT_EQ(p->at("scans").max_age_s, 7 * 86400.0);
  EXPECT_EQ(p->at("uploads").max_bytes, std::uint64_t{20} << 30);
  EXPECT_EQ(p->at("uploads").max_age_s, 12 * 3600.0);
  EXPECT_EQ(p->at("uploads").lease_s, 7200.0);
  EXPECT_TRUE(ParseRetention("")->empty());
  for (const char* bad : {"scans", "scans:last=-1", "scans:days=x", "scans:bytes=1Q",
                          "scans:weeks=1", "scans:last=1;scans:last=2", "scans:days=nan"}) {
    const absl::Status s = ParseRetention(bad).status();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_TRUE(test::Contains(s.message(), "--retention")) << s;
  }
  EXPECT_EQ(HoldArtifact("/tmp", "../x", "").code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace inkcell
