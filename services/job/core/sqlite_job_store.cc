// The SQLite job store. One connection guarded by a mutex: SQLite serialises writers anyway, and
// one connection keeps BEGIN IMMEDIATE free of SQLITE_BUSY within the process. Other processes
// (a second job service by mistake, a backup) wait up to busy_timeout.
#include <sqlite3.h>

#include <map>
#include <mutex>
#include <random>

#include "absl/strings/str_cat.h"
#include "common/ids.h"
#include "common/status_macros.h"
#include "services/job/core/job_store.h"
#include "services/job/core/job_store_rules.h"

namespace inkcell::job {

namespace {

constexpr int kSchemaVersion = 1;

constexpr const char* kSchema = R"sql(
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL) STRICT;
CREATE TABLE IF NOT EXISTS jobs (
  n INTEGER PRIMARY KEY,
  id TEXT NOT NULL UNIQUE,
  request_id TEXT NOT NULL UNIQUE,
  ball_id TEXT NOT NULL,
  recipe TEXT NOT NULL,
  scan_path TEXT NOT NULL,
  units TEXT NOT NULL,
  state TEXT NOT NULL,
  version INTEGER NOT NULL,
  reason TEXT NOT NULL,
  metrics TEXT NOT NULL,
  created_ms INTEGER NOT NULL,
  updated_ms INTEGER NOT NULL) STRICT;
CREATE INDEX IF NOT EXISTS jobs_state ON jobs(state, n);
CREATE INDEX IF NOT EXISTS jobs_ball ON jobs(ball_id, n);
CREATE TABLE IF NOT EXISTS job_events (
  seq INTEGER PRIMARY KEY AUTOINCREMENT,
  job_id TEXT NOT NULL REFERENCES jobs(id),
  from_state TEXT,
  to_state TEXT NOT NULL,
  reason TEXT NOT NULL,
  at_ms INTEGER NOT NULL,
  version INTEGER NOT NULL) STRICT;
CREATE INDEX IF NOT EXISTS job_events_job ON job_events(job_id, seq);
CREATE TABLE IF NOT EXISTS artifacts (
  job_id TEXT NOT NULL REFERENCES jobs(id),
  kind TEXT NOT NULL,
  content BLOB NOT NULL,
  PRIMARY KEY (job_id, kind)) STRICT;
CREATE TABLE IF NOT EXISTS recipes (
  name TEXT PRIMARY KEY,
  json TEXT NOT NULL,
  version INTEGER NOT NULL) STRICT;
CREATE TABLE IF NOT EXISTS audit (
  seq INTEGER PRIMARY KEY AUTOINCREMENT,
  at_ms INTEGER NOT NULL,
  identity TEXT NOT NULL,
  role TEXT NOT NULL,
  peer TEXT NOT NULL,
  method TEXT NOT NULL,
  target TEXT NOT NULL,
  code TEXT NOT NULL,
  message TEXT NOT NULL) STRICT;
CREATE INDEX IF NOT EXISTS audit_target ON audit(target, seq);
)sql";

// A prepared statement, reset on destruction so the cached statement can be reused.
class Stmt {
 public:
  explicit Stmt(sqlite3_stmt* s) : s_(s) {}
  ~Stmt() {
    if (s_ != nullptr) {
      sqlite3_reset(s_);
      sqlite3_clear_bindings(s_);
    }
  }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;

  Stmt& Bind(int i, const std::string& v) {
    sqlite3_bind_text(s_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
    return *this;
  }
  Stmt& BindBlob(int i, const std::string& v) {
    sqlite3_bind_blob(s_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
    return *this;
  }
  Stmt& Bind(int i, std::int64_t v) {
    sqlite3_bind_int64(s_, i, v);
    return *this;
  }
  Stmt& BindNull(int i) {
    sqlite3_bind_null(s_, i);
    return *this;
  }
  /// SQLITE_ROW, SQLITE_DONE or an error code.
  int Step() { return sqlite3_step(s_); }
  std::string Text(int col) const {
    const auto* p = reinterpret_cast<const char*>(sqlite3_column_text(s_, col));
    return p == nullptr ? std::string()
                        : std::string(p, static_cast<std::size_t>(sqlite3_column_bytes(s_, col)));
  }
  std::string Blob(int col) const {
    const auto* p = static_cast<const char*>(sqlite3_column_blob(s_, col));
    return p == nullptr ? std::string()
                        : std::string(p, static_cast<std::size_t>(sqlite3_column_bytes(s_, col)));
  }
  bool IsNull(int col) const { return sqlite3_column_type(s_, col) == SQLITE_NULL; }
  std::int64_t Int(int col) const { return sqlite3_column_int64(s_, col); }

 private:
  sqlite3_stmt* s_;
};

constexpr const char* kJobColumns =
    "id, request_id, ball_id, recipe, scan_path, state, version, reason, metrics, created_ms, "
    "updated_ms, n, units";

Job JobFromRow(const Stmt& s) {
  Job j;
  j.id = s.Text(0);
  j.request_id = s.Text(1);
  j.ball_id = s.Text(2);
  j.recipe = s.Text(3);
  j.scan_path = s.Text(4);
  j.state = JobStateFromName(s.Text(5)).value_or(JobState::kFailed);
  j.version = s.Int(6);
  j.reason = s.Text(7);
  j.metrics_json = s.Text(8);
  j.created_ms = s.Int(9);
  j.updated_ms = s.Int(10);
  j.units = s.Text(12);
  return j;
}

class SqliteJobStore final : public JobStore {
 public:
  SqliteJobStore(sqlite3* db, std::string path) : db_(db), path_(std::move(path)) {}
  ~SqliteJobStore() override {
    for (auto& [sql, stmt] : cache_) sqlite3_finalize(stmt);
    sqlite3_close(db_);
  }

  absl::Status Init(const SqliteOptions& options) {
    sqlite3_busy_timeout(db_, options.busy_timeout_ms);
    INKCELL_RETURN_IF_ERROR(Exec("PRAGMA journal_mode=WAL"));
    INKCELL_RETURN_IF_ERROR(
        Exec(options.synchronous_full ? "PRAGMA synchronous=FULL" : "PRAGMA synchronous=NORMAL"));
    INKCELL_RETURN_IF_ERROR(Exec("PRAGMA foreign_keys=ON"));
    {
      absl::StatusOr<std::string> check = QuickCheck();
      if (!check.ok()) return check.status();
      if (*check != "ok") {
        return absl::FailedPreconditionError(
            absl::StrCat(path_, ": the job store is corrupt (integrity check: ", *check, ")"));
      }
    }
    INKCELL_RETURN_IF_ERROR(Exec("BEGIN IMMEDIATE"));
    absl::Status s = Exec(kSchema);
    if (s.ok()) {
      s = Exec(absl::StrCat("INSERT OR IGNORE INTO meta(key, value) VALUES ('schema_version', '",
                            kSchemaVersion, "')"));
    }
    if (s.ok()) s = Exec("COMMIT");
    if (!s.ok()) {
      (void)Exec("ROLLBACK");
      return s;
    }
    Stmt q = Prepare("SELECT value FROM meta WHERE key = 'schema_version'");
    if (q.Step() != SQLITE_ROW || q.Text(0) != std::to_string(kSchemaVersion)) {
      return absl::FailedPreconditionError(absl::StrCat(path_, ": job store schema version '",
                                                        q.Text(0), "', this build needs ",
                                                        kSchemaVersion));
    }
    return absl::OkStatus();
  }

  absl::StatusOr<CreateResult> CreateJob(const NewJob& nj) override {
    INKCELL_RETURN_IF_ERROR(CheckNewJob(nj));
    std::lock_guard<std::mutex> lock(mu_);
    return InTransaction<CreateResult>([&]() -> absl::StatusOr<CreateResult> {
      absl::StatusOr<Job> existing = JobByRequestIdLocked(nj.request_id);
      if (existing.ok()) {
        INKCELL_RETURN_IF_ERROR(CheckSameRequest(*existing, nj));
        return CreateResult{*std::move(existing), false};
      }
      if (existing.status().code() != absl::StatusCode::kNotFound) return existing.status();
      Job j = JobCreatedFrom(nj);
      for (int attempt = 0;; ++attempt) {
        j.id = NewJobId(rng_);
        Stmt ins = Prepare(
            "INSERT INTO jobs(id, request_id, ball_id, recipe, scan_path, state, version, reason, "
            "metrics, created_ms, updated_ms, units) VALUES (?,?,?,?,?,?,?,?,?,?,?,?)");
        ins.Bind(1, j.id).Bind(2, j.request_id).Bind(3, j.ball_id).Bind(4, j.recipe);
        ins.Bind(5, j.scan_path).Bind(6, std::string(JobStateName(j.state))).Bind(7, j.version);
        ins.Bind(8, j.reason).Bind(9, j.metrics_json).Bind(10, j.created_ms).Bind(11, j.updated_ms);
        ins.Bind(12, j.units);
        const int rc = ins.Step();
        if (rc == SQLITE_DONE) break;
        if (rc == SQLITE_CONSTRAINT && attempt < 3) continue;  // id collision: draw again
        return Error("insert job");
      }
      INKCELL_RETURN_IF_ERROR(
          AddEvent(j.id, std::nullopt, j.state, j.reason, j.created_ms, j.version));
      if (nj.audit) INKCELL_RETURN_IF_ERROR(AddAudit(*nj.audit, j.id));
      return CreateResult{j, true};
    });
  }

  absl::StatusOr<Job> GetJob(const std::string& job_id) override {
    std::lock_guard<std::mutex> lock(mu_);
    return JobLocked(job_id);
  }

  absl::StatusOr<Job> GetJobByRequestId(const std::string& request_id) override {
    std::lock_guard<std::mutex> lock(mu_);
    return JobByRequestIdLocked(request_id);
  }

  absl::StatusOr<JobPage> ListJobs(const JobFilter& f) override {
    std::int64_t after = 0;
    INKCELL_RETURN_IF_ERROR(CheckListFilter(f, &after));
    std::lock_guard<std::mutex> lock(mu_);
    std::string sql = absl::StrCat("SELECT ", kJobColumns, " FROM jobs WHERE n > ?1");
    if (f.state) absl::StrAppend(&sql, " AND state = ?2");
    if (!f.ball_id.empty()) absl::StrAppend(&sql, " AND ball_id = ?3");
    absl::StrAppend(&sql, " ORDER BY n LIMIT ?4");
    Stmt q = Prepare(sql);
    q.Bind(1, after);
    if (f.state) q.Bind(2, std::string(JobStateName(*f.state)));
    if (!f.ball_id.empty()) q.Bind(3, f.ball_id);
    q.Bind(4, f.page_size + 1);
    JobPage page;
    std::int64_t last_n = 0;
    int rc;
    while ((rc = q.Step()) == SQLITE_ROW) {
      if (static_cast<std::int64_t>(page.jobs.size()) == f.page_size) {
        page.next_page_token = PageTokenAfter(last_n);
        break;
      }
      page.jobs.push_back(JobFromRow(q));
      last_n = q.Int(11);
    }
    if (rc != SQLITE_ROW && rc != SQLITE_DONE) return Error("list jobs");
    return page;
  }

  absl::StatusOr<Job> Transition(const TransitionRequest& r) override {
    INKCELL_RETURN_IF_ERROR(CheckTransitionInput(r));
    std::lock_guard<std::mutex> lock(mu_);
    return InTransaction<Job>([&]() -> absl::StatusOr<Job> {
      absl::StatusOr<Job> cur = JobLocked(r.job_id);
      if (!cur.ok()) return cur.status();
      INKCELL_ASSIGN_OR_RETURN(Job j, TransitionedJob(*std::move(cur), r));
      Stmt up = Prepare(
          "UPDATE jobs SET state = ?1, version = version + 1, reason = ?2, metrics = ?3, "
          "updated_ms = ?4 WHERE id = ?5 AND version = ?6");
      up.Bind(1, std::string(JobStateName(j.state))).Bind(2, j.reason).Bind(3, j.metrics_json);
      up.Bind(4, j.updated_ms).Bind(5, j.id).Bind(6, r.expected_version);
      if (up.Step() != SQLITE_DONE) return Error("update job");
      if (sqlite3_changes(db_) != 1) return ChangedMeanwhile(r.job_id);
      j.version = r.expected_version + 1;
      INKCELL_RETURN_IF_ERROR(AddEvent(j.id, r.from, r.to, r.reason, j.updated_ms, j.version));
      for (const Artifact& a : r.artifacts) {
        Stmt ins = Prepare(
            "INSERT INTO artifacts(job_id, kind, content) VALUES (?1, ?2, ?3) "
            "ON CONFLICT(job_id, kind) DO UPDATE SET content = excluded.content");
        ins.Bind(1, j.id).Bind(2, a.kind).BindBlob(3, a.content);
        if (ins.Step() != SQLITE_DONE) return Error("store artifact");
      }
      if (r.audit) INKCELL_RETURN_IF_ERROR(AddAudit(*r.audit, j.id));
      return j;
    });
  }

  absl::StatusOr<std::vector<JobEvent>> Events(const std::string& job_id, std::int64_t after_seq,
                                               std::int64_t limit) override {
    INKCELL_RETURN_IF_ERROR(CheckEventsLimit(limit));
    std::lock_guard<std::mutex> lock(mu_);
    Stmt q = Prepare(job_id.empty()
                         ? "SELECT seq, job_id, from_state, to_state, reason, at_ms, version FROM "
                           "job_events WHERE seq > ?1 ORDER BY seq LIMIT ?3"
                         : "SELECT seq, job_id, from_state, to_state, reason, at_ms, version FROM "
                           "job_events WHERE seq > ?1 AND job_id = ?2 ORDER BY seq LIMIT ?3");
    q.Bind(1, after_seq).Bind(3, limit);
    if (!job_id.empty()) q.Bind(2, job_id);
    std::vector<JobEvent> out;
    int rc;
    while ((rc = q.Step()) == SQLITE_ROW) {
      JobEvent e;
      e.seq = q.Int(0);
      e.job_id = q.Text(1);
      if (!q.IsNull(2)) e.from = JobStateFromName(q.Text(2));
      e.to = JobStateFromName(q.Text(3)).value_or(JobState::kFailed);
      e.reason = q.Text(4);
      e.at_ms = q.Int(5);
      e.version = q.Int(6);
      out.push_back(std::move(e));
    }
    if (rc != SQLITE_DONE) return Error("read events");
    return out;
  }

  absl::StatusOr<std::string> GetArtifact(const std::string& job_id,
                                          const std::string& kind) override {
    std::lock_guard<std::mutex> lock(mu_);
    Stmt q = Prepare("SELECT content FROM artifacts WHERE job_id = ?1 AND kind = ?2");
    q.Bind(1, job_id).Bind(2, kind);
    const int rc = q.Step();
    if (rc == SQLITE_ROW) return q.Blob(0);
    if (rc != SQLITE_DONE) return Error("read artifact");
    return ArtifactNotFound(job_id, kind);
  }

  absl::StatusOr<std::vector<Job>> RecoverOnStart() override {
    std::lock_guard<std::mutex> lock(mu_);
    return InTransaction<std::vector<Job>>([&]() -> absl::StatusOr<std::vector<Job>> {
      const std::int64_t now = NowMs();
      std::vector<Job> executing;
      {
        Stmt q = Prepare(absl::StrCat("SELECT ", kJobColumns,
                                      " FROM jobs WHERE state = 'EXECUTING' ORDER BY n"));
        while (q.Step() == SQLITE_ROW) executing.push_back(JobFromRow(q));
      }
      const std::string reason = kInDoubtAfterRestartReason;
      for (const Job& j : executing) {
        Stmt up = Prepare(
            "UPDATE jobs SET state = 'IN_DOUBT', version = version + 1, reason = ?1, "
            "updated_ms = ?2 WHERE id = ?3 AND version = ?4");
        up.Bind(1, reason).Bind(2, now).Bind(3, j.id).Bind(4, j.version);
        if (up.Step() != SQLITE_DONE) return Error("mark in doubt");
        INKCELL_RETURN_IF_ERROR(
            AddEvent(j.id, JobState::kExecuting, JobState::kInDoubt, reason, now, j.version + 1));
      }
      std::vector<Job> resume;
      Stmt q = Prepare(absl::StrCat("SELECT ", kJobColumns, " FROM jobs WHERE state IN ",
                                    kResumableStatesSql, " ORDER BY n"));
      int rc;
      while ((rc = q.Step()) == SQLITE_ROW) resume.push_back(JobFromRow(q));
      if (rc != SQLITE_DONE) return Error("list jobs to resume");
      return resume;
    });
  }

  absl::StatusOr<Recipe> PutRecipe(const std::string& name, const std::string& json,
                                   const AuditRecord* audit) override {
    INKCELL_RETURN_IF_ERROR(ValidateId("recipe name", name));
    std::lock_guard<std::mutex> lock(mu_);
    return InTransaction<Recipe>([&]() -> absl::StatusOr<Recipe> {
      {
        // A replay with the same content keeps the version (the WHERE skips the update).
        Stmt up = Prepare(
            "INSERT INTO recipes(name, json, version) VALUES (?1, ?2, 1) ON CONFLICT(name) DO "
            "UPDATE SET json = excluded.json, version = version + 1 WHERE json != excluded.json");
        up.Bind(1, name).Bind(2, json);
        if (up.Step() != SQLITE_DONE) return Error("store recipe");
      }
      Stmt q = Prepare("SELECT version FROM recipes WHERE name = ?1");
      q.Bind(1, name);
      if (q.Step() != SQLITE_ROW) return Error("read recipe");
      if (audit != nullptr) INKCELL_RETURN_IF_ERROR(AddAudit(*audit, name));
      return Recipe{name, json, q.Int(0)};
    });
  }

  absl::Status AppendAudit(const AuditRecord& record) override {
    std::lock_guard<std::mutex> lock(mu_);
    return InTransaction<bool>([&]() -> absl::StatusOr<bool> {
             INKCELL_RETURN_IF_ERROR(AddAudit(record, ""));
             return true;
           })
        .status();
  }

  absl::StatusOr<AuditPage> ListAudit(const AuditFilter& f) override {
    INKCELL_RETURN_IF_ERROR(CheckAuditFilter(f));
    std::lock_guard<std::mutex> lock(mu_);
    std::string sql =
        "SELECT seq, at_ms, identity, role, peer, method, target, code, message FROM audit "
        "WHERE 1";
    if (f.cursor > 0) absl::StrAppend(&sql, f.newest_first ? " AND seq < ?1" : " AND seq > ?1");
    if (!f.target.empty()) absl::StrAppend(&sql, " AND target = ?2");
    if (f.since_ms > 0) absl::StrAppend(&sql, " AND at_ms >= ?4");
    if (f.until_ms > 0) absl::StrAppend(&sql, " AND at_ms < ?5");
    absl::StrAppend(&sql, " ORDER BY seq ", f.newest_first ? "DESC" : "ASC", " LIMIT ?3");
    Stmt q = Prepare(sql);
    if (f.cursor > 0) q.Bind(1, f.cursor);
    if (!f.target.empty()) q.Bind(2, f.target);
    q.Bind(3, f.page_size + 1);
    if (f.since_ms > 0) q.Bind(4, f.since_ms);
    if (f.until_ms > 0) q.Bind(5, f.until_ms);
    AuditPage page;
    int rc;
    while ((rc = q.Step()) == SQLITE_ROW) {
      if (static_cast<std::int64_t>(page.records.size()) == f.page_size) {
        page.next_cursor = page.records.back().seq;
        break;
      }
      AuditRecord a;
      a.seq = q.Int(0);
      a.at_ms = q.Int(1);
      a.identity = q.Text(2);
      a.role = q.Text(3);
      a.peer = q.Text(4);
      a.method = q.Text(5);
      a.target = q.Text(6);
      a.code = q.Text(7);
      a.message = q.Text(8);
      page.records.push_back(std::move(a));
    }
    if (rc != SQLITE_ROW && rc != SQLITE_DONE) return Error("read audit");
    return page;
  }

  absl::StatusOr<Recipe> GetRecipe(const std::string& name) override {
    std::lock_guard<std::mutex> lock(mu_);
    Stmt q = Prepare("SELECT json, version FROM recipes WHERE name = ?1");
    q.Bind(1, name);
    const int rc = q.Step();
    if (rc == SQLITE_ROW) return Recipe{name, q.Text(0), q.Int(1)};
    if (rc != SQLITE_DONE) return Error("read recipe");
    return RecipeNotFound(name);
  }

  absl::StatusOr<std::vector<Recipe>> ListRecipes() override {
    std::lock_guard<std::mutex> lock(mu_);
    Stmt q = Prepare("SELECT name, json, version FROM recipes ORDER BY name");
    std::vector<Recipe> out;
    int rc;
    while ((rc = q.Step()) == SQLITE_ROW) out.push_back({q.Text(0), q.Text(1), q.Int(2)});
    if (rc != SQLITE_DONE) return Error("list recipes");
    return out;
  }

  absl::StatusOr<std::vector<std::pair<std::string, std::int64_t>>> CountByState() override {
    std::lock_guard<std::mutex> lock(mu_);
    Stmt q = Prepare("SELECT state, COUNT(*) FROM jobs GROUP BY state ORDER BY state");
    std::vector<std::pair<std::string, std::int64_t>> out;
    int rc;
    while ((rc = q.Step()) == SQLITE_ROW) out.emplace_back(q.Text(0), q.Int(1));
    if (rc != SQLITE_DONE) return Error("count jobs");
    return out;
  }

 private:
  absl::Status Error(const char* what) const {
    const int code = sqlite3_extended_errcode(db_);
    const std::string msg = absl::StrCat(path_, ": ", what, ": ", sqlite3_errmsg(db_));
    switch (code & 0xff) {
      case SQLITE_BUSY:
      case SQLITE_LOCKED:
        return absl::UnavailableError(msg);
      case SQLITE_FULL:
        return absl::ResourceExhaustedError(msg);
      case SQLITE_CORRUPT:
      case SQLITE_NOTADB:
        return absl::FailedPreconditionError(msg);
      case SQLITE_CANTOPEN:
        return absl::NotFoundError(msg);
      case SQLITE_READONLY:
      case SQLITE_PERM:
        return absl::PermissionDeniedError(msg);
      default:
        return absl::InternalError(msg);
    }
  }

  absl::Status Exec(const std::string& sql) {
    char* err = nullptr;
    if (sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
      std::string e = err ? err : "";
      sqlite3_free(err);
      absl::Status s = Error("exec");
      return absl::Status(s.code(), absl::StrCat(path_, ": ", e));
    }
    return absl::OkStatus();
  }

  absl::StatusOr<std::string> QuickCheck() {
    sqlite3_stmt* s = nullptr;
    if (sqlite3_prepare_v2(db_, "PRAGMA quick_check", -1, &s, nullptr) != SQLITE_OK) {
      absl::Status e = Error("open");
      return absl::FailedPreconditionError(
          absl::StrCat(e.message(), " (not an inkcell job store?)"));
    }
    std::string out;
    if (sqlite3_step(s) == SQLITE_ROW) {
      const auto* p = reinterpret_cast<const char*>(sqlite3_column_text(s, 0));
      out = p ? p : "";
    } else {
      absl::Status e = Error("open");
      sqlite3_finalize(s);
      return absl::FailedPreconditionError(
          absl::StrCat(e.message(), " (not an inkcell job store?)"));
    }
    sqlite3_finalize(s);
    return out;
  }

  Stmt Prepare(const std::string& sql) {
    auto it = cache_.find(sql);
    if (it == cache_.end()) {
      sqlite3_stmt* s = nullptr;
      if (sqlite3_prepare_v3(db_, sql.c_str(), -1, SQLITE_PREPARE_PERSISTENT, &s, nullptr) !=
          SQLITE_OK) {
        // A statement of ours that does not prepare is a bug; step() on null reports it.
        return Stmt(nullptr);
      }
      it = cache_.emplace(sql, s).first;
    }
    return Stmt(it->second);
  }

  template <typename T, typename F>
  absl::StatusOr<T> InTransaction(F&& body) {
    INKCELL_RETURN_IF_ERROR(Exec("BEGIN IMMEDIATE"));
    absl::StatusOr<T> r = body();
    if (!r.ok()) {
      (void)Exec("ROLLBACK");
      return r;
    }
    absl::Status c = Exec("COMMIT");
    if (!c.ok()) {
      (void)Exec("ROLLBACK");
      return c;
    }
    return r;
  }

  absl::StatusOr<Job> JobLocked(const std::string& id) {
    Stmt q = Prepare(absl::StrCat("SELECT ", kJobColumns, " FROM jobs WHERE id = ?1"));
    q.Bind(1, id);
    const int rc = q.Step();
    if (rc == SQLITE_ROW) return JobFromRow(q);
    if (rc != SQLITE_DONE) return Error("read job");
    return JobNotFound(id);
  }

  absl::StatusOr<Job> JobByRequestIdLocked(const std::string& request_id) {
    Stmt q = Prepare(absl::StrCat("SELECT ", kJobColumns, " FROM jobs WHERE request_id = ?1"));
    q.Bind(1, request_id);
    const int rc = q.Step();
    if (rc == SQLITE_ROW) return JobFromRow(q);
    if (rc != SQLITE_DONE) return Error("read job");
    return RequestIdNotFound(request_id);
  }

  absl::Status AddEvent(const std::string& job_id, std::optional<JobState> from, JobState to,
                        const std::string& reason, std::int64_t at_ms, std::int64_t version) {
    Stmt ins = Prepare(
        "INSERT INTO job_events(job_id, from_state, to_state, reason, at_ms, version) "
        "VALUES (?1, ?2, ?3, ?4, ?5, ?6)");
    ins.Bind(1, job_id);
    if (from) {
      ins.Bind(2, std::string(JobStateName(*from)));
    } else {
      ins.BindNull(2);
    }
    ins.Bind(3, std::string(JobStateName(to))).Bind(4, reason).Bind(5, at_ms).Bind(6, version);
    if (ins.Step() != SQLITE_DONE) return Error("insert event");
    return absl::OkStatus();
  }

  // Inside a transaction: the audit row of the change being written.
  absl::Status AddAudit(const AuditRecord& record, const std::string& default_target) {
    const AuditRecord a = BoundedAudit(record, default_target);
    Stmt ins = Prepare(
        "INSERT INTO audit(at_ms, identity, role, peer, method, target, code, message) "
        "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)");
    ins.Bind(1, a.at_ms).Bind(2, a.identity).Bind(3, a.role).Bind(4, a.peer).Bind(5, a.method);
    ins.Bind(6, a.target).Bind(7, a.code).Bind(8, a.message);
    if (ins.Step() != SQLITE_DONE) return Error("insert audit");
    return absl::OkStatus();
  }

  std::mutex mu_;
  sqlite3* db_;
  std::string path_;
  std::map<std::string, sqlite3_stmt*> cache_;
  std::mt19937_64 rng_{std::random_device{}()};
};

}  // namespace

absl::StatusOr<std::unique_ptr<JobStore>> OpenSqliteJobStore(const std::string& path,
                                                             const SqliteOptions& options) {
  if (path.empty()) return absl::InvalidArgumentError("store path: empty");
  sqlite3* db = nullptr;
  const int rc = sqlite3_open_v2(
      path.c_str(), &db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, nullptr);
  if (rc != SQLITE_OK) {
    const std::string msg =
        absl::StrCat(path, ": cannot open the job store: ", db ? sqlite3_errmsg(db) : "no memory");
    sqlite3_close(db);
    if (rc == SQLITE_CANTOPEN) return absl::NotFoundError(msg);
    return absl::UnavailableError(msg);
  }
  auto store = std::make_unique<SqliteJobStore>(db, path);
  absl::Status s = store->Init(options);
  if (!s.ok()) return s;
  return std::unique_ptr<JobStore>(std::move(store));
}

}  // namespace inkcell::job
