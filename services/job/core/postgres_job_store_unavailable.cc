// Built instead of postgres_job_store.cc when libpqxx was not found (cmake/Dependencies.cmake).
#include "services/job/core/postgres_job_store.h"

namespace inkcell::job {

bool PostgresJobStoreAvailable() { return false; }

absl::StatusOr<std::unique_ptr<JobStore>> OpenPostgresJobStore(const std::string&,
                                                               const PostgresOptions&) {
  return absl::UnimplementedError(
      "this build of inkcell has no PostgreSQL support (libpqxx-dev was not found when it was "
      "configured; bash tools/deps.sh installs it)");
}

}  // namespace inkcell::job
