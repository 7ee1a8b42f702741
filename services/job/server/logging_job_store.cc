#include "services/job/server/logging_job_store.h"

#include <string>

#include "absl/strings/str_cat.h"
#include "common/rpc/log.h"

namespace inkcell::job {

absl::StatusOr<Job> LoggingJobStore::Transition(const TransitionRequest& request) {
  absl::StatusOr<Job> j = ForwardingJobStore::Transition(request);
  if (!j.ok()) return j;
  const std::string what =
      request.note ? absl::StrCat("noted (", JobStateName(j->state), ")")
                   : absl::StrCat(JobStateName(request.from), " → ", JobStateName(j->state));
  const bool look =
      !request.note && (j->state == JobState::kFailed || j->state == JobState::kInDoubt);
  rpc::LogFields f;
  f.job_id = j->id;
  f.ball_id = j->ball_id;
  f.detail = request.reason;
  rpc::Log(look ? rpc::LogLevel::kWarning : rpc::LogLevel::kInfo, what, f);
  return j;
}

absl::StatusOr<std::vector<Job>> LoggingJobStore::RecoverOnStart() {
  absl::StatusOr<std::vector<Job>> resumed = ForwardingJobStore::RecoverOnStart();
  if (!resumed.ok()) return resumed;
  // Every IN_DOUBT job, page by page (a cell left unattended can hold more than a page).
  JobFilter f;
  f.state = JobState::kInDoubt;
  f.page_size = 1000;
  do {
    absl::StatusOr<JobPage> doubt = ForwardingJobStore::ListJobs(f);
    if (!doubt.ok()) {
      // Recovery itself succeeded; only the list for the log failed: say so, do not hide it.
      rpc::LogFields lf;
      lf.detail = std::string(doubt.status().message());
      rpc::Log(rpc::LogLevel::kWarning, "could not list the IN_DOUBT jobs to log them", lf);
      break;
    }
    for (const Job& j : doubt->jobs) {
      rpc::LogFields lf;
      lf.job_id = j.id;
      lf.ball_id = j.ball_id;
      lf.detail = j.reason;
      rpc::Log(rpc::LogLevel::kWarning, "IN_DOUBT, waiting for an operator", lf);
    }
    f.page_token = doubt->next_page_token;
  } while (!f.page_token.empty());
  return resumed;
}

}  // namespace inkcell::job
