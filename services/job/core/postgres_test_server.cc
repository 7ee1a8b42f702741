#include "services/job/core/postgres_test_server.h"

#include <fcntl.h>
#include <pwd.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "gtest/gtest.h"

namespace inkcell::job {

namespace {

namespace fs = std::filesystem;

// Runs argv (no shell) with its output in `log`; returns that output, or an error with its tail.
absl::StatusOr<std::string> Run(const std::vector<std::string>& argv, const std::string& log) {
  const pid_t pid = ::fork();
  if (pid < 0) return absl::InternalError("fork failed");
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      ::dup2(fd, 1);
      ::dup2(fd, 2);
    }
    const int null = ::open("/dev/null", O_RDONLY);
    if (null >= 0) ::dup2(null, 0);
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    ::execv(args[0], args.data());
    ::_exit(127);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  std::ifstream in(log);
  std::stringstream text;
  text << in.rdbuf();
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return text.str();
  std::string tail = text.str();
  if (tail.size() > 2000) tail = tail.substr(tail.size() - 2000);
  return absl::InternalError(
      absl::StrCat(absl::StrJoin(argv, " "), " failed (status ", status, "):\n", tail));
}

// Stops the server when the tests end (the process's children that are killed never get here).
class StopAtEnd final : public ::testing::Environment {
 public:
  explicit StopAtEnd(PostgresTestServer* s) : s_(s) {}
  void TearDown() override { s_->Stop(); }

 private:
  PostgresTestServer* s_;
};

}  // namespace

absl::StatusOr<PostgresTestServer*> PostgresTestServer::Shared() {
  static PostgresTestServer* server = nullptr;
  static absl::Status started = absl::UnknownError("not started");
  static bool tried = false;
  if (tried) {
    if (!started.ok()) return started;
    return server;
  }
  tried = true;
  const char* env = std::getenv("INKCELL_PG_BIN");
  const std::string bin = env != nullptr && *env != '\0' ? env : "/usr/lib/postgresql/15/bin";
  for (const char* tool : {"initdb", "pg_ctl", "postgres", "psql"}) {
    if (::access((bin + "/" + tool).c_str(), X_OK) != 0) {
      started = absl::UnimplementedError(
          absl::StrCat("PostgreSQL server binaries not found (", bin, "/", tool,
                       "): install postgresql-15 (bash tools/deps.sh) or set INKCELL_PG_BIN"));
      return started;
    }
  }
  server = new PostgresTestServer();
  started = server->Start(bin);
  // Registered even when the start failed half-way: Stop() removes what was made.
  ::testing::AddGlobalTestEnvironment(new StopAtEnd(server));
  if (!started.ok()) {
    server->Stop();
    return started;
  }
  return server;
}

absl::Status PostgresTestServer::Start(const std::string& bin) {
  bin_ = bin;
  char tmpl[] = "/tmp/inkcell-pg-XXXXXX";
  if (::mkdtemp(tmpl) == nullptr) return absl::InternalError("mkdtemp failed");
  dir_ = tmpl;
  port_ = 20000 + static_cast<int>(::getpid() % 20000);
  if (::geteuid() == 0) {
    // initdb and postgres refuse root: the server runs as nobody, owning the temp dir.
    const passwd* pw = ::getpwnam("nobody");
    if (pw == nullptr) return absl::FailedPreconditionError("running as root and no user nobody");
    if (::chown(dir_.c_str(), pw->pw_uid, pw->pw_gid) != 0) {
      return absl::InternalError(absl::StrCat("chown ", dir_, " failed"));
    }
    user_ = "nobody";
  }
  const std::string log = dir_ + "/setup.log";
  auto as_server = [&](std::vector<std::string> argv) {
    if (!user_.empty()) argv.insert(argv.begin(), {"/usr/sbin/runuser", "-u", user_, "--"});
    return argv;
  };
  absl::StatusOr<std::string> s =
      Run(as_server({bin_ + "/initdb", "-D", dir_ + "/data", "-U", "inkcell", "--auth=trust",
                     "--no-sync", "--no-instructions", "-E", "UTF8", "--locale=C"}),
          log);
  if (!s.ok()) return s.status();
  // -w waits until the server accepts connections.
  s = Run(as_server({bin_ + "/pg_ctl", "-D", dir_ + "/data", "-l", dir_ + "/data/server.log", "-w",
                     "-t", "30", "-o",
                     absl::StrCat("-k ", dir_, " -c listen_addresses='' -p ", port_,
                                  " -c fsync=off -c synchronous_commit=off "
                                  "-c full_page_writes=off -c max_connections=50"),
                     "start"}),
          log);
  if (!s.ok()) return s.status();
  running_ = true;
  return absl::OkStatus();
}

void PostgresTestServer::Stop() {
  if (running_) {
    std::vector<std::string> argv = {bin_ + "/pg_ctl", "-D", dir_ + "/data", "-m",
                                     "immediate",      "-w", "stop"};
    if (!user_.empty()) argv.insert(argv.begin(), {"/usr/sbin/runuser", "-u", user_, "--"});
    (void)Run(argv, dir_ + "/stop.log");
    running_ = false;
  }
  if (!dir_.empty()) {
    std::error_code ec;
    fs::remove_all(dir_, ec);
    dir_.clear();
  }
}

std::string PostgresTestServer::Uri(const std::string& db) const {
  return absl::StrCat("postgresql:///", db, "?host=", dir_, "&port=", port_, "&user=inkcell");
}

absl::StatusOr<std::string> PostgresTestServer::CreateDatabase(const std::string& hint) {
  std::string name = absl::StrCat("t", ++databases_, "_");
  for (char c : hint) {
    if (name.size() >= 60) break;
    name += std::isalnum(static_cast<unsigned char>(c)) ? static_cast<char>(std::tolower(c)) : '_';
  }
  absl::StatusOr<std::string> s =
      Sql(Uri("postgres"), absl::StrCat("CREATE DATABASE ", name, " STRATEGY = FILE_COPY"));
  if (!s.ok()) return s.status();
  return Uri(name);
}

absl::StatusOr<std::string> PostgresTestServer::Sql(const std::string& uri,
                                                    const std::string& sql) {
  return Run({bin_ + "/psql", "-X", "-q", "-At", "-v", "ON_ERROR_STOP=1", "-d", uri, "-c", sql},
             dir_ + "/psql.log");
}

}  // namespace inkcell::job
