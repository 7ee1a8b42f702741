// The operation ledger: every execution carries an operation id, recorded durably before
// anything moves, and an id that was recorded once is refused for ever after — also after a
// restart, since the record is a file — so a retried request can never ink a ball twice.
// Dry runs are not recorded (nothing moves).
//
// Layout under the ledger's directory: ops/<sha256(operation_id)[0:32]>.json (operation_id,
// trajectory_id, state started|refused|completed|stopped, reason, feedback_csv_path, times in
// unix ms) and executions/<same hash>/ for the execution's feedback.
//
//   INKCELL_ASSIGN_OR_RETURN(auto ledger, OperationLedger::Open({.dir = "inkcell-data"}));
//   INKCELL_ASSIGN_OR_RETURN(OperationLedger::Entry e, ledger->Begin("op-17", "T-3fa2"));
//   ... execute ...
//   ledger->Finish(e, "completed", "", e.feedback_csv_path);
//   ledger->Begin("op-17", "T-3fa2");  // ALREADY_EXISTS: "... already ran (completed) ..."
#pragma once

#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace inkcell::motion_exec {

struct LedgerOptions {
  std::string dir = {};  ///< holds ops/ and executions/ (created)
  /// INVALID_ARGUMENT for an empty dir.
  absl::Status Validate() const;
};

class OperationLedger {
 public:
  /// Creates DIR/ops and DIR/executions. PERMISSION_DENIED when they cannot be created.
  static absl::StatusOr<std::unique_ptr<OperationLedger>> Open(const LedgerOptions& options);

  /// An operation that has begun.
  struct Entry {
    std::string operation_id;
    std::string trajectory_id;
    std::string hash;               ///< sha256(operation_id)[0:32], the file names
    std::string record_path;        ///< DIR/ops/<hash>.json
    std::string feedback_csv_path;  ///< DIR/executions/<hash>/feedback.csv (its dir created)
    std::int64_t started_unix_ms = 0;
  };

  /// INVALID_ARGUMENT unless the id has 1–256 bytes.
  static absl::Status CheckOperationId(absl::string_view operation_id);

  /// Records `operation_id` as started, durably, and only if it was never recorded: the record is
  /// created exclusively (link(2) of a synced temporary file), so of two concurrent callers —
  /// also in two processes — one wins. ALREADY_EXISTS naming the id and what happened to it.
  absl::StatusOr<Entry> Begin(absl::string_view operation_id, absl::string_view trajectory_id);
  /// Replaces the record with its outcome (state "refused", "completed" or "stopped"). The id
  /// stays used whatever happens here.
  absl::Status Finish(const Entry& entry, absl::string_view state, absl::string_view reason,
                      absl::string_view feedback_csv_path = "");

  const std::string& dir() const { return dir_; }

 private:
  explicit OperationLedger(std::string dir) : dir_(std::move(dir)) {}
  std::string dir_;
};

}  // namespace inkcell::motion_exec
