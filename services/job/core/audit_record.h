// The audit trail of the job store (DESIGN.md §8): one record per state-changing call of the job
// service — who (the bearer token's name and role), from where, when, which method on which job
// or recipe, and the result. A call that changed something has its record written by the store
// in the same transaction as the change (NewJob::audit, TransitionRequest::audit, PutRecipe's
// audit): there is never a change without its record nor a record of a change that did not
// happen. A call that changed nothing (refused, or a replay) is appended on its own
// (JobStore::AppendAudit).
//
//   AuditRecord a;
//   a.identity = "shift-lead";  a.role = "operator";  a.peer = "ipv4:10.0.0.7:51234";
//   a.method = "CancelJob";     a.message = "cancelled";
//   TransitionRequest t = ...;  t.audit = a;        // target = the job id, code "OK"
//   (*store)->Transition(t);
//   AuditFilter f;  f.target = "J-00000000002a";  f.since_ms = now_ms - 3'600'000;  // last hour
//   absl::StatusOr<AuditPage> page = (*store)->ListAudit(f);   // newest first
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace inkcell::job {

/// One audited call. Times are Unix milliseconds (UTC). Text fields are capped by the store
/// (kMaxAuditFieldBytes, the message kMaxAuditMessageBytes), never refused for their length.
struct AuditRecord {
  std::int64_t seq = 0;    ///< assigned by the store: store-wide increasing
  std::int64_t at_ms = 0;  ///< when; the store sets it when 0
  std::string identity;    ///< the token's name ("shift-lead"); empty on a server without tokens
  std::string role;        ///< "mes", "operator", "admin", "plant"; empty without tokens
  std::string peer;        ///< where the call came from ("ipv4:10.0.0.7:51234")
  std::string method;      ///< the API method ("CancelJob")
  /// The job id or recipe name the call acted on; the store fills in a created job's id. May
  /// be empty (a CreateJob refused before it named a job).
  std::string target;
  std::string code = "OK";  ///< the result's canonical code name ("OK", "PERMISSION_DENIED")
  std::string message;      ///< the result in words
  std::string cell;         ///< the cell whose job service wrote it (PostgreSQL store), else ""
};

inline constexpr std::size_t kMaxAuditFieldBytes = 200;
inline constexpr std::size_t kMaxAuditMessageBytes = 1000;

struct AuditFilter {
  std::string target;        ///< only this job's (or recipe's) records when not empty
  bool newest_first = true;  ///< false: oldest first (a plant's collector reading on)
  /// 0 = from the newest (oldest); else the records with seq below (above) it.
  std::int64_t cursor = 0;
  std::int64_t page_size = 100;  ///< 1–1000
  /// A time window in Unix milliseconds: records at or after since_ms and before until_ms;
  /// 0 leaves that side open. A window that is empty (until_ms <= since_ms) is refused.
  std::int64_t since_ms = 0;
  std::int64_t until_ms = 0;
};

struct AuditPage {
  std::vector<AuditRecord> records;
  std::int64_t next_cursor = 0;  ///< the cursor of the next page; 0 on the last page
};

}  // namespace inkcell::job
