// The planning service's store without gRPC: a plan of a processed scan is stored under
// DIR/plans/<plan_id> and read back, a repeat reuses it, errors have the codes of plan_store.h,
// a damaged stored plan is never handed on, and nothing half-written is left behind.
#include "services/planning/server/plan_store.h"

#include <stdlib.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/recipe.h"
#include "common/sha256.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "services/planning/server/stored_scan_source.h"
#include "services/scan/server/scan_store.h"
#include "sim/scan/scan_simulator.h"

namespace inkcell::planning_server {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::IsEmpty;

std::string MakeTempDir() {
  std::string templ = absl::StrCat(::testing::TempDir(), "/plan_store_test-XXXXXX");
  EXPECT_NE(::mkdtemp(templ.data()), nullptr);
  return templ;
}

// Names in `dir` (empty when it does not exist).
std::vector<std::string> Entries(const std::string& dir) {
  std::vector<std::string> out;
  if (!fs::exists(dir)) return out;
  for (const fs::directory_entry& e : fs::directory_iterator(dir)) {
    out.push_back(e.path().filename().string());
  }
  return out;
}

// Uploads and processes a simulated scan into the scan store at `scan_dir`; its scan_result_id.
std::string ProcessedScan(const std::string& scan_dir, const sim::ScanSimOptions& sim) {
  scan_server::ScanStoreOptions so;
  so.data_dir = scan_dir;
  EXPECT_TRUE(scan_server::PrepareDataDir(so).ok());
  absl::StatusOr<sim::SimulatedScan> scan = sim::SimulateScan(sim);
  EXPECT_TRUE(scan.ok()) << scan.status();
  if (!scan.ok()) return "";
  std::string bytes(scan->cloud.size() * 12, '\0');
  std::memcpy(bytes.data(), scan->cloud.points.data(), bytes.size());
  scan_server::UploadInfo u;
  u.scan_id = absl::StrCat("scan-", sim.seed, "-", sim.holder_cap_deg);
  u.point_count = scan->cloud.size();
  u.total_bytes = bytes.size();
  u.units = scan::Units::kMillimetres;
  u.sha256_hex = Sha256Hex(bytes);
  absl::StatusOr<std::unique_ptr<scan_server::UploadWriter>> w =
      scan_server::UploadWriter::Begin(so, u);
  EXPECT_TRUE(w.ok()) << w.status();
  if (!w.ok()) return "";
  EXPECT_TRUE((*w)->Append(bytes).ok());
  EXPECT_TRUE((*w)->Commit().ok());
  scan_server::ProcessRequest req;
  req.scan_id = u.scan_id;
  absl::StatusOr<scan_server::ProcessOutcome> done = scan_server::ProcessScan(so, req);
  EXPECT_TRUE(done.ok()) << done.status();
  return done.ok() ? done->scan_result_id : "";
}

class PlanStoreTest : public ::testing::Test {
 protected:
  // One processed scan for the whole suite (the scan stage is the slow part).
  static void SetUpTestSuite() {
    scan_dir_ = new std::string(MakeTempDir());
    sim::ScanSimOptions o;
    o.seed = 11;
    o.points = 200'000;
    scan_result_id_ = new std::string(ProcessedScan(*scan_dir_, o));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*scan_dir_);
    delete scan_dir_;
    delete scan_result_id_;
  }
  void SetUp() override {
    ASSERT_FALSE(scan_result_id_->empty());
    options_.data_dir = MakeTempDir();
    options_.scan_data_dir = *scan_dir_;
    ASSERT_TRUE(PreparePlanDataDir(options_).ok());
    scans_ = std::make_unique<StoredScanSource>(options_.scan_data_dir);
  }
  const ScanSource& Scans() const { return *scans_; }
  void TearDown() override { fs::remove_all(options_.data_dir); }
  std::string Plans() const { return options_.data_dir + "/plans"; }
  PlanRequest Request() const {
    PlanRequest r;
    r.scan_result_id = *scan_result_id_;
    return r;
  }

  static std::string* scan_dir_;
  static std::string* scan_result_id_;
  PlanStoreOptions options_;
  std::unique_ptr<StoredScanSource> scans_;
};
std::string* PlanStoreTest::scan_dir_ = nullptr;
std::string* PlanStoreTest::scan_result_id_ = nullptr;

TEST_F(PlanStoreTest, PlanIsStoredReadBackAndReused) {
  const absl::StatusOr<PlanOutcome> first = PlanPath(options_, Scans(), Request());
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_FALSE(first->reused);
  EXPECT_GT(first->compute_ms, 0.0);
  ASSERT_EQ(first->plan_id.size(), 35u);
  EXPECT_TRUE(absl::StartsWith(first->plan_id, "pl-"));
  EXPECT_TRUE(IsSha256Hex(first->plan_id.substr(3) + std::string(32, '0'))) << first->plan_id;
  EXPECT_EQ(first->dir, Plans() + "/" + first->plan_id);
  // Only the finished directory, holding the plan and its preview.
  EXPECT_EQ(Entries(Plans()), std::vector<std::string>{first->plan_id});
  EXPECT_GT(fs::file_size(first->dir + "/plan.json"), 1000u);
  EXPECT_GT(fs::file_size(first->dir + "/preview.png"), 1000u);
  EXPECT_EQ(first->plan["plan_id"], first->plan_id);
  EXPECT_EQ(first->plan["scan_result_id"], *scan_result_id_);
  EXPECT_EQ(first->plan["recipe"], "size5");  // the scan's recipe when none is asked for
  EXPECT_EQ(first->plan["files"]["preview_png"], "preview.png");
  EXPECT_NE(first->plan.value("complete", false), false);
  // The scan's frame, as the scan store has it.
  const absl::StatusOr<scan_server::StoredScan> scan =
      scan_server::LoadStoredScan(*scan_dir_, *scan_result_id_);
  ASSERT_TRUE(scan.ok()) << scan.status();
  EXPECT_TRUE(first->T_S_B.isApprox(scan->result.T_S_B, 1e-12));
  // What was returned is what is stored.
  std::ifstream in(first->dir + "/plan.json");
  EXPECT_EQ(nlohmann::json::parse(in), first->plan);

  // A day old when it is reused: the reuse renews its lease (a janitor keeping the newest plans
  // must not take the one a job is about to use).
  const auto day_ago = fs::file_time_type::clock::now() - std::chrono::hours(24);
  fs::last_write_time(first->dir, day_ago);
  const absl::StatusOr<PlanOutcome> again = PlanPath(options_, Scans(), Request());
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_TRUE(again->reused);
  EXPECT_GT(fs::last_write_time(first->dir), day_ago + std::chrono::hours(23));
  EXPECT_EQ(again->compute_ms, 0.0);
  EXPECT_EQ(again->plan_id, first->plan_id);
  EXPECT_EQ(again->plan, first->plan);

  // Other recipe values name another plan.
  PlanRequest faster = Request();
  absl::StatusOr<Recipe> recipe = BuiltinRecipe("size5");
  ASSERT_TRUE(recipe.ok());
  recipe->ink_speed_mm_s = 150.0;
  faster.recipe_values = *recipe;
  const absl::StatusOr<PlanOutcome> other = PlanPath(options_, Scans(), faster);
  ASSERT_TRUE(other.ok()) << other.status();
  EXPECT_NE(other->plan_id, first->plan_id);
  EXPECT_FALSE(other->reused);
  EXPECT_EQ(Entries(Plans()).size(), 2u);
}

TEST_F(PlanStoreTest, StoredPlanIsLoadedByItsId) {
  const absl::StatusOr<PlanOutcome> first = PlanPath(options_, Scans(), Request());
  ASSERT_TRUE(first.ok()) << first.status();
  const absl::StatusOr<planning::PlanArtifact> plan =
      LoadStoredPlan(options_.data_dir, first->plan_id);
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_EQ(plan->curves.size(), first->plan["curves"].size());
  EXPECT_TRUE(plan->T_S_B.isApprox(first->T_S_B, 1e-9));
  // Malformed ids never reach the file system; a well-formed unknown id is NOT_FOUND naming it.
  for (const char* bad : {"", "../plans", "pl-1/plan.json", "a b"}) {
    const absl::Status s = LoadStoredPlan(options_.data_dir, bad).status();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << bad << ": " << s;
    EXPECT_TRUE(absl::StartsWith(s.message(), "plan_id")) << s;
  }
  const absl::Status missing = LoadStoredPlan(options_.data_dir, "pl-0000").status();
  EXPECT_EQ(missing.code(), absl::StatusCode::kNotFound) << missing;
  EXPECT_EQ(missing.message(), "plan_id: no plan 'pl-0000' in " + options_.data_dir);
}

TEST_F(PlanStoreTest, RequestErrorsHaveTheirCodes) {
  PlanRequest r = Request();
  r.scan_result_id = "sr-../../etc/passwd";
  EXPECT_EQ(PlanPath(options_, Scans(), r).status().code(), absl::StatusCode::kInvalidArgument);
  r.scan_result_id = "sr-" + std::string(32, '0');
  EXPECT_EQ(PlanPath(options_, Scans(), r).status().code(), absl::StatusCode::kNotFound);
  r = Request();
  r.recipe = "size9";
  const absl::Status unknown = PlanPath(options_, Scans(), r).status();
  EXPECT_EQ(unknown.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(unknown.message(), HasSubstr("recipe: 'size9'"));
  r = Request();
  Recipe bad;
  bad.ink_speed_mm_s = 0;
  r.recipe_values = bad;
  const absl::Status values = PlanPath(options_, Scans(), r).status();
  EXPECT_EQ(values.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(values.message(), HasSubstr("recipe_values: "));
  EXPECT_THAT(Entries(Plans()), IsEmpty());

  PlanStoreOptions o;
  EXPECT_THAT(o.Validate().message(), HasSubstr("--data-dir"));
  o.data_dir = options_.data_dir;
  EXPECT_THAT(o.Validate().message(), HasSubstr("--scan-data"));
  EXPECT_EQ(PreparePlanDataDir(o).code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(PlanStoreTest, DamagedStoredPlanIsNeverHandedOn) {
  const absl::StatusOr<PlanOutcome> first = PlanPath(options_, Scans(), Request());
  ASSERT_TRUE(first.ok()) << first.status();
  const std::string path = first->dir + "/plan.json";
  nlohmann::json plan = first->plan;

  std::ofstream(path, std::ios::trunc) << plan.dump().substr(0, 100);  // cut short
  EXPECT_EQ(PlanPath(options_, Scans(), Request()).status().code(), absl::StatusCode::kDataLoss);

  nlohmann::json no_frame = plan;
  no_frame.erase("T_S_B");
  std::ofstream(path, std::ios::trunc) << no_frame.dump();
  EXPECT_EQ(PlanPath(options_, Scans(), Request()).status().code(), absl::StatusCode::kDataLoss);

  nlohmann::json incomplete = plan;
  incomplete["complete"] = false;
  std::ofstream(path, std::ios::trunc) << incomplete.dump();
  const absl::Status refused = PlanPath(options_, Scans(), Request()).status();
  EXPECT_EQ(refused.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(refused.message(), HasSubstr("plan is incomplete"));

  std::ofstream(path, std::ios::trunc) << plan.dump();
  EXPECT_TRUE(PlanPath(options_, Scans(), Request()).ok());
}

// The store knows scans only through the ScanSource: what it is handed is what it plans, and the
// source's refusals pass through.
class FakeScans final : public ScanSource {
 public:
  absl::StatusOr<PlanningScan> Load(absl::string_view id) const override {
    ++loads;
    if (id != "sr-fake") return absl::NotFoundError(absl::StrCat("scan_result_id: '", id, "'"));
    return scan;
  }
  PlanningScan scan;
  mutable int loads = 0;
};

TEST_F(PlanStoreTest, ScansComeFromTheSourceItIsGiven) {
  absl::StatusOr<PlanningScan> stored = StoredScanSource(*scan_dir_).Load(*scan_result_id_);
  ASSERT_TRUE(stored.ok()) << stored.status();
  FakeScans fake;
  fake.scan = *std::move(stored);
  fake.scan.T_S_B.translation() += Eigen::Vector3d(1, 2, 3);  // only this source says so
  PlanRequest r;
  r.scan_result_id = "sr-fake";
  const absl::StatusOr<PlanOutcome> plan = PlanPath(options_, fake, r);
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_EQ(fake.loads, 1);
  EXPECT_TRUE(plan->T_S_B.isApprox(fake.scan.T_S_B, 1e-12));
  EXPECT_EQ(plan->plan["scan_result_id"], "sr-fake");
  r.scan_result_id = "sr-other";
  EXPECT_EQ(PlanPath(options_, fake, r).status().code(), absl::StatusCode::kNotFound);
}

TEST(PlanStoreIncompleteTest, IncompletePlanIsRefusedAndNothingIsStored) {
  // The holder's cap (60°, centred on a panel) hides part of a seam: no plan can cover it.
  const std::string scan_dir = MakeTempDir();
  sim::ScanSimOptions o;
  o.seed = 11;
  o.points = 200'000;
  o.holder_cap_deg = 60;
  PlanStoreOptions options;
  options.data_dir = MakeTempDir();
  options.scan_data_dir = scan_dir;
  ASSERT_TRUE(PreparePlanDataDir(options).ok());
  PlanRequest r;
  r.scan_result_id = ProcessedScan(scan_dir, o);
  ASSERT_FALSE(r.scan_result_id.empty());
  for (int attempt = 0; attempt < 2; ++attempt) {
    const absl::Status s = PlanPath(options, StoredScanSource(scan_dir), r).status();
    EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition) << s;
    EXPECT_THAT(s.message(), HasSubstr("plan is incomplete")) << attempt;
    // No plan directory and no temporary one.
    EXPECT_THAT(Entries(options.data_dir + "/plans"), IsEmpty()) << attempt;
  }
  fs::remove_all(scan_dir);
  fs::remove_all(options.data_dir);
}

}  // namespace
}  // namespace inkcell::planning_server
