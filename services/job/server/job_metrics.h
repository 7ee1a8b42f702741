// The job service's domain metrics (Prometheus, common/metrics), kept by a JobStore decorator
// that sees every state change the service and its orchestrator make:
//   inkcell_jobs{state}                      jobs in the store per state (read at scrape time)
//   inkcell_job_transitions_total{to}        state changes made by this process
//   inkcell_job_balls_finished_total{result} jobs that reached PASSED, REJECTED, FAILED or
//                                            CANCELLED in this process
//   inkcell_job_balls_per_hour               PASSED + REJECTED in the trailing hour (this process)
//   inkcell_job_coverage_ratio{recipe}       histogram of inspected balls' coverage (0..1)
//   inkcell_job_overflow_ratio{recipe}       histogram of their overflow of ink (0..1)
//
//   auto store = MetricsJobStore::Create(*std::move(opened), (*server)->metrics());
//   NotifyingJobStore notifying(*std::move(store));
#pragma once

#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/metrics/registry.h"
#include "services/job/core/job_store.h"

namespace inkcell::job {

class MetricsJobStore final : public JobStore {
 public:
  /// Registers the families on `registry` (which outlives the store); `now_ms` is the clock of
  /// the balls-per-hour window (empty = the wall clock, Unix ms). ALREADY_EXISTS when the
  /// families are registered already.
  static absl::StatusOr<std::unique_ptr<MetricsJobStore>> Create(
      std::unique_ptr<JobStore> inner, metrics::Registry& registry,
      std::function<std::int64_t()> now_ms = {});

  absl::StatusOr<CreateResult> CreateJob(const NewJob& job) override;
  absl::StatusOr<Job> GetJob(const std::string& job_id) override;
  absl::StatusOr<Job> GetJobByRequestId(const std::string& request_id) override;
  absl::StatusOr<JobPage> ListJobs(const JobFilter& filter) override;
  absl::StatusOr<Job> Transition(const TransitionRequest& request) override;
  absl::StatusOr<std::vector<JobEvent>> Events(const std::string& job_id, std::int64_t after_seq,
                                               std::int64_t limit) override;
  absl::StatusOr<std::string> GetArtifact(const std::string& job_id,
                                          const std::string& kind) override;
  absl::StatusOr<std::vector<Job>> RecoverOnStart() override;
  absl::StatusOr<Recipe> PutRecipe(const std::string& name, const std::string& json,
                                   const AuditRecord* audit) override;
  absl::Status AppendAudit(const AuditRecord& record) override;
  absl::StatusOr<AuditPage> ListAudit(const AuditFilter& filter) override;
  absl::StatusOr<Recipe> GetRecipe(const std::string& name) override;
  absl::StatusOr<std::vector<Recipe>> ListRecipes() override;
  absl::StatusOr<std::vector<std::pair<std::string, std::int64_t>>> CountByState() override;

 private:
  MetricsJobStore(std::unique_ptr<JobStore> inner, std::function<std::int64_t()> now_ms);
  void Observe(const Job& job);
  double BallsPerHour();

  std::unique_ptr<JobStore> inner_;
  std::function<std::int64_t()> now_ms_;
  metrics::Family<metrics::Counter>* transitions_ = nullptr;
  metrics::Family<metrics::Counter>* finished_ = nullptr;
  metrics::Family<metrics::Histogram>* coverage_ = nullptr;
  metrics::Family<metrics::Histogram>* overflow_ = nullptr;
  std::mutex mu_;
  std::deque<std::int64_t> finished_ms_;  // PASSED/REJECTED times within the last hour
};

}  // namespace inkcell::job
