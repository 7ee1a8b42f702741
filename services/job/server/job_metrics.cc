#include "services/job/server/job_metrics.h"

#include <chrono>

#include "nlohmann/json.hpp"
#include "services/job/core/job_state.h"

namespace inkcell::job {

namespace {

constexpr std::int64_t kHourMs = 3'600'000;

constexpr JobState kAllStates[] = {
    JobState::kRegistered, JobState::kScanned,   JobState::kPlanned, JobState::kExecuting,
    JobState::kExecuted,   JobState::kInspected, JobState::kPassed,  JobState::kRejected,
    JobState::kFailed,     JobState::kCancelled, JobState::kInDoubt,
};

std::int64_t WallClockMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace

MetricsJobStore::MetricsJobStore(std::unique_ptr<JobStore> inner,
                                 std::function<std::int64_t()> now_ms)
    : inner_(std::move(inner)), now_ms_(now_ms ? std::move(now_ms) : WallClockMs) {}

absl::StatusOr<std::unique_ptr<MetricsJobStore>> MetricsJobStore::Create(
    std::unique_ptr<JobStore> inner, metrics::Registry& registry,
    std::function<std::int64_t()> now_ms) {
  std::unique_ptr<MetricsJobStore> s(new MetricsJobStore(std::move(inner), std::move(now_ms)));
  MetricsJobStore* self = s.get();
  if (absl::Status st = registry.AddGaugeCallback(
          "inkcell_jobs", "Jobs in the store per state.", {"state"},
          [self] {
            std::vector<metrics::GaugeSample> out;
            absl::StatusOr<std::vector<std::pair<std::string, std::int64_t>>> counts =
                self->inner_->CountByState();
            if (!counts.ok()) return out;  // no samples: the store could not say
            for (JobState state : kAllStates) {
              double n = 0;
              for (const auto& [name, count] : *counts) {
                if (name == JobStateName(state)) n = static_cast<double>(count);
              }
              out.push_back({{JobStateName(state)}, n});
            }
            return out;
          });
      !st.ok()) {
    return st;
  }
  auto transitions = registry.AddCounter("inkcell_job_transitions_total",
                                         "Job state changes made by this job service.", {"to"});
  if (!transitions.ok()) return transitions.status();
  auto finished = registry.AddCounter(
      "inkcell_job_balls_finished_total",
      "Jobs that reached a final state (PASSED, REJECTED, FAILED, CANCELLED) in this process.",
      {"result"});
  if (!finished.ok()) return finished.status();
  if (absl::Status st = registry.AddGaugeCallback(
          "inkcell_job_balls_per_hour",
          "Balls inspected (PASSED or REJECTED) in the trailing hour by this process.", {},
          [self] {
            return std::vector<metrics::GaugeSample>{{{}, self->BallsPerHour()}};
          });
      !st.ok()) {
    return st;
  }
  auto coverage =
      registry.AddHistogram("inkcell_job_coverage_ratio",
                            "Coverage of the inspected balls, |ink ∩ groove| / |groove| (0..1).",
                            {"recipe"}, metrics::kRatioBuckets);
  if (!coverage.ok()) return coverage.status();
  auto overflow =
      registry.AddHistogram("inkcell_job_overflow_ratio",
                            "Overflow of the inspected balls, |ink \\ groove| / |ink| (0..1).",
                            {"recipe"}, metrics::kRatioBuckets);
  if (!overflow.ok()) return overflow.status();
  s->transitions_ = *transitions;
  s->finished_ = *finished;
  s->coverage_ = *coverage;
  s->overflow_ = *overflow;
  return s;
}

double MetricsJobStore::BallsPerHour() {
  const std::int64_t now = now_ms_();
  std::lock_guard<std::mutex> lock(mu_);
  while (!finished_ms_.empty() && finished_ms_.front() <= now - kHourMs) finished_ms_.pop_front();
  return static_cast<double>(finished_ms_.size());
}

void MetricsJobStore::Observe(const Job& job) {
  transitions_->With({JobStateName(job.state)}).Inc();
  if (!IsTerminal(job.state)) return;
  finished_->With({JobStateName(job.state)}).Inc();
  if (job.state != JobState::kPassed && job.state != JobState::kRejected) return;
  {
    std::lock_guard<std::mutex> lock(mu_);
    finished_ms_.push_back(now_ms_());
  }
  const nlohmann::json m = nlohmann::json::parse(job.metrics_json, nullptr, false);
  if (!m.is_object()) return;
  if (m.contains("coverage") && m["coverage"].is_number()) {
    coverage_->With({job.recipe}).Observe(m["coverage"].get<double>());
  }
  if (m.contains("overflow_of_ink") && m["overflow_of_ink"].is_number()) {
    overflow_->With({job.recipe}).Observe(m["overflow_of_ink"].get<double>());
  }
}

absl::StatusOr<CreateResult> MetricsJobStore::CreateJob(const NewJob& job) {
  absl::StatusOr<CreateResult> r = inner_->CreateJob(job);
  if (r.ok() && r->created) transitions_->With({JobStateName(r->job.state)}).Inc();
  return r;
}

absl::StatusOr<Job> MetricsJobStore::Transition(const TransitionRequest& request) {
  absl::StatusOr<Job> j = inner_->Transition(request);
  if (j.ok()) Observe(*j);
  return j;
}

absl::StatusOr<std::vector<Job>> MetricsJobStore::RecoverOnStart() {
  return inner_->RecoverOnStart();
}

absl::StatusOr<Job> MetricsJobStore::GetJob(const std::string& job_id) {
  return inner_->GetJob(job_id);
}
absl::StatusOr<Job> MetricsJobStore::GetJobByRequestId(const std::string& request_id) {
  return inner_->GetJobByRequestId(request_id);
}
absl::StatusOr<JobPage> MetricsJobStore::ListJobs(const JobFilter& filter) {
  return inner_->ListJobs(filter);
}
absl::StatusOr<std::vector<JobEvent>> MetricsJobStore::Events(const std::string& job_id,
                                                              std::int64_t after_seq,
                                                              std::int64_t limit) {
  return inner_->Events(job_id, after_seq, limit);
}
absl::StatusOr<std::string> MetricsJobStore::GetArtifact(const std::string& job_id,
                                                         const std::string& kind) {
  return inner_->GetArtifact(job_id, kind);
}
absl::StatusOr<Recipe> MetricsJobStore::PutRecipe(const std::string& name, const std::string& json,
                                                  const AuditRecord* audit) {
  return inner_->PutRecipe(name, json, audit);
}
absl::Status MetricsJobStore::AppendAudit(const AuditRecord& record) {
  return inner_->AppendAudit(record);
}
absl::StatusOr<AuditPage> MetricsJobStore::ListAudit(const AuditFilter& filter) {
  return inner_->ListAudit(filter);
}
absl::StatusOr<Recipe> MetricsJobStore::GetRecipe(const std::string& name) {
  return inner_->GetRecipe(name);
}
absl::StatusOr<std::vector<Recipe>> MetricsJobStore::ListRecipes() { return inner_->ListRecipes(); }
absl::StatusOr<std::vector<std::pair<std::string, std::int64_t>>> MetricsJobStore::CountByState() {
  return inner_->CountByState();
}

}  // namespace inkcell::job
