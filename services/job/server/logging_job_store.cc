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

}  // namespace inkcell::job
