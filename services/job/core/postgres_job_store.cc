// The PostgreSQL job store (postgres_job_store.h). The rules that are not SQL (field checks,
// compare-and-set verdicts, metrics merge, messages) are job_store_rules.h, shared with the
// SQLite store; the statements mirror sqlite_job_store.cc with a cell condition on every one.
#include "services/job/core/postgres_job_store.h"

#include <libpq-fe.h>

#include <chrono>
#include <mutex>
#include <optional>
#include <pqxx/pqxx>
#include <random>
#include <thread>
#include <utility>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/ids.h"
#include "common/status_macros.h"
#include "services/job/core/job_store_rules.h"

namespace inkcell::job {

namespace {

// Migration N (index N - 1) brings the schema from version N - 1 to N. Never edit one that has
// shipped: add the next. Each runs in one transaction with its schema_version row.
struct Migration {
  const char* description;
  const char* sql;
};

constexpr Migration kMigrations[] = {
    {"jobs, events, artifacts and recipes, each row owned by a cell", R"sql(
CREATE TABLE jobs (
  n BIGSERIAL PRIMARY KEY,
  id TEXT NOT NULL UNIQUE,
  cell TEXT NOT NULL,
  request_id TEXT NOT NULL,
  ball_id TEXT NOT NULL,
  recipe TEXT NOT NULL,
  scan_path TEXT NOT NULL,
  units TEXT NOT NULL,
  state TEXT NOT NULL,
  version BIGINT NOT NULL,
  reason TEXT NOT NULL,
  metrics TEXT NOT NULL,
  created_ms BIGINT NOT NULL,
  updated_ms BIGINT NOT NULL,
  UNIQUE (cell, request_id));
CREATE TABLE job_events (
  seq BIGSERIAL PRIMARY KEY,
  job_id TEXT NOT NULL REFERENCES jobs(id),
  cell TEXT NOT NULL,
  from_state TEXT,
  to_state TEXT NOT NULL,
  reason TEXT NOT NULL,
  at_ms BIGINT NOT NULL,
  version BIGINT NOT NULL);
CREATE INDEX job_events_job ON job_events(job_id, seq);
CREATE TABLE artifacts (
  job_id TEXT NOT NULL REFERENCES jobs(id),
  kind TEXT NOT NULL,
  content BYTEA NOT NULL,
  PRIMARY KEY (job_id, kind));
CREATE TABLE recipes (
  cell TEXT NOT NULL,
  name TEXT NOT NULL,
  json TEXT NOT NULL,
  version BIGINT NOT NULL,
  PRIMARY KEY (cell, name));
)sql"},
    {"indexes for a cell's lists (jobs by state and by ball, events of the cell)", R"sql(
CREATE INDEX jobs_cell_n ON jobs(cell, n);
CREATE INDEX jobs_cell_state ON jobs(cell, state, n);
CREATE INDEX jobs_cell_ball ON jobs(cell, ball_id, n);
CREATE INDEX job_events_cell ON job_events(cell, seq);
)sql"},
    {"the audit trail: one row per state-changing call, each owned by a cell", R"sql(
CREATE TABLE audit (
  seq BIGSERIAL PRIMARY KEY,
  cell TEXT NOT NULL,
  at_ms BIGINT NOT NULL,
  identity TEXT NOT NULL,
  role TEXT NOT NULL,
  peer TEXT NOT NULL,
  method TEXT NOT NULL,
  target TEXT NOT NULL,
  code TEXT NOT NULL,
  message TEXT NOT NULL);
CREATE INDEX audit_cell ON audit(cell, seq);
CREATE INDEX audit_cell_target ON audit(cell, target, seq);
)sql"},
};
static_assert(std::size(kMigrations) == kPostgresSchemaVersion);

// pg_advisory_xact_lock key that serialises the migrations of cells starting at once.
constexpr std::int64_t kMigrationLockKey = 0x696e6b63656c6c;  // "inkcell"

constexpr const char* kPgJobColumns =
    "id, request_id, ball_id, recipe, scan_path, state, version, reason, metrics, created_ms, "
    "updated_ms, n, units, cell";

Job JobFromRow(const pqxx::row& r) {
  Job j;
  j.id = r[0].as<std::string>();
  j.request_id = r[1].as<std::string>();
  j.ball_id = r[2].as<std::string>();
  j.recipe = r[3].as<std::string>();
  j.scan_path = r[4].as<std::string>();
  j.state = JobStateFromName(r[5].as<std::string>()).value_or(JobState::kFailed);
  j.version = r[6].as<std::int64_t>();
  j.reason = r[7].as<std::string>();
  j.metrics_json = r[8].as<std::string>();
  j.created_ms = r[9].as<std::int64_t>();
  j.updated_ms = r[10].as<std::int64_t>();
  j.units = r[12].as<std::string>();
  j.cell = r[13].as<std::string>();
  return j;
}

// A null text parameter (pqxx sends a null const char* as SQL NULL).
const char* NullableState(std::optional<JobState> s) { return s ? JobStateName(*s) : nullptr; }

// The SQLSTATE classes that are the server's condition, not a bug of ours.
absl::Status FromSqlError(const std::string& where, const pqxx::sql_error& e) {
  const std::string state = e.sqlstate();
  const std::string msg = absl::StrCat(where, ": ", e.what(), " (SQLSTATE ", state, ")");
  if (absl::StartsWith(state, "53")) return absl::ResourceExhaustedError(msg);
  if (state == "42501") return absl::PermissionDeniedError(msg);
  if (state == "57014") return absl::DeadlineExceededError(msg);  // statement_timeout
  // Connection trouble, the server shutting down or a read-only standby: try again later.
  if (absl::StartsWith(state, "08") || absl::StartsWith(state, "57P") || state == "25006" ||
      absl::StartsWith(state, "40")) {
    return absl::UnavailableError(msg);
  }
  return absl::InternalError(msg);
}

class PostgresJobStore final : public JobStore {
 public:
  PostgresJobStore(std::string uri, std::string shown, PostgresOptions options)
      : uri_(std::move(uri)), shown_(std::move(shown)), options_(std::move(options)) {}

  absl::Status Init() {
    std::lock_guard<std::mutex> lock(mu_);
    INKCELL_RETURN_IF_ERROR(ConnectLocked());
    return MigrateLocked();
  }

  absl::StatusOr<CreateResult> CreateJob(const NewJob& nj) override {
    INKCELL_RETURN_IF_ERROR(CheckNewJob(nj));
    return Transact<
        CreateResult>("create job", [&](pqxx::work& tx) -> absl::StatusOr<CreateResult> {
      Job j = JobCreatedFrom(nj);
      j.cell = options_.cell;
      for (int attempt = 0;; ++attempt) {
        j.id = NewJobId(rng_);
        // A concurrent create with the same request id waits here for the other transaction
        // and then inserts nothing; the read below sees its job.
        const pqxx::result ins = tx.exec_params(
            "INSERT INTO jobs(id, cell, request_id, ball_id, recipe, scan_path, state, version, "
            "reason, metrics, created_ms, updated_ms, units) VALUES "
            "($1,$2,$3,$4,$5,$6,$7,$8,$9,$10,$11,$12,$13) ON CONFLICT DO NOTHING RETURNING n",
            j.id, j.cell, j.request_id, j.ball_id, j.recipe, j.scan_path, JobStateName(j.state),
            j.version, j.reason, j.metrics_json, j.created_ms, j.updated_ms, j.units);
        if (!ins.empty()) break;
        absl::StatusOr<Job> existing = JobWhere(tx, "request_id", nj.request_id);
        if (existing.ok()) {
          INKCELL_RETURN_IF_ERROR(CheckSameRequest(*existing, nj));
          return CreateResult{*std::move(existing), false};
        }
        if (attempt >= 3) return absl::InternalError("create job: no free job id after 4 draws");
        // Otherwise the id was taken (by any cell): draw again.
      }
      AddEvent(tx, j.id, std::nullopt, j.state, j.reason, j.created_ms, j.version);
      if (nj.audit) AddAudit(tx, *nj.audit, j.id);
      return CreateResult{j, true};
    });
  }

  absl::StatusOr<Job> GetJob(const std::string& job_id) override {
    return Transact<Job>("read job", [&](pqxx::work& tx) { return JobWhere(tx, "id", job_id); });
  }

  absl::StatusOr<Job> GetJobByRequestId(const std::string& request_id) override {
    return Transact<Job>("read job", [&](pqxx::work& tx) -> absl::StatusOr<Job> {
      absl::StatusOr<Job> j = JobWhere(tx, "request_id", request_id);
      if (absl::IsNotFound(j.status())) return RequestIdNotFound(request_id);
      return j;
    });
  }

  absl::StatusOr<JobPage> ListJobs(const JobFilter& f) override {
    std::int64_t after = 0;
    INKCELL_RETURN_IF_ERROR(CheckListFilter(f, &after));
    return Transact<JobPage>("list jobs", [&](pqxx::work& tx) -> absl::StatusOr<JobPage> {
      const pqxx::result rows = tx.exec_params(
          absl::StrCat("SELECT ", kPgJobColumns,
                       " FROM jobs WHERE n > $1 AND ($2::text IS NULL OR cell = $2) "
                       "AND ($3::text IS NULL OR state = $3) AND ($4::text IS NULL OR ball_id = $4)"
                       " ORDER BY n LIMIT $5"),
          after, f.all_cells ? nullptr : options_.cell.c_str(), NullableState(f.state),
          f.ball_id.empty() ? nullptr : f.ball_id.c_str(), f.page_size + 1);
      JobPage page;
      std::int64_t last_n = 0;
      for (const pqxx::row& r : rows) {
        if (static_cast<std::int64_t>(page.jobs.size()) == f.page_size) {
          page.next_page_token = PageTokenAfter(last_n);
          break;
        }
        page.jobs.push_back(JobFromRow(r));
        last_n = r[11].as<std::int64_t>();
      }
      return page;
    });
  }

  absl::StatusOr<Job> Transition(const TransitionRequest& r) override {
    INKCELL_RETURN_IF_ERROR(CheckTransitionInput(r));
    return Transact<Job>("transition", [&](pqxx::work& tx) -> absl::StatusOr<Job> {
      // The row lock makes the check and the write one step against other writers.
      absl::StatusOr<Job> cur = JobWhere(tx, "id", r.job_id, /*for_update=*/true);
      if (!cur.ok()) return cur.status();
      INKCELL_ASSIGN_OR_RETURN(Job j, TransitionedJob(*std::move(cur), r));
      const pqxx::result up = tx.exec_params(
          "UPDATE jobs SET state = $1, version = version + 1, reason = $2, metrics = $3, "
          "updated_ms = $4 WHERE id = $5 AND cell = $6 AND version = $7",
          JobStateName(j.state), j.reason, j.metrics_json, j.updated_ms, j.id, options_.cell,
          r.expected_version);
      if (up.affected_rows() != 1) return ChangedMeanwhile(r.job_id);
      j.version = r.expected_version + 1;
      AddEvent(tx, j.id, r.from, r.to, r.reason, j.updated_ms, j.version);
      for (const Artifact& a : r.artifacts) {
        tx.exec_params(
            "INSERT INTO artifacts(job_id, kind, content) VALUES ($1, $2, $3) "
            "ON CONFLICT (job_id, kind) DO UPDATE SET content = excluded.content",
            j.id, a.kind, pqxx::binarystring(a.content));
      }
      if (r.audit) AddAudit(tx, *r.audit, j.id);
      return j;
    });
  }

  absl::StatusOr<std::vector<JobEvent>> Events(const std::string& job_id, std::int64_t after_seq,
                                               std::int64_t limit) override {
    INKCELL_RETURN_IF_ERROR(CheckEventsLimit(limit));
    return Transact<std::vector<JobEvent>>(
        "read events", [&](pqxx::work& tx) -> absl::StatusOr<std::vector<JobEvent>> {
          const pqxx::result rows = tx.exec_params(
              "SELECT seq, job_id, from_state, to_state, reason, at_ms, version FROM job_events "
              "WHERE seq > $1 AND cell = $2 AND ($3::text IS NULL OR job_id = $3) "
              "ORDER BY seq LIMIT $4",
              after_seq, options_.cell, job_id.empty() ? nullptr : job_id.c_str(), limit);
          std::vector<JobEvent> out;
          out.reserve(rows.size());
          for (const pqxx::row& r : rows) {
            JobEvent e;
            e.seq = r[0].as<std::int64_t>();
            e.job_id = r[1].as<std::string>();
            if (!r[2].is_null()) e.from = JobStateFromName(r[2].as<std::string>());
            e.to = JobStateFromName(r[3].as<std::string>()).value_or(JobState::kFailed);
            e.reason = r[4].as<std::string>();
            e.at_ms = r[5].as<std::int64_t>();
            e.version = r[6].as<std::int64_t>();
            out.push_back(std::move(e));
          }
          return out;
        });
  }

  absl::StatusOr<std::string> GetArtifact(const std::string& job_id,
                                          const std::string& kind) override {
    return Transact<std::string>(
        "read artifact", [&](pqxx::work& tx) -> absl::StatusOr<std::string> {
          const pqxx::result rows = tx.exec_params(
              "SELECT a.content FROM artifacts a JOIN jobs j ON j.id = a.job_id "
              "WHERE a.job_id = $1 AND a.kind = $2 AND j.cell = $3",
              job_id, kind, options_.cell);
          if (rows.empty()) return ArtifactNotFound(job_id, kind);
          return pqxx::binarystring(rows[0][0]).str();
        });
  }

  absl::StatusOr<std::vector<Job>> RecoverOnStart() override {
    return Transact<std::vector<Job>>(
        "recover", [&](pqxx::work& tx) -> absl::StatusOr<std::vector<Job>> {
          const std::int64_t now = NowMs();
          const pqxx::result executing = tx.exec_params(
              absl::StrCat("SELECT ", kPgJobColumns,
                           " FROM jobs WHERE cell = $1 AND state = 'EXECUTING' ORDER BY n "
                           "FOR UPDATE"),
              options_.cell);
          for (const pqxx::row& row : executing) {
            const Job j = JobFromRow(row);
            tx.exec_params(
                "UPDATE jobs SET state = 'IN_DOUBT', version = version + 1, reason = $1, "
                "updated_ms = $2 WHERE id = $3 AND version = $4",
                kInDoubtAfterRestartReason, now, j.id, j.version);
            AddEvent(tx, j.id, JobState::kExecuting, JobState::kInDoubt, kInDoubtAfterRestartReason,
                     now, j.version + 1);
          }
          const pqxx::result rows = tx.exec_params(
              absl::StrCat("SELECT ", kPgJobColumns, " FROM jobs WHERE cell = $1 AND state IN ",
                           kResumableStatesSql, " ORDER BY n"),
              options_.cell);
          std::vector<Job> resume;
          for (const pqxx::row& r : rows) resume.push_back(JobFromRow(r));
          return resume;
        });
  }

  absl::StatusOr<Recipe> PutRecipe(const std::string& name, const std::string& json,
                                   const AuditRecord* audit) override {
    INKCELL_RETURN_IF_ERROR(ValidateId("recipe name", name));
    return Transact<Recipe>("store recipe", [&](pqxx::work& tx) -> absl::StatusOr<Recipe> {
      // A replay with the same content keeps the version (the WHERE skips the update).
      tx.exec_params(
          "INSERT INTO recipes(cell, name, json, version) VALUES ($1, $2, $3, 1) "
          "ON CONFLICT (cell, name) DO UPDATE SET json = excluded.json, "
          "version = recipes.version + 1 WHERE recipes.json <> excluded.json",
          options_.cell, name, json);
      const pqxx::result v = tx.exec_params(
          "SELECT version FROM recipes WHERE cell = $1 AND name = $2", options_.cell, name);
      if (v.empty()) return absl::InternalError("store recipe: the row is gone");
      if (audit != nullptr) AddAudit(tx, *audit, name);
      return Recipe{name, json, v[0][0].as<std::int64_t>()};
    });
  }

  absl::Status AppendAudit(const AuditRecord& record) override {
    return Transact<bool>("append audit",
                          [&](pqxx::work& tx) -> absl::StatusOr<bool> {
                            AddAudit(tx, record, "");
                            return true;
                          })
        .status();
  }

  absl::StatusOr<AuditPage> ListAudit(const AuditFilter& f) override {
    INKCELL_RETURN_IF_ERROR(CheckAuditFilter(f));
    return Transact<AuditPage>("read audit", [&](pqxx::work& tx) -> absl::StatusOr<AuditPage> {
      const pqxx::result rows = tx.exec_params(
          absl::StrCat("SELECT seq, at_ms, identity, role, peer, method, target, code, message, "
                       "cell FROM audit WHERE cell = $1 AND ($2::bigint = 0 OR seq ",
                       f.newest_first ? "<" : ">",
                       " $2) AND ($3::text IS NULL OR target = $3) AND ($5::bigint = 0 OR "
                       "at_ms >= $5) AND ($6::bigint = 0 OR at_ms < $6) ORDER BY seq ",
                       f.newest_first ? "DESC" : "ASC", " LIMIT $4"),
          options_.cell, f.cursor, f.target.empty() ? nullptr : f.target.c_str(), f.page_size + 1,
          f.since_ms, f.until_ms);
      AuditPage page;
      for (const pqxx::row& r : rows) {
        if (static_cast<std::int64_t>(page.records.size()) == f.page_size) {
          page.next_cursor = page.records.back().seq;
          break;
        }
        AuditRecord a;
        a.seq = r[0].as<std::int64_t>();
        a.at_ms = r[1].as<std::int64_t>();
        a.identity = r[2].as<std::string>();
        a.role = r[3].as<std::string>();
        a.peer = r[4].as<std::string>();
        a.method = r[5].as<std::string>();
        a.target = r[6].as<std::string>();
        a.code = r[7].as<std::string>();
        a.message = r[8].as<std::string>();
        a.cell = r[9].as<std::string>();
        page.records.push_back(std::move(a));
      }
      return page;
    });
  }

  absl::StatusOr<Recipe> GetRecipe(const std::string& name) override {
    return Transact<Recipe>("read recipe", [&](pqxx::work& tx) -> absl::StatusOr<Recipe> {
      const pqxx::result rows = tx.exec_params(
          "SELECT json, version FROM recipes WHERE cell = $1 AND name = $2", options_.cell, name);
      if (rows.empty()) return RecipeNotFound(name);
      return Recipe{name, rows[0][0].as<std::string>(), rows[0][1].as<std::int64_t>()};
    });
  }

  absl::StatusOr<std::vector<Recipe>> ListRecipes() override {
    return Transact<std::vector<
        Recipe>>("list recipes", [&](pqxx::work& tx) -> absl::StatusOr<std::vector<Recipe>> {
      const pqxx::result rows = tx.exec_params(
          "SELECT name, json, version FROM recipes WHERE cell = $1 ORDER BY name", options_.cell);
      std::vector<Recipe> out;
      for (const pqxx::row& r : rows) {
        out.push_back({r[0].as<std::string>(), r[1].as<std::string>(), r[2].as<std::int64_t>()});
      }
      return out;
    });
  }

  absl::StatusOr<std::vector<std::pair<std::string, std::int64_t>>> CountByState() override {
    using Counts = std::vector<std::pair<std::string, std::int64_t>>;
    return Transact<Counts>("count jobs", [&](pqxx::work& tx) -> absl::StatusOr<Counts> {
      const pqxx::result rows = tx.exec_params(
          "SELECT state, COUNT(*) FROM jobs WHERE cell = $1 GROUP BY state ORDER BY state",
          options_.cell);
      Counts out;
      for (const pqxx::row& r : rows) {
        out.emplace_back(r[0].as<std::string>(), r[1].as<std::int64_t>());
      }
      return out;
    });
  }

 private:
  absl::Status ConnectLocked() {
    try {
      conn_ = std::make_unique<pqxx::connection>(uri_);
      pqxx::nontransaction session(*conn_);
      session.exec(absl::StrCat("SET statement_timeout = ", options_.statement_timeout_ms));
      return absl::OkStatus();
    } catch (const std::exception& e) {
      conn_.reset();
      const std::string msg = absl::StrCat(shown_, ": cannot connect to the job store: ", e.what());
      if (absl::StrContains(e.what(), "does not exist")) return absl::NotFoundError(msg);
      return absl::UnavailableError(msg);
    }
  }

  // One transaction: `body` runs, then commit. A serialization failure or deadlock runs it again
  // (up to max_retries more times); a connection that broke before the commit is reopened and
  // the body run once more (nothing of it was committed). A commit whose outcome is unknown is
  // UNAVAILABLE: the next read shows what happened (a compare-and-set replay is then ABORTED).
  template <typename T, typename F>
  absl::StatusOr<T> Transact(const char* what, F&& body) {
    std::lock_guard<std::mutex> lock(mu_);
    return TransactionLocked<T>(what, body);
  }

  template <typename T, typename F>
  absl::StatusOr<T> TransactionLocked(const char* what, F& body) {
    const std::string where = absl::StrCat(shown_, ": ", what);
    bool reconnected = false;
    for (int attempt = 0;; ++attempt) {
      if (conn_ == nullptr) INKCELL_RETURN_IF_ERROR(ConnectLocked());
      try {
        pqxx::work tx(*conn_);
        absl::StatusOr<T> r = body(tx);
        if (!r.ok()) {
          tx.abort();
          return r;
        }
        tx.commit();
        return r;
      } catch (const pqxx::in_doubt_error& e) {
        conn_.reset();
        return absl::UnavailableError(
            absl::StrCat(where,
                         ": the connection broke during the commit; whether it was "
                         "recorded is unknown (read again): ",
                         e.what()));
      } catch (const pqxx::statement_completion_unknown& e) {
        conn_.reset();
        return absl::UnavailableError(
            absl::StrCat(where, ": whether it was recorded is unknown (read again): ", e.what()));
      } catch (const pqxx::transaction_rollback& e) {
        // 40001 serialization failure, 40P01 deadlock: nothing was written; run it again.
        if (attempt < options_.max_retries) {
          std::this_thread::sleep_for(std::chrono::milliseconds(5 << std::min(attempt, 6)));
          continue;
        }
        return absl::UnavailableError(
            absl::StrCat(where, ": gave up after ", attempt + 1, " attempts: ", e.what()));
      } catch (const pqxx::broken_connection& e) {
        conn_.reset();
        if (!reconnected) {
          reconnected = true;
          continue;
        }
        return absl::UnavailableError(absl::StrCat(where, ": ", e.what()));
      } catch (const pqxx::sql_error& e) {
        return FromSqlError(where, e);
      } catch (const std::exception& e) {
        return absl::InternalError(absl::StrCat(where, ": ", e.what()));
      }
    }
  }

  absl::Status MigrateLocked() {
    const int target = options_.migrate_to_for_test > 0
                           ? std::min(options_.migrate_to_for_test, kPostgresSchemaVersion)
                           : kPostgresSchemaVersion;
    // Step 0 checks what the database is and creates schema_version; step N applies migration N
    // unless another job service did meanwhile. Every step holds the migration lock.
    for (int step = 0; step <= target; ++step) {
      auto body = [&](pqxx::work& tx) -> absl::StatusOr<bool> {
        tx.exec_params("SELECT pg_advisory_xact_lock($1)", kMigrationLockKey);
        const pqxx::row reg = tx.exec1(
            "SELECT to_regclass('schema_version') IS NOT NULL, to_regclass('jobs') IS NOT NULL");
        const bool has_version = reg[0].as<bool>(), has_jobs = reg[1].as<bool>();
        if (!has_version) {
          if (has_jobs) {
            return absl::FailedPreconditionError(
                absl::StrCat(shown_,
                             ": the database has a jobs table but no schema_version: not an "
                             "inkcell job store (or one made by hand); refusing to touch it"));
          }
          tx.exec(
              "CREATE TABLE schema_version (version INTEGER PRIMARY KEY, applied_ms BIGINT NOT "
              "NULL, description TEXT NOT NULL)");
        }
        const int current =
            tx.exec1("SELECT COALESCE(MAX(version), 0) FROM schema_version")[0].as<int>();
        if (current > kPostgresSchemaVersion) {
          return absl::FailedPreconditionError(absl::StrCat(
              shown_, ": job store schema version ", current, ", this build knows up to ",
              kPostgresSchemaVersion, " (a newer inkcell-jobd migrated it; run that one)"));
        }
        if (step == 0 || current >= step) return false;
        const Migration& m = kMigrations[step - 1];
        tx.exec(m.sql);
        tx.exec_params(
            "INSERT INTO schema_version(version, applied_ms, description) VALUES ($1, $2, $3)",
            step, NowMs(), m.description);
        return true;
      };
      absl::StatusOr<bool> s = TransactionLocked<bool>("migrate", body);
      if (!s.ok()) return s.status();
    }
    return absl::OkStatus();
  }

  // The job of this cell whose `column` (id or request_id) is `value`; NOT_FOUND otherwise.
  absl::StatusOr<Job> JobWhere(pqxx::work& tx, const char* column, const std::string& value,
                               bool for_update = false) {
    const pqxx::result rows =
        tx.exec_params(absl::StrCat("SELECT ", kPgJobColumns, " FROM jobs WHERE ", column,
                                    " = $1 AND cell = $2", for_update ? " FOR UPDATE" : ""),
                       value, options_.cell);
    if (rows.empty()) return JobNotFound(value);
    return JobFromRow(rows[0]);
  }

  void AddEvent(pqxx::work& tx, const std::string& job_id, std::optional<JobState> from,
                JobState to, const std::string& reason, std::int64_t at_ms, std::int64_t version) {
    tx.exec_params(
        "INSERT INTO job_events(job_id, cell, from_state, to_state, reason, at_ms, version) "
        "VALUES ($1, $2, $3, $4, $5, $6, $7)",
        job_id, options_.cell, NullableState(from), JobStateName(to), reason, at_ms, version);
  }

  // Inside a transaction: the audit row of the change being written.
  void AddAudit(pqxx::work& tx, const AuditRecord& record, const std::string& default_target) {
    const AuditRecord a = BoundedAudit(record, default_target);
    tx.exec_params(
        "INSERT INTO audit(cell, at_ms, identity, role, peer, method, target, code, message) "
        "VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9)",
        options_.cell, a.at_ms, a.identity, a.role, a.peer, a.method, a.target, a.code, a.message);
  }

  const std::string uri_;
  const std::string shown_;  // the URI without its password, for messages
  const PostgresOptions options_;
  std::mutex mu_;
  std::unique_ptr<pqxx::connection> conn_;
  std::mt19937_64 rng_{std::random_device{}()};
};

}  // namespace

bool PostgresJobStoreAvailable() { return true; }

absl::StatusOr<std::unique_ptr<JobStore>> OpenPostgresJobStore(const std::string& uri,
                                                               const PostgresOptions& options) {
  INKCELL_RETURN_IF_ERROR(ValidateId("cell", options.cell));
  if (options.max_retries < 0 || options.max_retries > 100) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_retries: ", options.max_retries, " is outside 0–100"));
  }
  if (options.statement_timeout_ms < 1 || options.statement_timeout_ms > 3'600'000) {
    return absl::InvalidArgumentError(absl::StrCat(
        "statement_timeout_ms: ", options.statement_timeout_ms, " is outside 1–3600000"));
  }
  const std::string shown = RedactPostgresUri(uri);
  char* err = nullptr;
  PQconninfoOption* parsed = PQconninfoParse(uri.c_str(), &err);
  if (parsed == nullptr) {
    std::string why = err != nullptr ? err : "out of memory";
    PQfreemem(err);
    while (!why.empty() && why.back() == '\n') why.pop_back();
    return absl::InvalidArgumentError(
        absl::StrCat("store: '", shown, "' is not a PostgreSQL connection URI: ", why));
  }
  PQconninfoFree(parsed);
  std::string conninfo = uri;
  if (options.connect_timeout_s > 0 && !absl::StrContains(uri, "connect_timeout")) {
    // A URI takes it as a parameter, a key=value string as one more pair.
    const bool is_uri =
        absl::StartsWith(uri, "postgresql://") || absl::StartsWith(uri, "postgres://");
    absl::StrAppend(&conninfo, is_uri ? (absl::StrContains(uri, "?") ? "&" : "?") : " ",
                    "connect_timeout=", options.connect_timeout_s);
  }
  auto store = std::make_unique<PostgresJobStore>(conninfo, shown, options);
  INKCELL_RETURN_IF_ERROR(store->Init());
  return std::unique_ptr<JobStore>(std::move(store));
}

}  // namespace inkcell::job
