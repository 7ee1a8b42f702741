// A JobStore that passes every call to another one: the base of the decorators that change a
// few calls (NotifyingJobStore, HoldingJobStore) and leave the rest alone.
//
//   class CountingJobStore final : public ForwardingJobStore {
//     using ForwardingJobStore::ForwardingJobStore;
//     absl::StatusOr<Job> Transition(const TransitionRequest& r) override { ...; return
//     inner().Transition(r); }
//   };
#pragma once

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "services/job/core/job_store.h"

namespace inkcell::job {

class ForwardingJobStore : public JobStore {
 public:
  explicit ForwardingJobStore(std::unique_ptr<JobStore> inner) : inner_(std::move(inner)) {}

  absl::StatusOr<CreateResult> CreateJob(const NewJob& job) override {
    return inner_->CreateJob(job);
  }
  absl::StatusOr<Job> GetJob(const std::string& job_id) override { return inner_->GetJob(job_id); }
  absl::StatusOr<Job> GetJobByRequestId(const std::string& request_id) override {
    return inner_->GetJobByRequestId(request_id);
  }
  absl::StatusOr<JobPage> ListJobs(const JobFilter& filter) override {
    return inner_->ListJobs(filter);
  }
  absl::StatusOr<Job> Transition(const TransitionRequest& request) override {
    return inner_->Transition(request);
  }
  absl::StatusOr<std::vector<JobEvent>> Events(const std::string& job_id, std::int64_t after_seq,
                                               std::int64_t limit) override {
    return inner_->Events(job_id, after_seq, limit);
  }
  absl::StatusOr<std::string> GetArtifact(const std::string& job_id,
                                          const std::string& kind) override {
    return inner_->GetArtifact(job_id, kind);
  }
  absl::StatusOr<std::vector<Job>> RecoverOnStart() override { return inner_->RecoverOnStart(); }
  absl::StatusOr<Recipe> PutRecipe(const std::string& name, const std::string& json,
                                   const AuditRecord* audit) override {
    return inner_->PutRecipe(name, json, audit);
  }
  absl::StatusOr<Recipe> GetRecipe(const std::string& name) override {
    return inner_->GetRecipe(name);
  }
  absl::StatusOr<std::vector<Recipe>> ListRecipes() override { return inner_->ListRecipes(); }
  absl::Status AppendAudit(const AuditRecord& record) override {
    return inner_->AppendAudit(record);
  }
  absl::StatusOr<AuditPage> ListAudit(const AuditFilter& filter) override {
    return inner_->ListAudit(filter);
  }
  absl::StatusOr<std::vector<std::pair<std::string, std::int64_t>>> CountByState() override {
    return inner_->CountByState();
  }

 protected:
  JobStore& inner() { return *inner_; }

 private:
  std::unique_ptr<JobStore> inner_;
};

}  // namespace inkcell::job
