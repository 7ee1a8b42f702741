// Holds on a job's artifacts (artifact_holds.h) against the stages' janitor (common/retention.h)
// on real directories: a running job keeps what it has so far through a janitor run that
// removes everything else, and a PASSED or CANCELLED one lets go; a job that ends FAILED,
// REJECTED or IN_DOUBT keeps every stage's artifact until released; an artifact two jobs share
// stays held for the one still holding it; a start releases the in-use holds of jobs that ended
// unreleased; --hold-dirs is checked.
#include "services/job/core/artifact_holds.h"

#include <sys/stat.h>

#include <filesystem>

#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "common/retention.h"
#include "common/sha256.h"
#include "common/test_util.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"

namespace inkcell::job {
namespace {

namespace fs = std::filesystem;

TransitionRequest HoldsChange(const std::string& id, std::int64_t version, JobState from,
                              JobState to, std::string reason = "test") {
  TransitionRequest t;
  t.job_id = id;
  t.expected_version = version;
  t.from = from;
  t.to = to;
  t.reason = std::move(reason);
  return t;
}

class ArtifactHoldsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = test::TempPath("holds", "cell");
    fs::remove_all(root_);
    for (const char* k : kHoldKinds) {
      fs::create_directories(root_ + "/" + k);
      dirs_[k] = root_ + "/" + k;
    }
    auto sqlite = OpenSqliteJobStore(root_ + "/jobs.db", {.synchronous_full = false});
    ASSERT_TRUE(sqlite.ok()) << sqlite.status();
    store_ = std::make_unique<HoldingJobStore>(
        *std::move(sqlite), dirs_, [this](absl::string_view l) { log_.emplace_back(l); });
  }
  void TearDown() override { fs::remove_all(root_); }

  // One artifact directory with a file of `bytes`.
  void MakeArtifact(const std::string& kind, const std::string& name) {
    fs::create_directories(dirs_[kind] + "/" + name);
    ASSERT_TRUE(WriteFileAtomic(dirs_[kind] + "/" + name + "/data", std::string(5000, 'x')).ok());
  }
  bool Present(const std::string& kind, const std::string& name) {
    return fs::exists(dirs_[kind] + "/" + name);
  }

  // A job driven to EXECUTING (scan, plan, trajectory stored and on disk) and then, when
  // `executed`, to EXECUTED with its feedback directory.
  Job Drive(const std::string& tag, bool executed, const std::string& ball = "") {
    NewJob nj;
    nj.request_id = "req-" + tag;
    nj.ball_id = ball.empty() ? "B-" + tag : ball;
    auto c = store_->CreateJob(nj);
    EXPECT_TRUE(c.ok()) << c.status();
    Job j = c->job;
    auto step = [&](JobState to, std::vector<Artifact> a) {
      TransitionRequest t = HoldsChange(j.id, j.version, j.state, to);
      t.artifacts = std::move(a);
      auto n = store_->Transition(t);
      EXPECT_TRUE(n.ok()) << n.status();
      j = *n;
    };
    step(JobState::kScanned, {{"scan", nlohmann::json{{"scan_result_id", "sc-" + tag}}.dump()}});
    step(JobState::kPlanned,
         {{"plan", nlohmann::json{{"plan_id", "pl-" + tag}}.dump()},
          {"trajectory", nlohmann::json{{"trajectory_id", "tr-" + tag}}.dump()}});
    step(JobState::kExecuting, {});
    exec_name_[tag] = Sha256Hex(absl::StrCat(j.id, "/execute/", j.version)).substr(0, 32);
    MakeArtifact("scans", "sc-" + tag);
    MakeArtifact("plans", "pl-" + tag);
    MakeArtifact("trajectories", "tr-" + tag);
    MakeArtifact("executions", exec_name_[tag]);
    MakeArtifact("images", nj.ball_id);
    if (executed) {
      step(JobState::kExecuted,
           {{"execution",
             nlohmann::json{{"feedback_csv_path",
                             dirs_["executions"] + "/" + exec_name_[tag] + "/feedback.csv"}}
                 .dump()}});
      step(JobState::kInspected, {});
    }
    return j;
  }

  Job Move(const Job& j, JobState to) {
    auto n = store_->Transition(HoldsChange(j.id, j.version, j.state, to));
    EXPECT_TRUE(n.ok()) << n.status();
    return *n;
  }

  // A janitor that keeps nothing by policy (last=1 per kind, no lease): only holds keep.
  JanitorReport Sweep() {
    std::vector<ArtifactKind> kinds;
    RetentionPolicies p;
    for (const char* k : kHoldKinds) {
      kinds.push_back({.kind = k, .dir = dirs_[k]});
      p[k] = RetentionPolicy{.keep_last = 0, .max_age_s = 1e-9, .lease_s = 0};
    }
    return Janitor(kinds, p).RunOnce(absl::Now() + absl::Seconds(10));
  }

  void ExpectAll(const std::string& tag, bool present) {
    EXPECT_EQ(Present("scans", "sc-" + tag), present) << tag;
    EXPECT_EQ(Present("plans", "pl-" + tag), present) << tag;
    EXPECT_EQ(Present("trajectories", "tr-" + tag), present) << tag;
    EXPECT_EQ(Present("executions", exec_name_[tag]), present) << tag;
    EXPECT_EQ(Present("images", "B-" + tag), present) << tag;
  }

  std::string root_;
  HoldDirs dirs_;
  std::unique_ptr<HoldingJobStore> store_;
  std::vector<std::string> log_;
  std::map<std::string, std::string> exec_name_;
};

TEST_F(ArtifactHoldsTest, FailedRejectedAndInDoubtJobsKeepEveryStageUntilReleased) {
  const Job passed = Move(Drive("p", true), JobState::kPassed);
  const Job rejected = Move(Drive("r", true), JobState::kRejected);
  const Job failed = Move(Drive("f", false), JobState::kFailed);  // stopped during motion
  const Job doubt = Move(Drive("d", false), JobState::kInDoubt);
  const JanitorReport r = Sweep();
  EXPECT_TRUE(r.errors.empty()) << r.errors.front();
  ExpectAll("p", false);
  ExpectAll("r", true);
  ExpectAll("f", true);
  ExpectAll("d", true);
  EXPECT_EQ(r.removed.size(), 5u);
  for (const KindReport& k : r.kinds) EXPECT_EQ(k.held_by_hold, 3) << k.kind;
  EXPECT_TRUE(fs::exists(dirs_["plans"] + "/.holds/pl-d"));
  EXPECT_EQ(*ReadFileToString(dirs_["plans"] + "/.holds/pl-d"),
            absl::StrCat("job ", doubt.id, " IN_DOUBT\n"));

  // Releasing the rejected job's holds: the record says what was there; the janitor takes it.
  auto released = ReleaseJobArtifacts(dirs_, *store_, rejected);
  ASSERT_TRUE(released.ok()) << released.status();
  EXPECT_EQ(ReleasedArtifactsText(*released),
            absl::StrCat("scans/sc-r, plans/pl-r, trajectories/tr-r, executions/", exec_name_["r"],
                         ", images/B-r"));
  (void)Sweep();
  ExpectAll("r", false);
  ExpectAll("f", true);
  // Released again: nothing is on disk any more, and the record says so.
  released = ReleaseJobArtifacts(dirs_, *store_, rejected);
  ASSERT_TRUE(released.ok());
  ASSERT_EQ(released->size(), 5u);
  for (const ReleasedArtifact& a : *released) EXPECT_FALSE(a.present) << a.kind;
  EXPECT_EQ(ReleasedArtifactsJson({{"plans", "pl-r", false}}),
            R"([{"kind":"plans","name":"pl-r","present":false}])");
  (void)failed;
  (void)passed;
}

TEST_F(ArtifactHoldsTest, ARunningJobKeepsWhatItHasAndLetsGoWhenItPassesOrIsCancelled) {
  const Job running = Drive("u", true);  // INSPECTED: waiting for its verdict
  NewJob nj;
  nj.request_id = "req-c";
  nj.ball_id = "B-c";
  Job cancelled = store_->CreateJob(nj)->job;
  TransitionRequest scanned =
      HoldsChange(cancelled.id, cancelled.version, JobState::kRegistered, JobState::kScanned);
  scanned.artifacts = {{"scan", nlohmann::json{{"scan_result_id", "sc-c"}}.dump()}};
  cancelled = *store_->Transition(scanned);
  MakeArtifact("scans", "sc-c");
  MakeArtifact("plans", "pl-other");  // nobody's
  JanitorReport r = Sweep();
  EXPECT_TRUE(r.errors.empty());
  ExpectAll("u", true);
  EXPECT_TRUE(Present("scans", "sc-c"));
  EXPECT_FALSE(Present("plans", "pl-other"));
  const std::vector<std::string> in_use{absl::StrCat("job ", running.id, " in use")};
  EXPECT_EQ(*HoldReasons(dirs_["executions"], exec_name_["u"]), in_use);
  EXPECT_EQ(*HoldReasons(dirs_["images"], "B-u"), in_use);

  Move(running, JobState::kPassed);
  Move(cancelled, JobState::kCancelled);
  for (const char* k : kHoldKinds) EXPECT_TRUE(ListHolds(dirs_[k])->empty()) << k;
  r = Sweep();
  ExpectAll("u", false);
  EXPECT_FALSE(Present("scans", "sc-c"));
  EXPECT_TRUE(log_.empty()) << log_.front();
}

TEST_F(ArtifactHoldsTest, AnArtifactTwoJobsShareStaysHeldForTheOneStillHoldingIt) {
  // A ball inked twice: the first job FAILED, the second runs and passes; the camera's images of
  // the ball are the first job's evidence and stay held until that job is released.
  const Job first = Move(Drive("s1", true, "B-same"), JobState::kFailed);
  const Job second = Drive("s2", true, "B-same");
  EXPECT_EQ(*HoldReasons(dirs_["images"], "B-same"),
            (std::vector<std::string>{absl::StrCat("job ", first.id, " FAILED"),
                                      absl::StrCat("job ", second.id, " in use")}));
  // An operator releasing the running job's artifacts drops its reasons only.
  ASSERT_TRUE(ReleaseJobArtifacts(dirs_, *store_, second).ok());
  EXPECT_EQ(*HoldReasons(dirs_["images"], "B-same"),
            std::vector<std::string>{absl::StrCat("job ", first.id, " FAILED")});
  Move(*store_->GetJob(second.id), JobState::kPassed);
  (void)Sweep();
  EXPECT_TRUE(Present("images", "B-same"));
  EXPECT_TRUE(Present("plans", "pl-s1"));
  EXPECT_FALSE(Present("plans", "pl-s2"));
  ASSERT_TRUE(ReleaseJobArtifacts(dirs_, *store_, first).ok());
  (void)Sweep();
  EXPECT_FALSE(Present("images", "B-same"));
  ExpectAll("s1", false);
}

TEST_F(ArtifactHoldsTest, AStartReleasesTheInUseHoldsOfJobsThatEndedUnreleased) {
  const Job ended = Drive("e", true);    // PASSED below behind the holding store's back
  const Job running = Drive("k", true);  // still waiting for its verdict
  const Job failed = Move(Drive("f", true), JobState::kFailed);
  // The job service stopped between recording PASSED and dropping the holds: the change is in
  // the store, the holds are on disk.
  auto plain = OpenSqliteJobStore(root_ + "/jobs.db", {.synchronous_full = false});
  ASSERT_TRUE(plain.ok()) << plain.status();
  ASSERT_TRUE((*plain)
                  ->Transition(
                      HoldsChange(ended.id, ended.version, JobState::kInspected, JobState::kPassed))
                  .ok());
  // And a hold of a job the store no longer has (a store restored from a backup).
  ASSERT_TRUE(HoldArtifact(dirs_["plans"], "pl-k", "job j-gone in use").ok());
  auto resume = store_->RecoverOnStart();
  ASSERT_TRUE(resume.ok()) << resume.status();
  ASSERT_EQ(log_.size(), 1u);
  EXPECT_EQ(log_[0], "released 6 in-use holds of jobs that ended before this start");
  EXPECT_EQ(*HoldReasons(dirs_["plans"], "pl-k"),
            std::vector<std::string>{absl::StrCat("job ", running.id, " in use")});
  (void)Sweep();
  ExpectAll("e", false);
  ExpectAll("k", true);
  ExpectAll("f", true);
  (void)failed;
}

TEST_F(ArtifactHoldsTest, ANoteChangesNoStateAndIsAnEvent) {
  const Job failed = Move(Drive("n", false), JobState::kFailed);
  TransitionRequest note = HoldsChange(failed.id, failed.version, JobState::kFailed,
                                       JobState::kFailed, "artifacts released by shift-lead");
  note.note = true;
  note.metrics_json = R"({"released_artifacts":[]})";
  auto j = store_->Transition(note);
  ASSERT_TRUE(j.ok()) << j.status();
  EXPECT_EQ(j->state, JobState::kFailed);
  EXPECT_EQ(j->reason, failed.reason);  // the job keeps why it failed
  EXPECT_EQ(j->version, failed.version + 1);
  EXPECT_EQ(nlohmann::json::parse(j->metrics_json)["released_artifacts"], nlohmann::json::array());
  auto events = store_->Events(failed.id, 0, 100);
  ASSERT_TRUE(events.ok());
  EXPECT_EQ(events->back().from, JobState::kFailed);
  EXPECT_EQ(events->back().to, JobState::kFailed);
  EXPECT_EQ(events->back().reason, "artifacts released by shift-lead");
  // A note that would change the state, and a plain FAILED → FAILED, are refused.
  note.expected_version = j->version;
  note.to = JobState::kPassed;
  EXPECT_EQ(store_->Transition(note).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(
      store_->Transition(HoldsChange(failed.id, j->version, JobState::kFailed, JobState::kFailed))
          .status()
          .code(),
      absl::StatusCode::kFailedPrecondition);
}

TEST_F(ArtifactHoldsTest, RecoveryHoldsTheJobsFoundExecuting) {
  Drive("x", false);  // left EXECUTING: the job service stopped mid-execution
  auto resume = store_->RecoverOnStart();
  ASSERT_TRUE(resume.ok()) << resume.status();
  (void)Sweep();
  ExpectAll("x", true);
}

TEST_F(ArtifactHoldsTest, HoldThatCannotBeWrittenIsLogged) {
  HoldDirs bad = dirs_;
  bad["plans"] = root_ + "/missing/plans";
  auto sqlite = OpenSqliteJobStore(root_ + "/jobs2.db", {.synchronous_full = false});
  ASSERT_TRUE(sqlite.ok());
  store_ = std::make_unique<HoldingJobStore>(*std::move(sqlite), bad,
                                             [this](absl::string_view l) { log_.emplace_back(l); });
  const Job j = Move(Drive("b", false), JobState::kFailed);
  // PLANNED and EXECUTING could not hold the plan in use, FAILED could not hold it.
  ASSERT_EQ(log_.size(), 3u);
  EXPECT_TRUE(test::Contains(log_[0], "cannot hold its artifacts in use (PLANNED)")) << log_[0];
  EXPECT_TRUE(test::Contains(log_[2], "cannot hold its artifacts (FAILED)")) << log_[2];
  EXPECT_TRUE(test::Contains(log_[2], "missing/plans")) << log_[2];
  EXPECT_TRUE(fs::exists(dirs_["scans"] + "/.holds/sc-b"));  // the others are held
  (void)j;
}

TEST(ParseHoldDirsTest, KindsAndDirectories) {
  auto d = ParseHoldDirs("scans=/data/scan/scans, images=/data/camera");
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->size(), 2u);
  EXPECT_EQ(d->at("images"), "/data/camera");
  EXPECT_TRUE(ParseHoldDirs("")->empty());
  for (const char* bad : {"uploads=/x", "scans=rel", "scans=/a,scans=/b", "scans"}) {
    const absl::Status s = ParseHoldDirs(bad).status();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_TRUE(test::Contains(s.message(), "--hold-dirs")) << bad;
  }
}

}  // namespace
}  // namespace inkcell::job
