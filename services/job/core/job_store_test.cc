// The JobStore contract, run against every backend: SQLite (a file in a temp dir) and
// PostgreSQL (a database of its own per test on the one throwaway server of this binary,
// postgres_test_server.h; skipped, saying so, where the PostgreSQL binaries are not installed).
// Then what only the PostgreSQL store has: cells sharing one database, schema migrations.
#include "services/job/core/job_store.h"

#include <signal.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <thread>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "services/job/core/audit_record.h"
#include "services/job/core/open_job_store.h"
#include "services/job/core/postgres_job_store.h"
#include "services/job/core/postgres_test_server.h"

namespace inkcell::job {
namespace {

namespace fs = std::filesystem;

TransitionRequest Tr(std::string id, std::int64_t version, JobState from, JobState to,
                     std::string reason, std::string metrics = "",
                     std::vector<Artifact> artifacts = {}) {
  TransitionRequest t;
  t.job_id = std::move(id);
  t.expected_version = version;
  t.from = from;
  t.to = to;
  t.reason = std::move(reason);
  t.metrics_json = std::move(metrics);
  t.artifacts = std::move(artifacts);
  return t;
}

enum class Backend { kSqlite, kPostgres };

std::string TestName() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = std::string(info->test_suite_name()) + "_" + info->name();
  for (char& c : name) {
    if (c == '/') c = '_';
  }
  return name;
}

PostgresOptions Cell(const std::string& cell) {
  PostgresOptions o;
  o.cell = cell;
  return o;
}

// Sets pg_ to the PostgreSQL server of this binary; skips the test when the server binaries are
// not installed or this build has no PostgreSQL store (libpqxx was not found).
#define INKCELL_PG_SERVER()                                                                 \
  do {                                                                                      \
    if (!PostgresJobStoreAvailable()) GTEST_SKIP() << "this build has no PostgreSQL store"; \
    absl::StatusOr<PostgresTestServer*> pg = PostgresTestServer::Shared();                  \
    if (absl::IsUnimplemented(pg.status())) GTEST_SKIP() << pg.status().message();          \
    ASSERT_TRUE(pg.ok()) << pg.status();                                                    \
    pg_ = *pg;                                                                              \
  } while (false)

class JobStoreTest : public ::testing::TestWithParam<Backend> {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("inkcell_job_store_" + std::to_string(::getpid()) + "_" + TestName());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    path_ = (dir_ / "cell.db").string();
    if (GetParam() == Backend::kPostgres) {
      // One database for the contract tests, a cell of its own per test: cells isolate
      // everything a store sees, and a database is made (and migrated) once, not per test.
      INKCELL_PG_SERVER();
      static int tests = 0;
      static absl::StatusOr<std::string> shared = pg_->CreateDatabase("contract");
      ASSERT_TRUE(shared.ok()) << shared.status();
      uri_ = *shared;
      cell_ = absl::StrCat("cell-", ++tests);
    }
  }
  void TearDown() override { fs::remove_all(dir_); }

  // The store of the test's backend: the SQLite file, or the test's cell of the database.
  absl::StatusOr<std::unique_ptr<JobStore>> OpenStore() {
    if (GetParam() == Backend::kPostgres) return OpenPostgresJobStore(uri_, Cell(cell_));
    return OpenSqliteJobStore(path_, {});
  }
  std::unique_ptr<JobStore> Open() {
    auto s = OpenStore();
    EXPECT_TRUE(s.ok()) << s.status();
    return s.ok() ? *std::move(s) : nullptr;
  }

  // SQL run on the test's store from outside it (a second connection): sets up faults.
  absl::Status RawSql(const std::string& sql) {
    if (GetParam() == Backend::kPostgres) return pg_->Sql(uri_, sql).status();
    sqlite3* db = nullptr;
    if (sqlite3_open(path_.c_str(), &db) != SQLITE_OK) {
      sqlite3_close(db);
      return absl::InternalError("open " + path_);
    }
    char* err = nullptr;
    const int rc = sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &err);
    const std::string why = err != nullptr ? err : "";
    sqlite3_free(err);
    sqlite3_close(db);
    return rc == SQLITE_OK ? absl::OkStatus() : absl::InternalError(why);
  }
  // The PostgreSQL trigger (and function) name of FailInserts: one per table and test cell.
  std::string PgTrigger(const std::string& table) const {
    std::string fn = "fail_" + table + "_" + cell_;
    for (char& c : fn) {
      if (c == '-') c = '_';
    }
    return fn;
  }
  // Makes every insert into `table` by this test's store fail, as a full disk would.
  absl::Status FailInserts(const std::string& table) {
    const std::string name = "fail_" + table;
    if (GetParam() == Backend::kSqlite) {
      return RawSql("CREATE TRIGGER " + name + " BEFORE INSERT ON " + table +
                    " BEGIN SELECT RAISE(ABORT, 'disk full (test)'); END");
    }
    const std::string fn = PgTrigger(table);
    return RawSql("CREATE FUNCTION " + fn +
                  "() RETURNS trigger AS $$ BEGIN RAISE EXCEPTION 'disk full (test)'; END $$ "
                  "LANGUAGE plpgsql; CREATE TRIGGER " +
                  fn + " BEFORE INSERT ON " + table + " FOR EACH ROW WHEN (NEW.cell = '" + cell_ +
                  "') EXECUTE FUNCTION " + fn + "()");
  }
  absl::Status StopFailingInserts(const std::string& table) {
    const std::string name = "fail_" + table;
    if (GetParam() == Backend::kSqlite) return RawSql("DROP TRIGGER " + name);
    const std::string fn = PgTrigger(table);
    return RawSql("DROP TRIGGER " + fn + " ON " + table + "; DROP FUNCTION " + fn + "()");
  }

  static AuditRecord Who(const std::string& method, const std::string& message) {
    AuditRecord a;
    a.identity = "shift-lead";
    a.role = "operator";
    a.peer = "ipv4:10.0.0.7:51234";
    a.method = method;
    a.message = message;
    return a;
  }

  static NewJob Ball(const std::string& n) {
    NewJob j;
    j.request_id = "req-" + n;
    j.ball_id = "B-" + n;
    j.recipe = "size7";
    return j;
  }

  fs::path dir_;
  std::string path_;
  PostgresTestServer* pg_ = nullptr;
  std::string uri_;   // PostgreSQL: the contract tests' database
  std::string cell_;  // ... and the test's cell in it
};

TEST_P(JobStoreTest, SameRequestIdHundredTimesMakesOneJob) {
  auto store = Open();
  std::string id;
  for (int i = 0; i < 100; ++i) {
    auto r = store->CreateJob(Ball("1"));
    ASSERT_TRUE(r.ok()) << r.status();
    EXPECT_EQ(r->created, i == 0);
    if (i == 0) id = r->job.id;
    EXPECT_EQ(r->job.id, id);
  }
  auto page = store->ListJobs({});
  ASSERT_TRUE(page.ok());
  EXPECT_EQ(page->jobs.size(), 1u);
  auto events = store->Events(id, 0);
  ASSERT_TRUE(events.ok());
  EXPECT_EQ(events->size(), 1u);  // one creation event, not 100
}

TEST_P(JobStoreTest, ConcurrentCreatesWithOneRequestIdMakeOneJob) {
  auto store = Open();
  std::vector<std::thread> threads;
  std::vector<std::string> ids(8);
  for (int t = 0; t < 8; ++t) {
    threads.emplace_back([&, t] {
      auto r = store->CreateJob(Ball("same"));
      if (r.ok()) ids[t] = r->job.id;
    });
  }
  for (auto& t : threads) t.join();
  for (const auto& id : ids) EXPECT_EQ(id, ids[0]);
  EXPECT_EQ(store->ListJobs({})->jobs.size(), 1u);
}

TEST_P(JobStoreTest, RequestIdReusedForAnotherBallIsRefused) {
  auto store = Open();
  ASSERT_TRUE(store->CreateJob(Ball("1")).ok());
  NewJob other = Ball("1");
  other.ball_id = "B-2";
  auto r = store->CreateJob(other);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kAlreadyExists);
  EXPECT_NE(r.status().message().find("req-1"), std::string::npos) << r.status();
}

TEST_P(JobStoreTest, MissingOrMalformedFieldsAreNamed) {
  auto store = Open();
  NewJob j = Ball("1");
  j.request_id = "";
  auto r = store->CreateJob(j);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("request_id"), std::string::npos);
  j = Ball("1");
  j.ball_id = "has space";
  r = store->CreateJob(j);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("ball_id"), std::string::npos);
  j = Ball("1");
  j.units = "inches";
  r = store->CreateJob(j);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("units"), std::string::npos);
  j = Ball("1");
  j.recipe = std::string(200, 'x');
  EXPECT_EQ(store->CreateJob(j).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(store->ListJobs({})->jobs.empty());  // nothing half-written
}

TEST_P(JobStoreTest, TransitionsAreCompareAndSetWithOneEventEach) {
  auto store = Open();
  Job j = store->CreateJob(Ball("1"))->job;
  TransitionRequest t = Tr(j.id, j.version, JobState::kRegistered, JobState::kScanned, "scanned");
  t.metrics_json = R"({"fit_rms_mm":0.03})";
  t.artifacts.push_back({"scan", R"({"radius_mm":110.2})"});
  auto after = store->Transition(t);
  ASSERT_TRUE(after.ok()) << after.status();
  EXPECT_EQ(after->state, JobState::kScanned);
  EXPECT_EQ(after->version, j.version + 1);
  // Replaying the same request (stale version) is ABORTED and changes nothing.
  EXPECT_EQ(store->Transition(t).status().code(), absl::StatusCode::kAborted);
  // Wrong from-state.
  TransitionRequest wrong = Tr(j.id, after->version, JobState::kPlanned, JobState::kExecuting, "");
  EXPECT_EQ(store->Transition(wrong).status().code(), absl::StatusCode::kFailedPrecondition);
  // Illegal jump.
  TransitionRequest jump = Tr(j.id, after->version, JobState::kScanned, JobState::kPassed, "");
  EXPECT_EQ(store->Transition(jump).status().code(), absl::StatusCode::kFailedPrecondition);
  // Unknown job.
  TransitionRequest none = Tr("J-nope", 1, JobState::kRegistered, JobState::kScanned, "");
  EXPECT_EQ(store->Transition(none).status().code(), absl::StatusCode::kNotFound);
  // Merged metrics and stored artifact.
  TransitionRequest plan =
      Tr(j.id, after->version, JobState::kScanned, JobState::kPlanned, "planned");
  plan.metrics_json = R"({"curves":5})";
  auto planned = store->Transition(plan);
  ASSERT_TRUE(planned.ok());
  EXPECT_EQ(planned->metrics_json, R"({"curves":5,"fit_rms_mm":0.03})");
  EXPECT_EQ(*store->GetArtifact(j.id, "scan"), R"({"radius_mm":110.2})");
  EXPECT_EQ(store->GetArtifact(j.id, "plan").status().code(), absl::StatusCode::kNotFound);
  auto events = store->Events(j.id, 0);
  ASSERT_TRUE(events.ok());
  ASSERT_EQ(events->size(), 3u);
  EXPECT_FALSE((*events)[0].from.has_value());
  EXPECT_EQ((*events)[1].to, JobState::kScanned);
  EXPECT_EQ((*events)[2].version, planned->version);
  // Bad metrics: refused before anything is written.
  TransitionRequest bad = Tr(j.id, planned->version, JobState::kPlanned, JobState::kExecuting, "");
  bad.metrics_json = "[1,2]";
  EXPECT_EQ(store->Transition(bad).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store->GetJob(j.id)->state, JobState::kPlanned);
}

// Every change carries its audit row, written with it; a refusal is appended on its own; the
// trail reads back exactly, newest or oldest first, per job, in pages.
TEST_P(JobStoreTest, AuditRowsAreWrittenWithTheirChangesAndReadBackExactly) {
  auto store = Open();
  NewJob nj = Ball("1");
  nj.audit = Who("CreateJob", "created");
  nj.audit->identity = "mes-1";
  nj.audit->role = "mes";
  Job j = store->CreateJob(nj)->job;
  // A replay writes nothing (its caller appends that it changed nothing).
  ASSERT_FALSE(store->CreateJob(nj)->created);
  AuditRecord refused = Who("ResolveInDoubt", "job is REGISTERED, not IN_DOUBT");
  refused.target = j.id;
  refused.code = "FAILED_PRECONDITION";
  ASSERT_TRUE(store->AppendAudit(refused).ok());
  TransitionRequest cancel =
      Tr(j.id, j.version, JobState::kRegistered, JobState::kCancelled, "cancelled");
  cancel.audit = Who("CancelJob", "cancelled");
  ASSERT_TRUE(store->Transition(cancel).ok());
  AuditRecord recipe = Who("CreateRecipe", "stored");
  recipe.role = "admin";
  ASSERT_TRUE(store->PutRecipe("size7-slow", "{}", &recipe).ok());
  // A control character and an overlong message are made safe, never refused.
  AuditRecord odd = Who("CancelJob", std::string(5000, 'm'));
  odd.identity = "evil\nname";
  odd.code = "INVALID_ARGUMENT";
  ASSERT_TRUE(store->AppendAudit(odd).ok());

  AuditFilter newest;
  auto page = store->ListAudit(newest);
  ASSERT_TRUE(page.ok()) << page.status();
  ASSERT_EQ(page->records.size(), 5u);
  EXPECT_EQ(page->next_cursor, 0);
  const std::vector<AuditRecord>& r = page->records;
  // Newest first: method, target, who, code.
  auto row = [](const AuditRecord& a) {
    return absl::StrCat(a.method, "|", a.target, "|", a.identity, "|", a.role, "|", a.peer, "|",
                        a.code, "|", a.message.substr(0, 40));
  };
  EXPECT_EQ(row(r[4]),
            absl::StrCat("CreateJob|", j.id, "|mes-1|mes|ipv4:10.0.0.7:51234|OK|created"));
  EXPECT_EQ(row(r[3]), absl::StrCat("ResolveInDoubt|", j.id,
                                    "|shift-lead|operator|ipv4:10.0.0.7:51234|FAILED_PRECONDITION|"
                                    "job is REGISTERED, not IN_DOUBT"));
  EXPECT_EQ(row(r[2]), absl::StrCat("CancelJob|", j.id,
                                    "|shift-lead|operator|ipv4:10.0.0.7:51234|OK|cancelled"));
  EXPECT_EQ(row(r[1]), "CreateRecipe|size7-slow|shift-lead|admin|ipv4:10.0.0.7:51234|OK|stored");
  EXPECT_EQ(r[0].identity, "evil?name");
  EXPECT_EQ(r[0].target, "");
  EXPECT_LT(r[0].message.size(), kMaxAuditMessageBytes + 40);
  for (std::size_t i = 0; i + 1 < r.size(); ++i) {
    EXPECT_GT(r[i].seq, r[i + 1].seq);
    EXPECT_GE(r[i].at_ms, r[i + 1].at_ms);
    EXPECT_GT(r[i].at_ms, 0);
  }
  // One job's rows, oldest first, two per page.
  AuditFilter of_job;
  of_job.target = j.id;
  of_job.newest_first = false;
  of_job.page_size = 2;
  auto first = store->ListAudit(of_job);
  ASSERT_TRUE(first.ok());
  ASSERT_EQ(first->records.size(), 2u);
  EXPECT_EQ(first->records[0].method, "CreateJob");
  EXPECT_EQ(first->records[1].method, "ResolveInDoubt");
  ASSERT_NE(first->next_cursor, 0);
  of_job.cursor = first->next_cursor;
  auto second = store->ListAudit(of_job);
  ASSERT_TRUE(second.ok());
  ASSERT_EQ(second->records.size(), 1u);
  EXPECT_EQ(second->records[0].method, "CancelJob");
  EXPECT_EQ(second->next_cursor, 0);
  // Newest first from a cursor: the rows below it.
  AuditFilter older;
  older.cursor = r[1].seq;
  auto below = store->ListAudit(older);
  ASSERT_TRUE(below.ok());
  ASSERT_EQ(below->records.size(), 3u);
  EXPECT_EQ(below->records[0].seq, r[2].seq);
  AuditFilter bad;
  bad.page_size = 0;
  EXPECT_EQ(store->ListAudit(bad).status().code(), absl::StatusCode::kInvalidArgument);
  bad.page_size = 10;
  bad.cursor = -1;
  EXPECT_EQ(store->ListAudit(bad).status().code(), absl::StatusCode::kInvalidArgument);
}

// The trail read in a time window [since_ms, until_ms), alone or with a job and pages; an empty
// or negative window is refused.
TEST_P(JobStoreTest, AuditReadsATimeWindow) {
  auto store = Open();
  for (std::int64_t at : {1000, 2000, 3000, 4000, 5000}) {
    AuditRecord a = Who("CancelJob", absl::StrCat("at ", at));
    a.at_ms = at;
    a.target = at % 2000 == 0 ? "J-even" : "J-odd";
    ASSERT_TRUE(store->AppendAudit(a).ok());
  }
  auto messages = [&](const AuditFilter& f) {
    std::vector<std::string> m;
    auto page = store->ListAudit(f);
    EXPECT_TRUE(page.ok()) << page.status();
    if (page.ok()) {
      for (const AuditRecord& a : page->records) m.push_back(a.message);
    }
    return m;
  };
  using V = std::vector<std::string>;
  AuditFilter f;
  f.since_ms = 2000;
  f.until_ms = 4000;
  EXPECT_EQ(messages(f), (V{"at 3000", "at 2000"}));
  f.until_ms = 0;
  EXPECT_EQ(messages(f), (V{"at 5000", "at 4000", "at 3000", "at 2000"}));
  f.since_ms = 0;
  f.until_ms = 3000;
  EXPECT_EQ(messages(f), (V{"at 2000", "at 1000"}));
  f.since_ms = 5001;
  f.until_ms = 0;
  EXPECT_EQ(messages(f), V{});
  // With a job, oldest first, one per page.
  AuditFilter g;
  g.target = "J-odd";
  g.since_ms = 2000;
  g.newest_first = false;
  g.page_size = 1;
  auto first = store->ListAudit(g);
  ASSERT_TRUE(first.ok()) << first.status();
  ASSERT_EQ(first->records.size(), 1u);
  EXPECT_EQ(first->records[0].message, "at 3000");
  g.cursor = first->next_cursor;
  EXPECT_EQ(messages(g), V{"at 5000"});
  AuditFilter bad;
  bad.since_ms = 3000;
  bad.until_ms = 3000;
  EXPECT_EQ(store->ListAudit(bad).status().code(), absl::StatusCode::kInvalidArgument);
  bad.until_ms = 0;
  bad.since_ms = -1;
  EXPECT_EQ(store->ListAudit(bad).status().code(), absl::StatusCode::kInvalidArgument);
  bad.since_ms = 0;
  bad.until_ms = -5;
  EXPECT_EQ(store->ListAudit(bad).status().code(), absl::StatusCode::kInvalidArgument);
}

// A change whose audit row cannot be written is not made, and an audit row whose change cannot
// be written is not kept: the two are one transaction.
TEST_P(JobStoreTest, AFailedWriteLeavesNeitherTheChangeNorItsAuditRow) {
  auto store = Open();
  NewJob nj = Ball("1");
  nj.audit = Who("CreateJob", "created");
  Job j = store->CreateJob(nj)->job;
  auto audit_rows = [&]() -> std::size_t {
    AuditFilter f;
    auto p = store->ListAudit(f);
    EXPECT_TRUE(p.ok()) << p.status();
    return p.ok() ? p->records.size() : 0;
  };
  ASSERT_EQ(audit_rows(), 1u);

  // The audit insert fails: no cancel, no event, no new job, no recipe.
  ASSERT_TRUE(FailInserts("audit").ok());
  TransitionRequest cancel =
      Tr(j.id, j.version, JobState::kRegistered, JobState::kCancelled, "cancelled");
  cancel.audit = Who("CancelJob", "cancelled");
  EXPECT_FALSE(store->Transition(cancel).ok());
  EXPECT_EQ(store->GetJob(j.id)->state, JobState::kRegistered);
  EXPECT_EQ(store->GetJob(j.id)->version, j.version);
  EXPECT_EQ(store->Events(j.id, 0)->size(), 1u);
  NewJob second = Ball("2");
  second.audit = Who("CreateJob", "created");
  EXPECT_FALSE(store->CreateJob(second).ok());
  EXPECT_EQ(store->GetJobByRequestId(second.request_id).status().code(),
            absl::StatusCode::kNotFound);
  AuditRecord recipe = Who("CreateRecipe", "stored");
  EXPECT_FALSE(store->PutRecipe("size7-slow", "{}", &recipe).ok());
  EXPECT_EQ(store->GetRecipe("size7-slow").status().code(), absl::StatusCode::kNotFound);
  ASSERT_TRUE(StopFailingInserts("audit").ok());
  EXPECT_EQ(audit_rows(), 1u);

  // The event insert fails: the transition and its audit row are both rolled back.
  ASSERT_TRUE(FailInserts("job_events").ok());
  EXPECT_FALSE(store->Transition(cancel).ok());
  EXPECT_EQ(store->GetJob(j.id)->state, JobState::kRegistered);
  EXPECT_EQ(audit_rows(), 1u);
  ASSERT_TRUE(StopFailingInserts("job_events").ok());

  // And with the store healthy again the same change goes through with its row.
  ASSERT_TRUE(store->Transition(cancel).ok());
  EXPECT_EQ(store->GetJob(j.id)->state, JobState::kCancelled);
  EXPECT_EQ(audit_rows(), 2u);
}

TEST_P(JobStoreTest, ListFiltersAndPages) {
  auto store = Open();
  std::vector<std::string> ids;
  for (int i = 0; i < 25; ++i) ids.push_back(store->CreateJob(Ball(std::to_string(i)))->job.id);
  for (int i = 0; i < 25; i += 5) {
    Job j = *store->GetJob(ids[i]);
    ASSERT_TRUE(store
                    ->Transition(Tr(j.id, j.version, JobState::kRegistered, JobState::kCancelled,
                                    "operator"))
                    .ok());
  }
  JobFilter f;
  f.page_size = 10;
  std::vector<std::string> seen;
  while (true) {
    auto page = store->ListJobs(f);
    ASSERT_TRUE(page.ok()) << page.status();
    for (const Job& j : page->jobs) seen.push_back(j.id);
    if (page->next_page_token.empty()) break;
    f.page_token = page->next_page_token;
  }
  EXPECT_EQ(seen, ids);  // every job once, oldest first
  JobFilter cancelled;
  cancelled.state = JobState::kCancelled;
  EXPECT_EQ(store->ListJobs(cancelled)->jobs.size(), 5u);
  JobFilter ball;
  ball.ball_id = "B-7";
  auto one = store->ListJobs(ball);
  ASSERT_EQ(one->jobs.size(), 1u);
  EXPECT_EQ(one->jobs[0].id, ids[7]);
  JobFilter bad;
  bad.page_size = 0;
  EXPECT_EQ(store->ListJobs(bad).status().code(), absl::StatusCode::kInvalidArgument);
  bad.page_size = 10;
  bad.page_token = "garbage";
  EXPECT_EQ(store->ListJobs(bad).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_P(JobStoreTest, RestartTurnsExecutingIntoInDoubtAndResumesTheRest) {
  std::string executing_id, planned_id, passed_id;
  {
    auto store = Open();
    auto walk = [&](const std::string& n, JobState until) {
      Job j = store->CreateJob(Ball(n))->job;
      JobState s = JobState::kRegistered;
      while (s != until) {
        JobState next = NextStageState(s).value_or(JobState::kPassed);
        j = *store->Transition(Tr(j.id, j.version, s, next, "step"));
        s = next;
      }
      return j.id;
    };
    executing_id = walk("x", JobState::kExecuting);
    planned_id = walk("p", JobState::kPlanned);
    passed_id = walk("d", JobState::kPassed);
  }
  auto store = Open();  // "restart"
  auto resume = store->RecoverOnStart();
  ASSERT_TRUE(resume.ok()) << resume.status();
  ASSERT_EQ(resume->size(), 1u);
  EXPECT_EQ((*resume)[0].id, planned_id);
  Job doubt = *store->GetJob(executing_id);
  EXPECT_EQ(doubt.state, JobState::kInDoubt);
  EXPECT_NE(doubt.reason.find("operator"), std::string::npos);
  EXPECT_EQ(store->GetJob(passed_id)->state, JobState::kPassed);
  // In doubt waits for an operator: never back to EXECUTING.
  EXPECT_FALSE(IsLegalTransition(JobState::kInDoubt, JobState::kExecuting));
  EXPECT_TRUE(store
                  ->Transition(Tr(doubt.id, doubt.version, JobState::kInDoubt, JobState::kExecuted,
                                  "operator: inked"))
                  .ok());
  // A second recovery finds nothing new.
  EXPECT_EQ(store->RecoverOnStart()->size(), 2u);  // planned + the now EXECUTED job
}

TEST_P(JobStoreTest, RecipesAreVersioned) {
  auto store = Open();
  EXPECT_EQ(store->GetRecipe("size7").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store->PutRecipe("size7", "{}", nullptr)->version, 1);
  EXPECT_EQ(store->PutRecipe("size7", R"({"ink_speed_mm_s":80})", nullptr)->version, 2);
  EXPECT_EQ(store->PutRecipe("size7", R"({"ink_speed_mm_s":80})", nullptr)->version, 2);  // replay
  EXPECT_EQ(store->GetRecipe("size7")->json, R"({"ink_speed_mm_s":80})");
  EXPECT_EQ(store->ListRecipes()->size(), 1u);
  EXPECT_EQ(store->PutRecipe("", "{}", nullptr).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST_P(JobStoreTest, BadStoresAreRefusedClearly) {
  if (GetParam() == Backend::kSqlite) {
    EXPECT_EQ(OpenSqliteJobStore((dir_ / "no/such/dir/x.db").string(), {}).status().code(),
              absl::StatusCode::kNotFound);
    const std::string junk = (dir_ / "junk.db").string();
    std::ofstream(junk) << std::string(4096, 'x');
    auto r = OpenSqliteJobStore(junk, {});
    EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition) << r.status();
    return;
  }
  // No such database; no server on that socket; a database with someone else's jobs table.
  auto r = OpenPostgresJobStore(pg_->Uri("no_such_db"), Cell("cell-1"));
  EXPECT_EQ(r.status().code(), absl::StatusCode::kNotFound) << r.status();
  r = OpenPostgresJobStore("postgresql:///x?host=" + dir_.string() + "&port=1", Cell("cell-1"));
  EXPECT_EQ(r.status().code(), absl::StatusCode::kUnavailable) << r.status();
  absl::StatusOr<std::string> foreign = pg_->CreateDatabase("foreign");
  ASSERT_TRUE(foreign.ok()) << foreign.status();
  ASSERT_TRUE(pg_->Sql(*foreign, "CREATE TABLE jobs (x INTEGER)").ok());
  r = OpenPostgresJobStore(*foreign, Cell("cell-1"));
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition) << r.status();
  EXPECT_NE(r.status().message().find("not an inkcell job store"), std::string::npos);
  // Bad arguments, named.
  r = OpenPostgresJobStore(uri_, Cell("has space"));
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("cell"), std::string::npos) << r.status();
  r = OpenPostgresJobStore("postgresql://h/db?nonsense=1", Cell("cell-1"));
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << r.status();
}

// kill -9 a writer at random moments; after each, the store opens, passes its integrity check,
// and every job's event rows agree with its version and state (nothing half-written).
TEST_P(JobStoreTest, KillNineMidWriteLeavesAConsistentStore) {
  std::mt19937 rng(20261213);
  for (int round = 0; round < 8; ++round) {
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      auto s = OpenStore();
      if (!s.ok()) ::_exit(3);
      auto& store = *s;
      for (int i = 0;; ++i) {
        NewJob nj = Ball(std::to_string(round) + "-" + std::to_string(i));
        nj.audit = Who("CreateJob", "created");
        auto c = store->CreateJob(nj);
        if (!c.ok()) ::_exit(4);
        Job j = c->job;
        for (JobState st = JobState::kRegistered; NextStageState(st);) {
          const JobState next = *NextStageState(st);
          TransitionRequest tr =
              Tr(j.id, j.version, st, next, "step", R"({"k":1})", {{"a", std::string(1000, 'z')}});
          tr.audit = Who("Step", "step");
          auto t = store->Transition(tr);
          if (!t.ok()) ::_exit(5);
          j = *t;
          st = next;
        }
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20 + rng() % 150));
    ::kill(child, SIGKILL);
    int status = 0;
    ::waitpid(child, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status)) << "writer exited by itself with " << WEXITSTATUS(status);
    auto store = Open();
    ASSERT_NE(store, nullptr);
    JobFilter all;
    all.page_size = 1000;
    auto page = store->ListJobs(all);
    ASSERT_TRUE(page.ok());
    for (const Job& j : page->jobs) {
      auto ev = store->Events(j.id, 0);
      ASSERT_TRUE(ev.ok());
      ASSERT_EQ(static_cast<std::int64_t>(ev->size()), j.version) << j.id;
      EXPECT_EQ(ev->back().to, j.state) << j.id;
      // One audit row per change, neither more nor less.
      AuditFilter f;
      f.target = j.id;
      f.page_size = 1000;
      auto audit = store->ListAudit(f);
      ASSERT_TRUE(audit.ok()) << audit.status();
      ASSERT_EQ(static_cast<std::int64_t>(audit->records.size()), j.version) << j.id;
    }
  }
}

// What only the PostgreSQL store has: one database shared by several cells, migrations, writers
// on several connections.
class PostgresJobStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    INKCELL_PG_SERVER();
    absl::StatusOr<std::string> db = pg_->CreateDatabase(TestName());
    ASSERT_TRUE(db.ok()) << db.status();
    uri_ = *db;
  }

  std::unique_ptr<JobStore> Open(const std::string& cell, int migrate_to = 0) {
    PostgresOptions o = Cell(cell);
    o.migrate_to_for_test = migrate_to;
    auto s = OpenPostgresJobStore(uri_, o);
    EXPECT_TRUE(s.ok()) << s.status();
    return s.ok() ? *std::move(s) : nullptr;
  }
  std::string Query(const std::string& sql) {
    absl::StatusOr<std::string> out = pg_->Sql(uri_, sql);
    EXPECT_TRUE(out.ok()) << out.status();
    return out.value_or("");
  }

  PostgresTestServer* pg_ = nullptr;
  std::string uri_;
};

NewJob Ball(const std::string& n) {
  NewJob j;
  j.request_id = "req-" + n;
  j.ball_id = "B-" + n;
  return j;
}

TEST_F(PostgresJobStoreTest, CellsSharingADatabaseSeeOnlyTheirOwnJobsUnlessAllCellsAreAsked) {
  auto a = Open("cell-a");
  auto b = Open("cell-b");
  ASSERT_NE(a, nullptr);
  ASSERT_NE(b, nullptr);
  // The same request id in two cells is two jobs: idempotency is per cell.
  auto ja = a->CreateJob(Ball("1"));
  auto jb = b->CreateJob(Ball("1"));
  ASSERT_TRUE(ja.ok() && jb.ok());
  EXPECT_TRUE(ja->created && jb->created);
  EXPECT_NE(ja->job.id, jb->job.id);
  EXPECT_EQ(ja->job.cell, "cell-a");
  ASSERT_TRUE(a->CreateJob(Ball("2")).ok());
  // B cannot read, change, list or recover A's jobs.
  EXPECT_EQ(b->GetJob(ja->job.id).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(b->GetJobByRequestId("req-2").status().code(), absl::StatusCode::kNotFound);
  TransitionRequest t = Tr(ja->job.id, 1, JobState::kRegistered, JobState::kScanned, "scanned");
  t.artifacts.push_back({"scan", "{}"});
  EXPECT_EQ(b->Transition(t).status().code(), absl::StatusCode::kNotFound);
  Job moved = *a->Transition(t);
  moved = *a->Transition(Tr(moved.id, moved.version, JobState::kScanned, JobState::kPlanned, ""));
  moved = *a->Transition(Tr(moved.id, moved.version, JobState::kPlanned, JobState::kExecuting, ""));
  EXPECT_EQ(b->GetArtifact(ja->job.id, "scan").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(*a->GetArtifact(ja->job.id, "scan"), "{}");
  EXPECT_EQ(b->ListJobs({})->jobs.size(), 1u);
  EXPECT_EQ(a->ListJobs({})->jobs.size(), 2u);
  EXPECT_TRUE(b->Events(ja->job.id, 0)->empty());
  const std::vector<JobEvent> b_events = b->Events("", 0).value_or(std::vector<JobEvent>{});
  ASSERT_EQ(b_events.size(), 1u);
  EXPECT_EQ(b_events[0].job_id, jb->job.id);
  EXPECT_EQ(a->Events("", 0)->size(), 5u);  // 2 creations + 3 transitions
  auto resumed = b->RecoverOnStart();       // B restarting leaves A's executing ball alone
  ASSERT_TRUE(resumed.ok());
  ASSERT_EQ(resumed->size(), 1u);
  EXPECT_EQ((*resumed)[0].id, jb->job.id);
  EXPECT_EQ(a->GetJob(ja->job.id)->state, JobState::kExecuting);
  const std::vector<std::pair<std::string, std::int64_t>> b_counts = {{"REGISTERED", 1}};
  EXPECT_EQ(*b->CountByState(), b_counts);
  // Recipes are per cell too.
  ASSERT_TRUE(a->PutRecipe("size7", R"({"ink_speed_mm_s":80})", nullptr).ok());
  EXPECT_EQ(b->GetRecipe("size7").status().code(), absl::StatusCode::kNotFound);
  EXPECT_TRUE(b->ListRecipes()->empty());
  // The plant's view: every cell's jobs, oldest first, paged, each naming its cell.
  JobFilter all;
  all.all_cells = true;
  all.page_size = 2;
  auto p1 = b->ListJobs(all);
  ASSERT_TRUE(p1.ok()) << p1.status();
  ASSERT_EQ(p1->jobs.size(), 2u);
  EXPECT_EQ(p1->jobs[0].cell, "cell-a");
  EXPECT_EQ(p1->jobs[1].cell, "cell-b");
  all.page_token = p1->next_page_token;
  auto p2 = b->ListJobs(all);
  ASSERT_TRUE(p2.ok());
  ASSERT_EQ(p2->jobs.size(), 1u);
  EXPECT_TRUE(p2->next_page_token.empty());
  JobFilter all_registered;
  all_registered.all_cells = true;
  all_registered.state = JobState::kRegistered;
  EXPECT_EQ(a->ListJobs(all_registered)->jobs.size(), 2u);  // A's 2nd ball and B's
}

TEST_F(PostgresJobStoreTest, WritersOnTwoConnectionsOfOneCellKeepCompareAndSetAndIdempotency) {
  auto s1 = Open("cell-1");
  auto s2 = Open("cell-1");
  ASSERT_NE(s1, nullptr);
  ASSERT_NE(s2, nullptr);
  // The same request id from two job services at once: one job.
  std::vector<std::string> ids(8);
  std::vector<std::thread> threads;
  for (int i = 0; i < 8; ++i) {
    threads.emplace_back([&, i] {
      auto r = (i % 2 == 0 ? s1 : s2)->CreateJob(Ball("same"));
      if (r.ok()) ids[i] = r->job.id;
    });
  }
  for (auto& t : threads) t.join();
  for (const std::string& id : ids) EXPECT_EQ(id, ids[0]);
  // The same transition from both: one wins, the other is ABORTED, one event.
  threads.clear();
  std::vector<absl::StatusCode> codes(2);
  for (int i = 0; i < 2; ++i) {
    threads.emplace_back([&, i] {
      codes[i] = (i == 0 ? s1 : s2)
                     ->Transition(Tr(ids[0], 1, JobState::kRegistered, JobState::kScanned, "scan"))
                     .status()
                     .code();
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(std::count(codes.begin(), codes.end(), absl::StatusCode::kOk), 1);
  EXPECT_EQ(std::count(codes.begin(), codes.end(), absl::StatusCode::kAborted), 1);
  EXPECT_EQ(s1->Events(ids[0], 0)->size(), 2u);
  EXPECT_EQ(s2->GetJob(ids[0])->version, 2);
}

TEST_F(PostgresJobStoreTest, MigrationsApplyOnceKeepTheJobsAndANewerSchemaIsRefused) {
  std::string id;
  {
    auto old = Open("cell-1", /*migrate_to=*/1);  // the database an older build left
    ASSERT_NE(old, nullptr);
    id = old->CreateJob(Ball("1"))->job.id;
  }
  EXPECT_EQ(Query("SELECT version FROM schema_version ORDER BY version"), "1\n");
  EXPECT_EQ(Query("SELECT to_regclass('jobs_cell_state') IS NULL"), "t\n");
  {
    auto store = Open("cell-1");
    ASSERT_NE(store, nullptr);
    EXPECT_EQ(store->GetJob(id)->ball_id, "B-1");
  }
  EXPECT_EQ(Query("SELECT version FROM schema_version ORDER BY version"), "1\n2\n3\n");
  EXPECT_EQ(Query("SELECT to_regclass('jobs_cell_state') IS NULL"), "f\n");
  EXPECT_EQ(Query("SELECT to_regclass('audit') IS NULL"), "f\n");
  // Several job services starting at once on a fresh database: each migration applied once.
  ASSERT_TRUE(
      pg_->Sql(uri_, "DROP TABLE artifacts, job_events, jobs, recipes, audit, schema_version")
          .ok());
  std::vector<std::thread> threads;
  std::vector<absl::Status> opened(4);
  for (int i = 0; i < 4; ++i) {
    threads.emplace_back([&, i] {
      opened[i] = OpenPostgresJobStore(uri_, Cell("cell-" + std::to_string(i))).status();
    });
  }
  for (auto& t : threads) t.join();
  for (const absl::Status& s : opened) EXPECT_TRUE(s.ok()) << s;
  EXPECT_EQ(Query("SELECT version FROM schema_version ORDER BY version"), "1\n2\n3\n");
  // A database a newer build migrated is refused, saying which version it is.
  ASSERT_TRUE(pg_->Sql(uri_, "INSERT INTO schema_version VALUES (99, 0, 'from the future')").ok());
  auto newer = OpenPostgresJobStore(uri_, Cell("cell-1"));
  EXPECT_EQ(newer.status().code(), absl::StatusCode::kFailedPrecondition) << newer.status();
  EXPECT_TRUE(absl::StrContains(newer.status().message(), "schema version 99")) << newer.status();
}

TEST_F(PostgresJobStoreTest, TheStoreFlagPicksTheBackendAndNamesWhatIsMissing) {
  // postgresql:// needs a cell; a cell with an SQLite file is refused, not ignored.
  auto r = OpenJobStore(uri_, "");
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(absl::StrContains(r.status().message(), "--cell")) << r.status();
  r = OpenJobStore(uri_, "cell-7");
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ((*r)->CreateJob(Ball("1"))->job.cell, "cell-7");
  const fs::path dir = fs::temp_directory_path() / ("inkcell_open_store_" + TestName());
  fs::create_directories(dir);
  EXPECT_EQ(OpenJobStore((dir / "a.db").string(), "cell-7").status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(OpenJobStore((dir / "a.db").string(), "").ok());
  EXPECT_TRUE(OpenJobStore("sqlite:" + (dir / "b.db").string(), "").ok());
  EXPECT_TRUE(fs::exists(dir / "b.db"));
  fs::remove_all(dir);
  EXPECT_EQ(OpenJobStore("", "").status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(PostgresUriTest, PasswordsNeverReachAMessage) {
  EXPECT_EQ(RedactPostgresUri("postgresql://jobd:s3cret@db.plant:5432/inkcell"),
            "postgresql://jobd:***@db.plant:5432/inkcell");
  EXPECT_EQ(RedactPostgresUri("postgresql:///inkcell?host=/run/pg&password=s3cret&user=jobd"),
            "postgresql:///inkcell?host=/run/pg&password=***&user=jobd");
  EXPECT_EQ(RedactPostgresUri("postgresql://jobd@db/inkcell"), "postgresql://jobd@db/inkcell");
  auto r =
      OpenPostgresJobStore("postgresql://jobd:s3cret@/x?host=/nonexistent&bogus=1", Cell("cell-1"));
  EXPECT_FALSE(r.ok());
  EXPECT_FALSE(absl::StrContains(r.status().message(), "s3cret")) << r.status();
}

// Runs in every build: without libpqxx a postgresql:// store says so and nothing else.
TEST(PostgresUriTest, ABuildWithoutPostgresSaysSo) {
  auto r = OpenJobStore("postgresql:///x?host=/nonexistent", "cell-1");
  if (PostgresJobStoreAvailable()) {
    EXPECT_EQ(r.status().code(), absl::StatusCode::kUnavailable) << r.status();
  } else {
    EXPECT_EQ(r.status().code(), absl::StatusCode::kUnimplemented) << r.status();
    EXPECT_TRUE(absl::StrContains(r.status().message(), "no PostgreSQL support")) << r.status();
  }
}

INSTANTIATE_TEST_SUITE_P(Backends, JobStoreTest,
                         ::testing::Values(Backend::kSqlite, Backend::kPostgres),
                         [](const ::testing::TestParamInfo<Backend>& p) {
                           return p.param == Backend::kSqlite ? "Sqlite" : "Postgres";
                         });

}  // namespace
}  // namespace inkcell::job
