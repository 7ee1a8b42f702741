// The PostgreSQL job store (DESIGN.md §8): the JobStore contract of job_store.h exactly as the
// SQLite store keeps it, in a database several cells' job services share. Every row belongs to a
// cell: a store opened for cell "cell-3" reads and changes only cell-3's jobs, events, artifacts
// and recipes; ListJobs with JobFilter::all_cells lists every cell's jobs (the plant's view).
//
//   PostgresOptions o;
//   o.cell = "cell-3";
//   absl::StatusOr<std::unique_ptr<JobStore>> store =
//       OpenPostgresJobStore("postgresql:///inkcell?host=/run/postgresql", o);
//
// The schema is versioned: a schema_version table lists the migrations applied; at open every
// missing migration is applied once, each in its own transaction, under an advisory lock so cells
// starting together do not race; a database whose schema is newer than this build is refused
// (FAILED_PRECONDITION), as is a database with inkcell's tables but no schema_version.
//
// Writes are READ COMMITTED transactions that lock the job's row (SELECT ... FOR UPDATE) before
// the compare-and-set; a serialization failure or deadlock is retried up to
// PostgresOptions::max_retries times. One connection per store, guarded by a mutex (as SQLite's);
// a broken connection is UNAVAILABLE for that call and reopened by the next one.
//
// One job service per cell: RecoverOnStart takes every EXECUTING job of the cell for its own.
// A job's events are in seq order as committed (its row lock orders them); events of different
// jobs written by two connections at once may commit out of seq order, so Events("") is exact
// only with one writer per cell (one job service, one connection).
//
// Only built when libpqxx was found (cmake/Dependencies.cmake); otherwise
// PostgresJobStoreAvailable() is false and OpenPostgresJobStore is UNIMPLEMENTED, saying so.
#pragma once

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "services/job/core/job_store.h"

namespace inkcell::job {

/// The newest schema version this build knows.
inline constexpr int kPostgresSchemaVersion = 3;

struct PostgresOptions {
  /// Required: this cell's name, an id (common/ids.h).
  std::string cell;
  /// Attempts beyond the first after a serialization failure or a deadlock.
  int max_retries = 5;
  /// Seconds to wait for the server at open (libpq connect_timeout); 0 = libpq's default.
  int connect_timeout_s = 10;
  /// Longest one statement may take, waits for another writer's row lock included (the job
  /// service's shutdown bound counts on it); beyond it the call is DEADLINE_EXCEEDED.
  int statement_timeout_ms = 5000;
  /// Apply migrations up to this version only (0 = all): leaves the database an older build
  /// would have left, for the migration tests. Never set in production.
  int migrate_to_for_test = 0;
};

/// Whether this build has the PostgreSQL store.
bool PostgresJobStoreAvailable();

/// Connects to `uri` (a libpq connection URI, postgresql://... or postgres://..., incl. the
/// socket form postgresql:///DB?host=/run/dir, or key=value pairs) and migrates the schema.
/// INVALID_ARGUMENT for a bad cell name or URI; UNAVAILABLE when the server cannot be reached;
/// FAILED_PRECONDITION for a schema newer than this build or a database that is not an inkcell
/// store; UNIMPLEMENTED when this build has no PostgreSQL support. Messages never show a
/// password of the URI.
absl::StatusOr<std::unique_ptr<JobStore>> OpenPostgresJobStore(const std::string& uri,
                                                               const PostgresOptions& options);

/// `uri` with the password (user:PASSWORD@ or password=...) replaced by "***", for messages.
std::string RedactPostgresUri(const std::string& uri);

}  // namespace inkcell::job
