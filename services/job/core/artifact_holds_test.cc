// Holds on a failed job's artifacts (artifact_holds.h) against the stages' janitor
// (common/retention.h) on real directories: a job that ends FAILED, REJECTED or IN_DOUBT keeps
// every stage's artifact through a janitor run that removes everything else, a PASSED job's
// go, a release removes the holds and the next run takes them; --hold-dirs is checked.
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
  Job Drive(const std::string& tag, bool executed) {
    NewJob nj;
    nj.request_id = "req-" + tag;
    nj.ball_id = "B-" + tag;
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
    MakeArtifact("images", "B-" + tag);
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

TEST_F(ArtifactHoldsTest, ANoteChangesNoStateAndIsAnEvent) {
  const Job failed = Move(Drive("n", false), JobState::kFailed);
  TransitionRequest note = HoldsChange(failed.id, failed.version, JobState::kFailed,
                                       JobState::kFailed, "artifacts released by shift-lead");
  note.note = true;
  note.metrics_json = R"({"released_artifacts":[]})";
  auto j = store_->Transition(note);
  ASSERT_TRUE(j.ok()) << j.status();
  EXPECT_EQ(j->state, JobState::kFailed);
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
  ASSERT_EQ(log_.size(), 1u);
  EXPECT_TRUE(test::Contains(log_[0], "cannot hold its artifacts (FAILED)")) << log_[0];
  EXPECT_TRUE(test::Contains(log_[0], "missing/plans")) << log_[0];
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
