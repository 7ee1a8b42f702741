// The job service's gRPC API (proto/inkcell/v1/job.proto) over the job core: every unary handler
// runs its store work on the bounded pool through rpc::OffloadUnary (RESOURCE_EXHAUSTED when
// full, deadline and cancel checked, one log line per call) and finishes the call from there, so
// no reactor thread ever waits on SQLite; WatchJob streams run on a thread each, at most
// `max_watchers` at a time.
//
// Every id a call carries is checked at the boundary (common/ids.h): ball ids, job ids and
// recipe names are ids, never paths; request ids are 1–128 printable characters. A scan_path
// must lie beneath the scan root (scan_path.h). Free text a client adds (a cancel reason, an
// operator's note) is kept to 200 characters in the job's reason, and no error quotes more
// than 200 characters of what a client sent.
//
//   JobServiceImpl service(store, runner, pool, {});
//   builder.RegisterService(&service);
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>

#include "absl/status/status.h"
#include "common/rpc/worker_pool.h"
#include "inkcell/v1/job.grpc.pb.h"
#include "services/job/core/artifact_holds.h"
#include "services/job/core/job_runner.h"
#include "services/job/core/notifying_job_store.h"

namespace inkcell::job {

/// Where scans are unless jobd is told otherwise (--scan-root): the scan service's file root in
/// deploy/compose.yaml (its DATA_DIR/files with --data-dir=/data/scan). jobd sends the scan
/// service ROOT/REL, so the two roots must be the same directory; when they are not, the scan
/// service refuses the path (outside its root) rather than read another file of that name.
inline constexpr const char* kDefaultScanRoot = "/data/scan/files";

/// Who makes a call: the bearer token's name and role (both empty on a server without tokens).
struct CallerIdentity {
  std::string name;
  std::string role;
};

/// One state-changing call as the audit trail records it (audit_record.h). The handler fills in
/// who, from where, the method and the target it names; the work sets `record.message` to what
/// it does and, when it writes a change, hands `record` to the store with that change and sets
/// `written`. Otherwise the handler appends the record on its own with the call's result.
struct AuditedCall {
  AuditRecord record;
  bool written = false;
  /// "by NAME (ROLE) from PEER" ("from PEER" without tokens), for the reason of a change.
  std::string Who() const;
};

struct JobServiceOptions {
  int max_watchers = 64;  ///< concurrent WatchJob streams
  /// CreateJob's scan_path must name a file beneath this absolute directory (scan_path.h).
  std::string scan_root = kDefaultScanRoot;
  /// How long a watch waits for a change before checking for cancellation again.
  absl::Duration watch_poll = absl::Milliseconds(250);
  /// Who makes a call, for the audit trail and the reason of the changes an operator makes
  /// ("by shift-lead (operator) from ipv4:10.0.0.7:51234"); empty = nobody is named, only the
  /// peer address. rpc::Server::Identify in jobd.
  std::function<CallerIdentity(const grpc::ServerContextBase&)> caller = {};
  /// Where the stages keep each kind of a job's artifacts (artifact_holds.h), for
  /// ReleaseArtifacts; empty: this job service holds nothing and refuses it.
  HoldDirs hold_dirs = {};
};

/// Core job → API job (metrics unpacked from the job's metrics JSON).
v1::Job ToProto(const Job& job);
v1::JobEvent ToProto(const JobEvent& event);
v1::AuditRecord ToProto(const AuditRecord& record);
v1::JobState ToProto(JobState state);
/// UNSPECIFIED → nullopt.
std::optional<JobState> FromProto(v1::JobState state);

class JobServiceImpl final : public v1::JobService::CallbackService {
 public:
  /// All references must outlive the service.
  JobServiceImpl(NotifyingJobStore& store, JobRunner& runner, rpc::WorkerPool& pool,
                 JobServiceOptions options);
  ~JobServiceImpl() override;

  /// Ends every watch stream (server shutdown).
  void Shutdown();
  /// WatchJob streams open now.
  int active_watchers() const { return watchers_.load(); }

  grpc::ServerUnaryReactor* CreateJob(grpc::CallbackServerContext* ctx,
                                      const v1::CreateJobRequest* req,
                                      v1::CreateJobResponse* resp) override;
  grpc::ServerUnaryReactor* GetJob(grpc::CallbackServerContext* ctx, const v1::GetJobRequest* req,
                                   v1::Job* resp) override;
  grpc::ServerUnaryReactor* ListJobs(grpc::CallbackServerContext* ctx,
                                     const v1::ListJobsRequest* req,
                                     v1::ListJobsResponse* resp) override;
  grpc::ServerUnaryReactor* ListPlantJobs(grpc::CallbackServerContext* ctx,
                                          const v1::ListJobsRequest* req,
                                          v1::ListJobsResponse* resp) override;
  grpc::ServerWriteReactor<v1::JobEvent>* WatchJob(grpc::CallbackServerContext* ctx,
                                                   const v1::WatchJobRequest* req) override;
  grpc::ServerUnaryReactor* ListJobEvents(grpc::CallbackServerContext* ctx,
                                          const v1::ListJobEventsRequest* req,
                                          v1::ListJobEventsResponse* resp) override;
  grpc::ServerUnaryReactor* CancelJob(grpc::CallbackServerContext* ctx,
                                      const v1::CancelJobRequest* req, v1::Job* resp) override;
  grpc::ServerUnaryReactor* ResolveInDoubt(grpc::CallbackServerContext* ctx,
                                           const v1::ResolveInDoubtRequest* req,
                                           v1::Job* resp) override;
  grpc::ServerUnaryReactor* ReleaseArtifacts(grpc::CallbackServerContext* ctx,
                                             const v1::ReleaseArtifactsRequest* req,
                                             v1::Job* resp) override;
  grpc::ServerUnaryReactor* CreateRecipe(grpc::CallbackServerContext* ctx,
                                         const v1::CreateRecipeRequest* req,
                                         v1::Recipe* resp) override;
  grpc::ServerUnaryReactor* GetRecipe(grpc::CallbackServerContext* ctx,
                                      const v1::GetRecipeRequest* req, v1::Recipe* resp) override;
  grpc::ServerUnaryReactor* ListRecipes(grpc::CallbackServerContext* ctx,
                                        const v1::ListRecipesRequest* req,
                                        v1::ListRecipesResponse* resp) override;
  grpc::ServerUnaryReactor* ListAudit(grpc::CallbackServerContext* ctx,
                                      const v1::ListAuditRequest* req,
                                      v1::ListAuditResponse* resp) override;

  /// The work behind each call, callable without gRPC (tests, the CLI). `call` is the call's
  /// audit record (see AuditedCall): a change is written with it.
  absl::StatusOr<v1::CreateJobResponse> DoCreateJob(const v1::CreateJobRequest& req,
                                                    AuditedCall& call);
  absl::StatusOr<v1::Job> DoCancelJob(const v1::CancelJobRequest& req, AuditedCall& call);
  absl::StatusOr<v1::Job> DoResolveInDoubt(const v1::ResolveInDoubtRequest& req, AuditedCall& call);
  absl::StatusOr<v1::Job> DoReleaseArtifacts(const v1::ReleaseArtifactsRequest& req,
                                             AuditedCall& call);
  absl::StatusOr<v1::Recipe> DoCreateRecipe(const v1::CreateRecipeRequest& req, AuditedCall& call);
  absl::StatusOr<v1::ListJobEventsResponse> DoListJobEvents(const v1::ListJobEventsRequest& req);
  absl::StatusOr<v1::ListAuditResponse> DoListAudit(const v1::ListAuditRequest& req);
  /// Records `call` when its work did not (a refusal, a replay) with the work's result
  /// `status`; a store that cannot take it is logged (the call's result stays `status`).
  void FinishAudit(AuditedCall& call, const absl::Status& status);

 private:
  class WatchReactor;
  // The call's audit record so far: who, from where, `method`, `target`.
  AuditedCall StartAudit(const grpc::ServerContextBase& ctx, const char* method,
                         const std::string& target) const;
  // Runs `work` on the pool like OffloadUnary and records the call (FinishAudit).
  grpc::ServerUnaryReactor* Audited(grpc::CallbackServerContext* ctx, const char* method,
                                    const std::string& target,
                                    std::function<absl::Status(AuditedCall&)> work);

  // ListJobs and ListPlantJobs: the same filter, over this cell's jobs or every cell's.
  grpc::ServerUnaryReactor* List(grpc::CallbackServerContext* ctx, const v1::ListJobsRequest* req,
                                 v1::ListJobsResponse* resp, bool all_cells);

  NotifyingJobStore& store_;
  JobRunner& runner_;
  rpc::WorkerPool& pool_;
  JobServiceOptions options_;
  std::atomic<int> watchers_{0};
  std::atomic<bool> shutting_down_{false};
};

}  // namespace inkcell::job
