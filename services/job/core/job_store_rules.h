// The parts of the JobStore contract (job_store.h) that are not SQL, shared by the SQLite and the
// PostgreSQL store so both check the same inputs, refuse with the same codes and messages and
// merge metrics the same way. Internal to services/job/core.
//
//   INKCELL_RETURN_IF_ERROR(CheckNewJob(nj));
//   absl::StatusOr<Job> cur = ...;                       // the row, read in the transaction
//   INKCELL_ASSIGN_OR_RETURN(Job next, TransitionedJob(*std::move(cur), request));
#pragma once

#include <cstdint>
#include <random>
#include <string>

#include "absl/status/status.h"
#include "services/job/core/job_store.h"

namespace inkcell::job {

/// The reason written on a job found EXECUTING by RecoverOnStart.
extern const char* const kInDoubtAfterRestartReason;
/// The states RecoverOnStart returns to resume, as an SQL list: ('REGISTERED',...,'INSPECTED').
extern const char* const kResumableStatesSql;

/// Unix milliseconds now.
std::int64_t NowMs();
/// A new job id: "J-" + 12 hex digits.
std::string NewJobId(std::mt19937_64& rng);

/// CreateJob's field checks (INVALID_ARGUMENT naming the field).
absl::Status CheckNewJob(const NewJob& job);
/// The job CreateJob records for `job`: REGISTERED, version 1, reason "created", made now (no
/// id, no cell yet).
Job JobCreatedFrom(const NewJob& job);
/// OK when `existing` (made by the same request id) is the same job as `job`; ALREADY_EXISTS
/// naming the request id and the job otherwise.
absl::Status CheckSameRequest(const Job& existing, const NewJob& job);

/// Transition's input checks before anything is read: metrics a JSON object, artifact kinds and
/// sizes (INVALID_ARGUMENT).
absl::Status CheckTransitionInput(const TransitionRequest& request);
/// Compare-and-set against the job as read in the transaction: ABORTED for another version,
/// FAILED_PRECONDITION when the job is not in `from` or `from → to` is not legal. Otherwise the
/// job as the transition leaves it (state, reason, merged metrics, updated now), still at the
/// version it had: the store writes it where the version is still that one, then adds 1.
absl::StatusOr<Job> TransitionedJob(Job current, const TransitionRequest& request);
/// ABORTED: the job changed between the read and the write.
absl::Status ChangedMeanwhile(const std::string& job_id);
/// `current` with the top-level keys of `patch` replaced (patch empty: `current` unchanged; a
/// current value that is not an object counts as {}). `patch` passed CheckTransitionInput.
std::string MergeMetrics(const std::string& current, const std::string& patch);

/// ListJobs' checks: page size 1–1000 and a token this store issued; sets `*after_n` to the
/// position the page starts after (0 without a token).
absl::Status CheckListFilter(const JobFilter& filter, std::int64_t* after_n);
/// The token of the page after the row at position `n`.
std::string PageTokenAfter(std::int64_t n);
/// Events' limit check (1–100000).
absl::Status CheckEventsLimit(std::int64_t limit);

/// The record a store writes for `record`: every text field made safe and capped
/// (ClientText, kMaxAuditFieldBytes; the message kMaxAuditMessageBytes), the target
/// `default_target` when empty, the time now when 0, the code "OK" when empty.
AuditRecord BoundedAudit(const AuditRecord& record, const std::string& default_target);
/// ListAudit's checks: page size 1–1000, cursor >= 0 (INVALID_ARGUMENT).
absl::Status CheckAuditFilter(const AuditFilter& filter);

/// NOT_FOUND messages, the same from every store.
absl::Status JobNotFound(const std::string& job_id);
absl::Status RequestIdNotFound(const std::string& request_id);
absl::Status ArtifactNotFound(const std::string& job_id, const std::string& kind);
absl::Status RecipeNotFound(const std::string& name);

}  // namespace inkcell::job
