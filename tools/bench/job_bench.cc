// Job service read benchmark: a store of 10 000 finished jobs, the real job service on loopback
// (gRPC, port 0, SQLite synchronous=FULL), and 50 concurrent clients calling GetJob (80 %) and
// ListJobs (20 %, one page of 50 filtered by state) for a fixed time. Prints p50/p99/max latency
// per method and the total throughput.
//
//   inkcell-bench-job [--jobs 10000] [--clients 50] [--seconds 10] [--pool-threads 4]
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <random>
#include <thread>

#include "absl/flags/flag.h"
#include "common/command_line.h"
#include "common/rpc/server.h"
#include "grpcpp/grpcpp.h"
#include "inkcell/v1/job.grpc.pb.h"
#include "services/job/core/job_runner.h"
#include "services/job/core/notifying_job_store.h"
#include "services/job/server/job_service.h"

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// A runner that never runs anything: every job in the store is finished.
class NoStages final : public inkcell::job::StageRunner {
 public:
  absl::StatusOr<inkcell::job::StepResult> Run(inkcell::job::Stage, const inkcell::job::Job&,
                                               const std::string&) override {
    return absl::FailedPreconditionError("benchmark: no stages");
  }
};

double Percentile(std::vector<double>& v, double p) {
  if (v.empty()) return 0;
  const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1)));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
}

}  // namespace

ABSL_FLAG(std::uint32_t, jobs, 10000, "jobs in the store (1..1000000)");
ABSL_FLAG(std::uint32_t, clients, 50, "concurrent clients, one thread and channel each (1..1000)");
ABSL_FLAG(double, seconds, 10, "measurement time, s (0..3600]");
ABSL_FLAG(std::uint32_t, pool_threads, 4, "job service worker threads (1..256)");

int main(int argc, char** argv) {
  inkcell::CommandLine command_line(
      "inkcell-bench-job",
      "usage: inkcell-bench-job [flags]\n\n"
      "GetJob/ListJobs latency and throughput of the job service with many concurrent clients\n"
      "against a large store.\n\n"
      "example:\n  inkcell-bench-job --clients 50 --jobs 10000 --seconds 10\n");
  command_line.TakeFlagsDefinedIn(__FILE__);
  if (std::optional<int> exit = command_line.ParseForMain(argc, argv)) return *exit;
  const int jobs = static_cast<int>(absl::GetFlag(FLAGS_jobs));
  const int clients = static_cast<int>(absl::GetFlag(FLAGS_clients));
  const int pool_threads = static_cast<int>(absl::GetFlag(FLAGS_pool_threads));
  const double seconds = absl::GetFlag(FLAGS_seconds);
  if (jobs < 1 || jobs > 1'000'000 || clients < 1 || clients > 1000 || pool_threads < 1 ||
      pool_threads > 256 || !(seconds > 0 && seconds <= 3600)) {
    std::fprintf(stderr,
                 "inkcell-bench-job: --jobs 1..1000000, --clients 1..1000, --pool-threads "
                 "1..256, --seconds (0, 3600] (see --help)\n");
    return 2;
  }
  const fs::path dir =
      fs::temp_directory_path() / ("inkcell_job_bench_" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string db = (dir / "jobs.db").string();

  // Populate with synchronous=NORMAL (fast), then serve with FULL as in production.
  std::vector<std::string> ids;
  {
    const auto t0 = Clock::now();
    inkcell::job::SqliteOptions fast;
    fast.synchronous_full = false;
    auto store = inkcell::job::OpenSqliteJobStore(db, fast);
    if (!store.ok()) {
      std::fprintf(stderr, "store: %s\n", std::string(store.status().message()).c_str());
      return 1;
    }
    for (int i = 0; i < jobs; ++i) {
      inkcell::job::NewJob nj;
      nj.request_id = "bench-" + std::to_string(i);
      nj.ball_id = "ball-" + std::to_string(i);
      nj.scan_path = "/scans/" + std::to_string(i) + ".ply";
      inkcell::job::Job j = (*store)->CreateJob(nj)->job;
      const bool reject = i % 10 == 0;
      while (!inkcell::job::IsTerminal(j.state)) {
        inkcell::job::TransitionRequest t;
        t.job_id = j.id;
        t.expected_version = j.version;
        t.from = j.state;
        auto next = inkcell::job::NextStageState(j.state);
        t.to = next
                   ? *next
                   : (reject ? inkcell::job::JobState::kRejected : inkcell::job::JobState::kPassed);
        if (t.to == inkcell::job::JobState::kInspected) {
          t.metrics_json = R"({"coverage":0.985,"overflow_of_ink":0.012,"pass":true})";
        }
        j = *(*store)->Transition(t);
      }
      ids.push_back(j.id);
    }
    std::printf("store: %d jobs (7 transitions each) written in %.1f s\n", jobs,
                std::chrono::duration<double>(Clock::now() - t0).count());
  }

  auto sqlite = inkcell::job::OpenSqliteJobStore(db, {});
  inkcell::job::NotifyingJobStore store(*std::move(sqlite));
  NoStages stages;
  inkcell::job::JobRunner runner(store, stages, {});
  inkcell::rpc::ServerOptions o;
  o.listen = "127.0.0.1:0";
  o.pool.threads = pool_threads;
  o.pool.queue_capacity = 4 * clients;
  auto server = inkcell::rpc::Server::Create(o, "inkcell-bench-job");
  if (!server.ok()) return 1;
  (*server)->AddService(std::make_unique<inkcell::job::JobServiceImpl>(
                            store, runner, (*server)->pool(), inkcell::job::JobServiceOptions{}),
                        "inkcell.v1.JobService", {});
  if (!(*server)->Start().ok() || !runner.Start().ok()) return 1;

  std::atomic<bool> go{false}, stop{false};
  std::vector<std::vector<double>> get_ms(clients), list_ms(clients);
  std::vector<int> errors(clients, 0);
  std::vector<std::thread> threads;
  for (int c = 0; c < clients; ++c) {
    threads.emplace_back([&, c] {
      grpc::ChannelArguments args;
      args.SetInt("grpc.channel_id", c);  // one connection per client, not a shared one
      auto ch =
          grpc::CreateCustomChannel((*server)->address(), grpc::InsecureChannelCredentials(), args);
      auto stub = inkcell::v1::JobService::NewStub(ch);
      std::mt19937 rng(1000 + c);
      while (!go) std::this_thread::yield();
      while (!stop) {
        grpc::ClientContext ctx;
        ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
        const auto t0 = Clock::now();
        grpc::Status s;
        const bool list = rng() % 5 == 0;
        if (list) {
          inkcell::v1::ListJobsRequest r;
          r.set_state(rng() % 2 ? inkcell::v1::JOB_STATE_PASSED : inkcell::v1::JOB_STATE_REJECTED);
          r.set_page_size(50);
          inkcell::v1::ListJobsResponse resp;
          s = stub->ListJobs(&ctx, r, &resp);
        } else {
          inkcell::v1::GetJobRequest r;
          r.set_job_id(ids[rng() % ids.size()]);
          inkcell::v1::Job resp;
          s = stub->GetJob(&ctx, r, &resp);
        }
        const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
        if (!s.ok()) {
          ++errors[c];
          continue;
        }
        (list ? list_ms : get_ms)[c].push_back(ms);
      }
    });
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // connections up
  const auto t0 = Clock::now();
  go = true;
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  stop = true;
  const double elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
  for (auto& t : threads) t.join();
  std::vector<double> all_get, all_list;
  int all_errors = 0;
  for (int c = 0; c < clients; ++c) {
    all_get.insert(all_get.end(), get_ms[c].begin(), get_ms[c].end());
    all_list.insert(all_list.end(), list_ms[c].begin(), list_ms[c].end());
    all_errors += errors[c];
  }
  const double total = static_cast<double>(all_get.size() + all_list.size());
  std::printf("clients %d, %.1f s, pool threads %d, %d jobs in the store\n", clients, elapsed,
              pool_threads, jobs);
  for (auto [name, v] : {std::pair{"GetJob", &all_get}, std::pair{"ListJobs(50)", &all_list}}) {
    const std::size_t n = v->size();
    const double p50 = Percentile(*v, 0.50), p99 = Percentile(*v, 0.99);
    const double mx = v->empty() ? 0 : *std::max_element(v->begin(), v->end());
    std::printf("%-13s calls %8zu  p50 %7.3f ms  p99 %7.3f ms  max %7.3f ms\n", name, n, p50, p99,
                mx);
  }
  std::printf("throughput    %.0f calls/s, errors %d\n", total / elapsed, all_errors);
  (*server)->Shutdown();
  runner.Stop();
  fs::remove_all(dir);
  return 0;
}
