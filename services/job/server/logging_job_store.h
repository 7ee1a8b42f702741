// A JobStore decorator that logs every state change of a job as one line in words, the ball
// first (common/rpc/log.h): what the operator of a cell reads to follow each ball.
//
//   auto logged = std::make_unique<LoggingJobStore>(std::move(store));
//   // ... a transition SCANNED -> PLANNED of ball B-7 logs
//   // 2026-01-05T10:00:03.120Z info  ball B-7, job J-00000000002a: PLANNED: 3 curves ...
//   //   [inkcell-jobd]
//
// FAILED and IN_DOUBT are warnings (someone should look), everything else info; a note (an
// event without a state change) says "noted". A refused or failed write logs nothing here: the
// caller reports it.
#pragma once

#include <memory>
#include <vector>

#include "services/job/core/forwarding_job_store.h"

namespace inkcell::job {

class LoggingJobStore final : public ForwardingJobStore {
 public:
  using ForwardingJobStore::ForwardingJobStore;

  absl::StatusOr<Job> Transition(const TransitionRequest& request) override;
  /// Also logs every job IN_DOUBT after the recovery (those it made and those still waiting
  /// from before), each as a warning: an operator must resolve them.
  absl::StatusOr<std::vector<Job>> RecoverOnStart() override;
};

}  // namespace inkcell::job
