// Durable job records (DESIGN.md §8): one row per ball, an event row per state change written in
// the same transaction, compare-and-set on a version, artifacts kept with the job, recipes.
// JobStore is the interface the job service uses; OpenSqliteJobStore() is the embedded default,
// OpenPostgresJobStore() (postgres_job_store.h) the store several cells share, and OpenJobStore()
// (open_job_store.h) picks one from the job service's --store.
//
//   absl::StatusOr<std::unique_ptr<JobStore>> store = OpenSqliteJobStore("cell.db", {});
//   NewJob nj;  nj.request_id = "mes-42";  nj.ball_id = "B-0042";  nj.recipe = "size7";
//   absl::StatusOr<CreateResult> c = (*store)->CreateJob(nj);          // idempotent on request_id
//   TransitionRequest t{c->job.id, c->job.version, JobState::kRegistered, JobState::kScanned};
//   t.artifacts.push_back({"scan", scan_json});
//   absl::StatusOr<Job> j = (*store)->Transition(t);                    // ABORTED on a stale
//   version
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "services/job/core/audit_record.h"
#include "services/job/core/job_state.h"

namespace inkcell::job {

/// One ball's job. Times are Unix milliseconds (UTC).
struct Job {
  std::string id;              ///< assigned by the store ("J-" + 12 hex digits, unique)
  std::string request_id;      ///< the client's idempotency key
  std::string ball_id;         ///< the plant's ball identifier
  std::string recipe;          ///< recipe name
  std::string scan_path;       ///< where the ball's scan is (file reference), may be empty
  std::string units = "auto";  ///< units of the scan file: "mm", "m" or "auto"
  JobState state = JobState::kRegistered;
  std::int64_t version = 0;         ///< incremented by every change; compare-and-set key
  std::string reason;               ///< why the last transition happened (error text for FAILED)
  std::string metrics_json = "{}";  ///< stage metrics gathered so far (fit residual, coverage…)
  std::int64_t created_ms = 0;
  std::int64_t updated_ms = 0;
  /// The cell whose job service made the job (PostgreSQL store); empty in an SQLite store,
  /// which holds one cell's jobs.
  std::string cell;
};

struct NewJob {
  std::string request_id;        ///< required, 1–128 printable ASCII characters
  std::string ball_id;           ///< required, an id (common/ids.h: never a path)
  std::string recipe = "size5";  ///< an id: a built-in or stored recipe name
  std::string scan_path;
  std::string units = "auto";  ///< "mm", "m" or "auto"
  /// Written with the job in the same transaction when the job is made (its id as the target);
  /// nothing is written for a replay (created = false): the caller appends that on its own.
  std::optional<AuditRecord> audit;
};

struct CreateResult {
  Job job;
  bool created = false;  ///< false: the request id was seen before and this is that job
};

/// One state change, as recorded.
struct JobEvent {
  std::int64_t seq = 0;  ///< store-wide increasing sequence number
  std::string job_id;
  std::optional<JobState> from;  ///< empty for the creation event
  JobState to = JobState::kRegistered;
  std::string reason;
  std::int64_t at_ms = 0;
  std::int64_t version = 0;  ///< the job's version after the change
};

struct Artifact {
  std::string kind;     ///< "scan", "plan", "trajectory", "execution", "inspection", ...
  std::string content;  ///< usually JSON; at most 64 MiB
};

struct TransitionRequest {
  std::string job_id;
  std::int64_t expected_version = 0;
  JobState from = JobState::kRegistered;
  JobState to = JobState::kRegistered;
  std::string reason;
  /// Merged into the job's metrics_json (top-level keys replace), when not empty.
  std::string metrics_json;
  /// Stored with the job in the same transaction; a kind already present is replaced.
  std::vector<Artifact> artifacts;
  /// An event without a state change (to == from == the job's state, in any state, terminal
  /// too): an operator's act recorded with the job, e.g. the release of its held artifacts.
  /// `reason` is the event's; the job keeps its own (why it is in its state).
  bool note = false;
  /// Written in the same transaction as the change (target empty: the job id).
  std::optional<AuditRecord> audit;
};

struct JobFilter {
  std::optional<JobState> state;
  std::string ball_id;           ///< exact match when not empty
  std::int64_t page_size = 100;  ///< 1–1000
  std::string page_token;        ///< from the previous page's next_page_token
  /// Every cell's jobs, not only the store's own cell's (a store shared by several cells; the
  /// plant's view). A store that holds one cell's jobs ignores it. The caller decides who may.
  bool all_cells = false;
};

struct JobPage {
  std::vector<Job> jobs;        ///< oldest first
  std::string next_page_token;  ///< empty on the last page
};

struct Recipe {
  std::string name;
  std::string json;  ///< the recipe as inkcell::RecipeToJson writes it
  std::int64_t version = 0;
};

/// Storage of jobs, events, artifacts and recipes. Thread-safe.
class JobStore {
 public:
  virtual ~JobStore() = default;

  /// Creates a job, or returns the job made earlier with the same request id (created = false).
  /// ALREADY_EXISTS when that request id was used for a different ball, recipe, scan or units;
  /// INVALID_ARGUMENT for a missing or malformed field (named).
  virtual absl::StatusOr<CreateResult> CreateJob(const NewJob& job) = 0;

  /// NOT_FOUND for an unknown id.
  virtual absl::StatusOr<Job> GetJob(const std::string& job_id) = 0;
  /// Finds the job made by a request id; NOT_FOUND when there is none.
  virtual absl::StatusOr<Job> GetJobByRequestId(const std::string& request_id) = 0;

  /// INVALID_ARGUMENT for a page size outside 1–1000 or a malformed page token.
  virtual absl::StatusOr<JobPage> ListJobs(const JobFilter& filter) = 0;

  /// One compare-and-set state change with its event row and artifacts, in one transaction.
  /// NOT_FOUND for an unknown job; FAILED_PRECONDITION when the job is not in `from` or
  /// `from → to` is not a legal transition (a note: INVALID_ARGUMENT when to != from); ABORTED when
  /// the version is not expected_version (someone else changed the job: read it again).
  virtual absl::StatusOr<Job> Transition(const TransitionRequest& request) = 0;

  /// Events of a job (or of all jobs when job_id is empty) with seq > after_seq, oldest first,
  /// at most `limit`.
  virtual absl::StatusOr<std::vector<JobEvent>> Events(const std::string& job_id,
                                                       std::int64_t after_seq,
                                                       std::int64_t limit = 1000) = 0;

  /// NOT_FOUND when the job has no artifact of that kind.
  virtual absl::StatusOr<std::string> GetArtifact(const std::string& job_id,
                                                  const std::string& kind) = 0;

  /// Run once when the job service starts: every job found EXECUTING becomes IN_DOUBT (an event
  /// says why); returns the jobs that are neither terminal nor IN_DOUBT, oldest first, to resume.
  virtual absl::StatusOr<std::vector<Job>> RecoverOnStart() = 0;

  /// Creates or replaces a recipe (version + 1; the same content again keeps the version, so a
  /// replayed request changes nothing). INVALID_ARGUMENT for a name that is not an id. `audit`
  /// (may be null; target empty: the recipe's name) is written in the same transaction.
  virtual absl::StatusOr<Recipe> PutRecipe(const std::string& name, const std::string& json,
                                           const AuditRecord* audit) = 0;
  virtual absl::StatusOr<Recipe> GetRecipe(const std::string& name) = 0;
  virtual absl::StatusOr<std::vector<Recipe>> ListRecipes() = 0;

  /// Appends one audit record on its own: a call that changed nothing (refused, or a replay).
  virtual absl::Status AppendAudit(const AuditRecord& record) = 0;
  /// The audit trail (this cell's, in a shared store), one page. INVALID_ARGUMENT for a page
  /// size outside 1–1000 or a negative cursor.
  virtual absl::StatusOr<AuditPage> ListAudit(const AuditFilter& filter) = 0;

  /// Number of jobs per state name, for status pages and tests.
  virtual absl::StatusOr<std::vector<std::pair<std::string, std::int64_t>>> CountByState() = 0;
};

struct SqliteOptions {
  int busy_timeout_ms = 5000;
  /// synchronous=FULL (a commit survives power loss). NORMAL only for throwaway stores.
  bool synchronous_full = true;
};

/// Opens (creating when missing) an SQLite job store at `path`: WAL journal, synchronous=FULL,
/// foreign keys, BEGIN IMMEDIATE for every write. NOT_FOUND when the directory does not exist;
/// FAILED_PRECONDITION when the file is not an inkcell store or is corrupt (integrity check).
absl::StatusOr<std::unique_ptr<JobStore>> OpenSqliteJobStore(const std::string& path,
                                                             const SqliteOptions& options);

}  // namespace inkcell::job
