// Opens the job store the job service's --store names: an SQLite file ("sqlite:PATH" or a plain
// path, the embedded default) or a PostgreSQL database several cells share ("postgresql://..." or
// "postgres://...", a libpq connection URI; the Unix-socket form is
// postgresql:///DB?host=/run/postgresql). A PostgreSQL store needs the cell's name (--cell);
// an SQLite store holds one cell and takes none.
//
//   absl::StatusOr<std::unique_ptr<JobStore>> s =
//       OpenJobStore("postgresql:///inkcell?host=/run/postgresql", "cell-3");
//   absl::StatusOr<std::unique_ptr<JobStore>> t = OpenJobStore("/var/lib/inkcell/jobs.db", "");
#pragma once

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "services/job/core/job_store.h"

namespace inkcell::job {

/// Whether `store` names a PostgreSQL database (postgresql:// or postgres://).
bool IsPostgresStore(const std::string& store);

/// INVALID_ARGUMENT for an empty store, a PostgreSQL store without a cell or an SQLite store
/// with one (naming --store / --cell); UNIMPLEMENTED for a PostgreSQL store in a build without
/// PostgreSQL support; otherwise what OpenSqliteJobStore / OpenPostgresJobStore return.
absl::StatusOr<std::unique_ptr<JobStore>> OpenJobStore(const std::string& store,
                                                       const std::string& cell);

}  // namespace inkcell::job
