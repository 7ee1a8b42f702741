// inkcell-jobd as a process on a PostgreSQL store (the throwaway server of
// services/job/core/postgres_test_server.h; skipped, saying so, without the PostgreSQL
// binaries): kill -9 while MES creates jobs and the runner writes their transitions leaves every
// job's events in step with its version; the restarted daemon serves the same jobs (a replayed
// request id is the same job); a second cell's daemon on the same database sees none of them.
// The stage services are an in-process stand-in whose scan refuses every ball at once, so each
// job is written twice quickly (created, then FAILED).
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "inkcell/v1/job.grpc.pb.h"
#include "inkcell/v1/scan.grpc.pb.h"
#include "services/job/core/postgres_job_store.h"
#include "services/job/core/postgres_test_server.h"
#include "sim/cell/child_process.h"

namespace inkcell {
namespace {

namespace fs = std::filesystem;

class RefusingScan final : public v1::ScanService::Service {
 public:
  grpc::Status ProcessScan(grpc::ServerContext*, const v1::ProcessScanRequest*,
                           v1::ProcessScanResponse*) override {
    return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "no such scan");
  }
};

class JobdPostgresTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!job::PostgresJobStoreAvailable()) GTEST_SKIP() << "this build has no PostgreSQL store";
    absl::StatusOr<job::PostgresTestServer*> pg = job::PostgresTestServer::Shared();
    if (absl::IsUnimplemented(pg.status())) GTEST_SKIP() << pg.status().message();
    ASSERT_TRUE(pg.ok()) << pg.status();
    absl::StatusOr<std::string> db = (*pg)->CreateDatabase("jobd");
    ASSERT_TRUE(db.ok()) << db.status();
    uri_ = *db;
    dir_ = fs::temp_directory_path() / ("inkcell_jobd_pg_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "camera");
    grpc::ServerBuilder b;
    int port = 0;
    b.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
    b.RegisterService(&scan_);
    peers_ = b.BuildAndStart();
    ASSERT_NE(peers_, nullptr);
    peer_ = "127.0.0.1:" + std::to_string(port);
  }
  void TearDown() override {
    if (peers_ != nullptr) peers_->Shutdown();
    fs::remove_all(dir_);
  }

  absl::StatusOr<std::unique_ptr<cell::ChildProcess>> StartJobd(
      const std::string& cell, const std::string& log, std::vector<std::string> extra = {}) {
    std::vector<std::string> argv = {INKCELL_JOBD,  "--listen",     "127.0.0.1:0",
                                     "--store",     uri_,           "--cell",
                                     cell,          "--camera-dir", (dir_ / "camera").string(),
                                     "--scan-root", "/scans",       "--scan",
                                     peer_,         "--planning",   peer_,
                                     "--motion",    peer_,          "--inspection",
                                     peer_};
    argv.insert(argv.end(), extra.begin(), extra.end());
    return cell::ChildProcess::Spawn(argv, (dir_ / log).string(), "listening on ",
                                     absl::Seconds(30));
  }
  static std::string Address(const cell::ChildProcess& p) {
    return p.ready_line().substr(std::string("listening on ").size());
  }
  static std::unique_ptr<v1::JobService::Stub> Stub(const cell::ChildProcess& p) {
    return v1::JobService::NewStub(
        grpc::CreateChannel(Address(p), grpc::InsecureChannelCredentials()));
  }
  // A stub over TLS (the test's self-signed certificate as the root) sending `token`.
  static std::unique_ptr<v1::JobService::Stub> TlsStub(const cell::ChildProcess& p,
                                                       const std::string& ca_pem,
                                                       const std::string& token) {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = ca_pem;
    return v1::JobService::NewStub(grpc::CreateChannel(
        Address(p), grpc::CompositeChannelCredentials(grpc::SslCredentials(ssl),
                                                      grpc::AccessTokenCredentials(token))));
  }
  static grpc::Status Create(v1::JobService::Stub& stub, int n, v1::CreateJobResponse* out) {
    v1::CreateJobRequest req;
    req.set_request_id("req-" + std::to_string(n));
    req.set_ball_id("ball-" + std::to_string(n));
    req.set_recipe("size5");
    req.set_scan_path("b.ply");
    req.set_units(v1::UNITS_MILLIMETRES);
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    return stub.CreateJob(&ctx, req, out);
  }

  RefusingScan scan_;
  std::unique_ptr<grpc::Server> peers_;
  std::string peer_, uri_;
  fs::path dir_;
};

TEST_F(JobdPostgresTest, KillNineMidWriteRestartAndASecondCell) {
  auto jobd = StartJobd("cell-a", "jobd-a.log");
  ASSERT_TRUE(jobd.ok()) << jobd.status();
  auto stub = Stub(**jobd);
  // MES creates jobs as fast as it can; the runner fails each at its scan meanwhile.
  std::atomic<bool> stop{false};
  std::atomic<int> acknowledged{0};
  std::thread mes([&] {
    for (int n = 0; !stop.load(); ++n) {
      v1::CreateJobResponse r;
      if (!Create(*stub, n, &r).ok()) break;  // the daemon is gone
      acknowledged = n + 1;
    }
  });
  for (int i = 0; i < 2000 && acknowledged.load() < 20; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_GE(acknowledged.load(), 20) << "inkcell-jobd made fewer than 20 jobs in 10 s";
  (*jobd)->Signal(SIGKILL);
  const absl::StatusOr<int> status = (*jobd)->Wait(absl::Seconds(10));
  stop = true;
  mes.join();
  ASSERT_TRUE(status.ok());
  EXPECT_TRUE(WIFSIGNALED(*status)) << *status;

  // Nothing half-written: every job's events agree with its version and state.
  job::PostgresOptions a;
  a.cell = "cell-a";
  auto store = job::OpenPostgresJobStore(uri_, a);
  ASSERT_TRUE(store.ok()) << store.status();
  job::JobFilter all;
  all.page_size = 1000;
  auto page = (*store)->ListJobs(all);
  ASSERT_TRUE(page.ok()) << page.status();
  ASSERT_GE(page->jobs.size(), static_cast<std::size_t>(acknowledged.load()));
  int failed = 0;
  for (const job::Job& j : page->jobs) {
    failed += j.state == job::JobState::kFailed;
    auto ev = (*store)->Events(j.id, 0);
    ASSERT_TRUE(ev.ok());
    ASSERT_EQ(static_cast<std::int64_t>(ev->size()), j.version) << j.id;
    EXPECT_EQ(ev->back().to, j.state) << j.id;
  }
  std::printf("%zu jobs at the kill, %d of them FAILED by the runner\n", page->jobs.size(), failed);
  // The audit trail has exactly one CreateJob record per job, none for a job that is not there.
  std::map<std::string, int> created;
  for (std::int64_t cursor = 0;;) {
    job::AuditFilter f;
    f.newest_first = false;
    f.cursor = cursor;
    f.page_size = 1000;
    auto trail = (*store)->ListAudit(f);
    ASSERT_TRUE(trail.ok()) << trail.status();
    for (const job::AuditRecord& r : trail->records) {
      if (r.method == "CreateJob" && r.code == "OK") ++created[r.target];
    }
    if (trail->next_cursor == 0) break;
    cursor = trail->next_cursor;
  }
  std::map<std::string, int> expected;
  for (const job::Job& j : page->jobs) expected[j.id] = 1;
  EXPECT_EQ(created, expected);

  // The restarted daemon has them: an acknowledged request replayed is the same job.
  jobd = StartJobd("cell-a", "jobd-a2.log");
  ASSERT_TRUE(jobd.ok()) << jobd.status();
  stub = Stub(**jobd);
  v1::CreateJobResponse replay;
  ASSERT_TRUE(Create(*stub, 0, &replay).ok());
  EXPECT_FALSE(replay.created());
  EXPECT_EQ(replay.job().job_id(), page->jobs[0].id);
  {
    // The restarted daemon serves the trail written before the kill, and the replay's record.
    v1::ListAuditRequest req;
    req.set_target(page->jobs[0].id);
    req.set_oldest_first(true);
    v1::ListAuditResponse resp;
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub->ListAudit(&ctx, req, &resp).ok());
    ASSERT_EQ(resp.records_size(), 2);
    EXPECT_EQ(resp.records(0).method(), "CreateJob");
    EXPECT_TRUE(absl::StrContains(resp.records(1).message(), "nothing changed"))
        << resp.records(1).message();
  }

  // Cell B's daemon on the same database: none of A's jobs, and its own request 0 is new.
  auto other = StartJobd("cell-b", "jobd-b.log");
  ASSERT_TRUE(other.ok()) << other.status();
  auto stub_b = Stub(**other);
  {
    v1::ListJobsRequest req;
    v1::ListJobsResponse resp;
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub_b->ListJobs(&ctx, req, &resp).ok());
    EXPECT_EQ(resp.jobs_size(), 0);
  }
  v1::CreateJobResponse fresh;
  ASSERT_TRUE(Create(*stub_b, 0, &fresh).ok());
  EXPECT_TRUE(fresh.created());
  EXPECT_NE(fresh.job().job_id(), replay.job().job_id());
  EXPECT_EQ((*other)->Terminate(absl::Seconds(10)), 0);
  EXPECT_EQ((*jobd)->Terminate(absl::Seconds(10)), 0);
}

// Two cells' daemons on one database, over TLS with tokens: each cell's MES and operators list
// only their own cell's jobs; the plant role lists both cells' jobs, each with its cell, and may
// do nothing else; a cell's MES may not list the plant's view.
TEST_F(JobdPostgresTest, ThePlantRoleListsEveryCellsJobsAndOnlyThePlantRole) {
  if (std::system("openssl version > /dev/null 2>&1") != 0) GTEST_SKIP() << "no openssl CLI";
  const std::string d = dir_.string();
  const std::string make_cert = "cd " + d +
                                " && openssl req -x509 -newkey ec -pkeyopt "
                                "ec_paramgen_curve:prime256v1 -nodes -keyout server.key -out "
                                "server.pem -days 2 -subj /CN=localhost -addext "
                                "subjectAltName=IP:127.0.0.1 > openssl.log 2>&1";
  ASSERT_EQ(std::system(make_cert.c_str()), 0) << "see " << d << "/openssl.log";
  const std::string mes = "mes-token-0123456789abcdef0123456789";
  const std::string op = "operator-token-0123456789abcdef012345";
  const std::string plant = "plant-token-0123456789abcdef01234567";
  {
    std::FILE* f = std::fopen((dir_ / "tokens.txt").c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fprintf(f, "mes %s mes-1\noperator %s shift-lead\nplant %s plant-view\n", mes.c_str(),
                 op.c_str(), plant.c_str());
    std::fclose(f);
  }
  const std::vector<std::string> tls = {"--tls-cert",      d + "/server.pem", "--tls-key",
                                        d + "/server.key", "--tokens",        d + "/tokens.txt"};
  const absl::StatusOr<std::string> pem = ReadFileToString(d + "/server.pem");
  ASSERT_TRUE(pem.ok()) << pem.status();
  const std::string& ca = *pem;

  auto a = StartJobd("cell-a", "jobd-a.log", tls);
  ASSERT_TRUE(a.ok()) << a.status();
  auto b = StartJobd("cell-b", "jobd-b.log", tls);
  ASSERT_TRUE(b.ok()) << b.status();
  v1::CreateJobResponse made;
  ASSERT_TRUE(Create(*TlsStub(**a, ca, mes), 1, &made).ok());
  ASSERT_TRUE(Create(*TlsStub(**a, ca, mes), 2, &made).ok());
  ASSERT_TRUE(Create(*TlsStub(**b, ca, mes), 1, &made).ok());

  auto list = [&](v1::JobService::Stub& stub, bool plant_view, v1::ListJobsResponse* resp) {
    v1::ListJobsRequest req;
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    return plant_view ? stub.ListPlantJobs(&ctx, req, resp) : stub.ListJobs(&ctx, req, resp);
  };
  // A cell's own view, whoever asks: its jobs only, each marked with the cell.
  for (const std::string* token : {&mes, &op, &plant}) {
    v1::ListJobsResponse own;
    ASSERT_TRUE(list(*TlsStub(**a, ca, *token), false, &own).ok());
    ASSERT_EQ(own.jobs_size(), 2);
    for (const v1::Job& j : own.jobs()) EXPECT_EQ(j.cell(), "cell-a");
  }
  // The plant's view from either cell's service: all three jobs, with their cells.
  for (auto* jobd : {&*a, &*b}) {
    v1::ListJobsResponse all;
    ASSERT_TRUE(list(*TlsStub(**jobd, ca, plant), true, &all).ok());
    std::map<std::string, int> per_cell;
    for (const v1::Job& j : all.jobs()) ++per_cell[j.cell()];
    EXPECT_EQ(per_cell, (std::map<std::string, int>{{"cell-a", 2}, {"cell-b", 1}}));
  }
  // Only the plant (and admin) role: MES and operators are refused, and the plant role may
  // not create or cancel jobs.
  for (const std::string* token : {&mes, &op}) {
    v1::ListJobsResponse resp;
    EXPECT_EQ(list(*TlsStub(**a, ca, *token), true, &resp).error_code(),
              grpc::StatusCode::PERMISSION_DENIED);
  }
  EXPECT_EQ(Create(*TlsStub(**a, ca, plant), 9, &made).error_code(),
            grpc::StatusCode::PERMISSION_DENIED);
  {
    v1::CancelJobRequest req;
    req.set_job_id(made.job().job_id());
    v1::Job out;
    grpc::ClientContext ctx;
    EXPECT_EQ(TlsStub(**a, ca, plant)->CancelJob(&ctx, req, &out).error_code(),
              grpc::StatusCode::PERMISSION_DENIED);
  }
  // MES may not cancel either; the call names its job in metadata for the audit trail.
  v1::ListJobsResponse own;
  ASSERT_TRUE(list(*TlsStub(**a, ca, op), false, &own).ok());
  ASSERT_EQ(own.jobs_size(), 2);
  const std::string first = own.jobs(0).job_id(), second = own.jobs(1).job_id();
  {
    v1::CancelJobRequest req;
    req.set_job_id(first);
    v1::Job out;
    grpc::ClientContext ctx;
    ctx.AddMetadata("inkcell-job-id", first);
    EXPECT_EQ(TlsStub(**a, ca, mes)->CancelJob(&ctx, req, &out).error_code(),
              grpc::StatusCode::PERMISSION_DENIED);
  }
  // Cell A's audit trail, read by its operator: the two jobs MES made, in their transactions,
  // and the three calls the token check refused (written on their own, so wait for them).
  auto audit = [&](const cell::ChildProcess& jobd, const std::string& token,
                   v1::ListAuditResponse* resp) {
    v1::ListAuditRequest req;
    req.set_oldest_first(true);
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    return TlsStub(jobd, ca, token)->ListAudit(&ctx, req, resp);
  };
  v1::ListAuditResponse trail;
  for (int i = 0; i < 500; ++i) {
    trail.Clear();
    ASSERT_TRUE(audit(**a, op, &trail).ok());
    if (trail.records_size() >= 5) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  std::vector<std::string> rows;
  for (const v1::AuditRecord& r : trail.records()) {
    rows.push_back(absl::StrCat(r.method(), " ", r.target(), " ", r.identity(), " ", r.role(), " ",
                                r.code(), " ", r.cell()));
  }
  EXPECT_EQ(rows, (std::vector<std::string>{
                      "CreateJob " + first + " mes-1 mes OK cell-a",
                      "CreateJob " + second + " mes-1 mes OK cell-a",
                      "CreateJob  plant-view plant PERMISSION_DENIED cell-a",
                      "CancelJob  plant-view plant PERMISSION_DENIED cell-a",
                      "CancelJob " + first + " mes-1 mes PERMISSION_DENIED cell-a",
                  }));
  for (int i = 2; i < trail.records_size(); ++i) {
    EXPECT_TRUE(absl::StartsWith(trail.records(i).peer(), "conn:")) << trail.records(i).peer();
  }
  // Cell B's trail is its own; MES may not read a trail.
  v1::ListAuditResponse trail_b;
  ASSERT_TRUE(audit(**b, plant, &trail_b).ok());
  ASSERT_EQ(trail_b.records_size(), 1);
  EXPECT_EQ(trail_b.records(0).cell(), "cell-b");
  EXPECT_EQ(audit(**a, mes, &trail_b).error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ((*a)->Terminate(absl::Seconds(10)), 0);
  EXPECT_EQ((*b)->Terminate(absl::Seconds(10)), 0);
}

}  // namespace
}  // namespace inkcell
