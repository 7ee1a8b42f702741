// A throwaway PostgreSQL server for tests: one per test binary, started at the first use and
// stopped (its directory removed) when the tests end. Debian's postgresql-15 binaries
// (/usr/lib/postgresql/15/bin, or $INKCELL_PG_BIN): `initdb` into a fresh temp dir (trust
// authentication, superuser "inkcell"), then `pg_ctl start` with
// `-o "-k <dir> -c listen_addresses='' -p <port>"`: a Unix socket in that dir only, no TCP, so
// it needs no free port and nothing outside can reach it. fsync is off: the tests kill clients,
// never the server.
//
// initdb and postgres refuse to run as root. As root (CI, containers) the server runs as the
// unprivileged user `nobody` through `runuser -u nobody --`, with the temp dir chowned to it;
// the tests themselves connect over the socket as "inkcell" (trust), whoever they run as.
//
//   absl::StatusOr<PostgresTestServer*> pg = PostgresTestServer::Shared();
//   if (absl::IsUnimplemented(pg.status())) GTEST_SKIP() << pg.status().message();
//   absl::StatusOr<std::string> uri = (*pg)->CreateDatabase("cells");  // postgresql:///...
#pragma once

#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace inkcell::job {

class PostgresTestServer {
 public:
  /// The server of this process, started at the first call. UNIMPLEMENTED when the PostgreSQL
  /// server binaries are not installed (a test skips then, saying so); another error when they
  /// are and the server does not start (a test fails then, with initdb's or the log's text).
  static absl::StatusOr<PostgresTestServer*> Shared();

  /// Creates an empty database (a fresh name per call, from `hint`) and returns its URI.
  absl::StatusOr<std::string> CreateDatabase(const std::string& hint);
  /// Runs SQL with psql against the database `uri` names; returns what it printed (unaligned,
  /// tuples only: one row a line, columns separated by '|').
  absl::StatusOr<std::string> Sql(const std::string& uri, const std::string& sql);

  /// The URI of database `db` on this server.
  std::string Uri(const std::string& db) const;

  /// Stops the server and removes its directory (at the end of the tests).
  void Stop();

 private:
  PostgresTestServer() = default;
  absl::Status Start(const std::string& bin);

  std::string bin_;   // the postgres binaries' directory
  std::string dir_;   // data dir, socket and log beneath it
  std::string user_;  // "nobody" when running as root, else empty (ourselves)
  int port_ = 0;
  int databases_ = 0;
  bool running_ = false;
};

}  // namespace inkcell::job
