#include "services/job/core/open_job_store.h"

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "services/job/core/postgres_job_store.h"

namespace inkcell::job {

bool IsPostgresStore(const std::string& store) {
  return absl::StartsWith(store, "postgresql://") || absl::StartsWith(store, "postgres://");
}

absl::StatusOr<std::unique_ptr<JobStore>> OpenJobStore(const std::string& store,
                                                       const std::string& cell) {
  if (store.empty()) return absl::InvalidArgumentError("--store: empty");
  if (IsPostgresStore(store)) {
    if (!PostgresJobStoreAvailable()) {
      const absl::Status none = OpenPostgresJobStore(store, {}).status();
      return absl::Status(none.code(), absl::StrCat("--store: ", none.message(),
                                                    "; an SQLite file works in every build"));
    }
    if (cell.empty()) {
      return absl::InvalidArgumentError(
          "--cell: required with a postgresql:// store (the name this cell's jobs are kept "
          "under in the shared database)");
    }
    PostgresOptions o;
    o.cell = cell;
    return OpenPostgresJobStore(store, o);
  }
  if (!cell.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("--cell: '", cell,
                     "' applies to a postgresql:// store only; an SQLite store holds one "
                     "cell's jobs"));
  }
  const std::string path = absl::StartsWith(store, "sqlite:") ? store.substr(7) : store;
  return OpenSqliteJobStore(path, {});
}

std::string RedactPostgresUri(const std::string& uri) {
  std::string out = uri;
  // URI form: scheme://user:PASSWORD@host...
  const std::size_t scheme = out.find("://");
  if (scheme != std::string::npos) {
    const std::size_t start = scheme + 3;
    const std::size_t at = out.find('@', start);
    const std::size_t slash = out.find('/', start);
    if (at != std::string::npos && (slash == std::string::npos || at < slash)) {
      const std::size_t colon = out.find(':', start);
      if (colon != std::string::npos && colon < at) out.replace(colon + 1, at - colon - 1, "***");
    }
  }
  // password=... as a URI parameter or a key=value pair, up to the next separator.
  for (std::size_t p = out.find("password="); p != std::string::npos;
       p = out.find("password=", p + 1)) {
    const std::size_t v = p + 9;
    std::size_t end = out.find_first_of("& ", v);
    if (end == std::string::npos) end = out.size();
    out.replace(v, end - v, "***");
  }
  return out;
}

}  // namespace inkcell::job
