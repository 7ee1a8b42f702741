// What a job may be made of: where its scan may be (scan_path.h) and which recipes it can use
// (job_recipe.h).
#include <map>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "services/job/core/job_recipe.h"
#include "services/job/core/scan_path.h"

namespace inkcell::job {
namespace {

using ::testing::HasSubstr;

TEST(ScanPathTest, RelativeAndAbsolutePathsBeneathTheRootAreKept) {
  EXPECT_EQ(*ConfineScanPath("/data/scans", "B-1.ply"), "/data/scans/B-1.ply");
  EXPECT_EQ(*ConfineScanPath("/data/scans", "lot-7/./B-1.ply"), "/data/scans/lot-7/B-1.ply");
  EXPECT_EQ(*ConfineScanPath("/data/scans/", "/data/scans//lot-7/B-1.ply"),
            "/data/scans/lot-7/B-1.ply");
  EXPECT_EQ(*ConfineScanPath("/", "/tmp/x.ply"), "/tmp/x.ply");
}

TEST(ScanPathTest, PathsOutsideTheRootAreRefusedWithoutQuotingMuch) {
  for (const char* p : {"/etc/passwd", "/etc/shadow", "../etc/passwd", "a/../../etc/passwd",
                        "/data/scans/../../etc/passwd", "/data/scansX/a.ply", "/data/scans",
                        "/data/scans/", ".", "", "a\nb.ply", "/data"}) {
    const absl::StatusOr<std::string> r = ConfineScanPath("/data/scans", p);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << p;
    EXPECT_THAT(std::string(r.status().message()), HasSubstr("scan_path")) << p;
  }
  const std::string huge = "/etc/" + std::string(5000, 'p');
  const absl::StatusOr<std::string> r = ConfineScanPath("/data/scans", huge);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_LT(r.status().message().size(), 300u);
  EXPECT_EQ(ConfineScanPath("relative/root", "a.ply").status().code(),
            absl::StatusCode::kInvalidArgument);
}

// A store with only recipes.
class RecipeOnlyStore final : public JobStore {
 public:
  absl::StatusOr<CreateResult> CreateJob(const NewJob&) override { return Unimpl(); }
  absl::StatusOr<Job> GetJob(const std::string&) override { return Unimpl(); }
  absl::StatusOr<Job> GetJobByRequestId(const std::string&) override { return Unimpl(); }
  absl::StatusOr<JobPage> ListJobs(const JobFilter&) override { return Unimpl(); }
  absl::StatusOr<Job> Transition(const TransitionRequest&) override { return Unimpl(); }
  absl::StatusOr<std::vector<JobEvent>> Events(const std::string&, std::int64_t,
                                               std::int64_t) override {
    return Unimpl();
  }
  absl::StatusOr<std::string> GetArtifact(const std::string&, const std::string&) override {
    return Unimpl();
  }
  absl::StatusOr<std::vector<Job>> RecoverOnStart() override { return Unimpl(); }
  absl::StatusOr<Recipe> PutRecipe(const std::string& name, const std::string& json,
                                   const AuditRecord*) override {
    recipes_[name] = json;
    return Recipe{name, json, 1};
  }
  absl::StatusOr<Recipe> GetRecipe(const std::string& name) override {
    auto it = recipes_.find(name);
    if (it == recipes_.end()) return absl::NotFoundError("no such recipe");
    return Recipe{name, it->second, 1};
  }
  absl::StatusOr<std::vector<Recipe>> ListRecipes() override { return Unimpl(); }
  absl::Status AppendAudit(const AuditRecord&) override { return Unimpl(); }
  absl::StatusOr<AuditPage> ListAudit(const AuditFilter&) override { return Unimpl(); }
  absl::StatusOr<std::vector<std::pair<std::string, std::int64_t>>> CountByState() override {
    return Unimpl();
  }

 private:
  static absl::Status Unimpl() { return absl::UnimplementedError("not in this test"); }
  std::map<std::string, std::string> recipes_;
};

TEST(JobRecipeTest, AStoredRecipeKeepsItsOwnValuesAndRunsOnItsBuiltinBase) {
  RecipeOnlyStore store;
  inkcell::Recipe slow = *BuiltinRecipe("size7");
  slow.name = "size7-slow";
  slow.ink_speed_mm_s = 40;
  slow.min_plan_coverage = 0.995;
  slow.min_coverage = 0.97;
  slow.radius_min_mm += 0.5;  // narrower than size7's range: still its base
  ASSERT_TRUE(store.PutRecipe(slow.name, RecipeToJson(slow), nullptr).ok());
  absl::StatusOr<JobRecipe> r = ResolveJobRecipe(store, "size7-slow");
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->stored);
  EXPECT_EQ(r->base, "size7");
  EXPECT_EQ(r->values.ink_speed_mm_s, 40);
  EXPECT_EQ(r->values.min_plan_coverage, 0.995);
  EXPECT_TRUE(PassesInspection(r->values, 0.98, 0.01));
  EXPECT_FALSE(PassesInspection(r->values, 0.96, 0.01));  // size7 itself would pass this

  absl::StatusOr<JobRecipe> b = ResolveJobRecipe(store, "size5");
  ASSERT_TRUE(b.ok());
  EXPECT_FALSE(b->stored);
  EXPECT_EQ(b->base, "size5");
}

TEST(JobRecipeTest, UnknownBadOrBaselessRecipesAreRefusedWithTheReason) {
  RecipeOnlyStore store;
  EXPECT_EQ(ResolveJobRecipe(store, "nope").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(ResolveJobRecipe(store, "../size5").status().code(),
            absl::StatusCode::kInvalidArgument);
  inkcell::Recipe youth = *BuiltinRecipe("size5");
  youth.name = "youth";
  youth.radius_min_mm = 100;
  youth.radius_max_mm = 105;
  ASSERT_TRUE(store.PutRecipe(youth.name, RecipeToJson(youth), nullptr).ok());
  const absl::Status s = ResolveJobRecipe(store, "youth").status();
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(s.message()), HasSubstr("built-in base"));
  ASSERT_TRUE(store.PutRecipe("broken", R"({"ink_speed_mm_s": 1e-9})", nullptr).ok());
  EXPECT_EQ(ResolveJobRecipe(store, "broken").status().code(), absl::StatusCode::kDataLoss);
}

}  // namespace
}  // namespace inkcell::job
