// feedback.csv, the motion stage's record of an execution: what the drives fed back each cycle.
// Owned by the execution layer: written by the execution session (the motion service) and
// `inkcell execute` from the executor's ExecutionResult (services/motion/ethercat/
// execution_result.h), read by the renderer and the simulated camera. One writer and one reader,
// so they cannot drift.
//
//   # inkcell.feedback/1
//   t,q1,q2,q3,q4,q5,q6,q7,valve,target_q1,...,target_q7,wkc,status
//   0.000000,0.100000000,...,0,0.100000000,...,21,move
//
// t in s since the first recorded cycle (6 decimals), q and targets in rad (9 decimals; q7 the
// turntable), valve 0/1, wkc the cycle's working counter, status the row's phase (move, run,
// settle, stop, disable). The first line carries the schema; reading refuses another version,
// another header and any short, non-numeric, non-finite or out-of-range field, naming line and
// column. A file whose first line is the column header predates the schema line; it has the
// version-1 layout and is read as version 1, flagged schema_inferred.
//
//   INKCELL_RETURN_IF_ERROR(motion_exec::WriteFeedbackCsv("feedback.csv", *result));
//   INKCELL_RETURN_IF_ERROR(motion_exec::WriteFeedbackCsv(reserved, *result));  // a ReservedFile
//   INKCELL_ASSIGN_OR_RETURN(motion_exec::FeedbackRecord fb,
//                            motion_exec::ReadFeedbackCsv("feedback.csv"));
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/disk_space.h"
#include "services/motion/ethercat/execution_result.h"

namespace inkcell::motion_exec {

/// The version this build writes and the only one it reads.
inline constexpr char kFeedbackSchema[] = "inkcell.feedback/1";

/// The column header of version 1.
std::string FeedbackCsvHeader();

/// feedback.csv read back.
struct FeedbackRecord {
  std::vector<ethercat::FeedbackRow> rows;  ///< FeedbackRow::sample is not stored: −1
  bool schema_inferred = false;  ///< the file had no schema line (written before versioning)
};

/// The text of feedback.csv for `result.feedback`.
std::string FeedbackCsvText(const ethercat::ExecutionResult& result);

/// An upper bound of the size of feedback.csv with `rows` rows (bytes): each row's numbers at
/// their widest for |q| < 1000 rad and t < 10^6 s. For reserving the space before a run.
std::uint64_t FeedbackCsvBytesBound(std::uint64_t rows);

/// Writes `result.feedback` into `file` and commits it: the text is formatted and written a
/// buffer (64 KiB) at a time, never held whole (a ball's record is 4-8 MB), and its bytes are
/// FeedbackCsvText's. ReservedFile's errors (RESOURCE_EXHAUSTED naming the directory when the
/// disk is full); on any error nothing is published.
absl::Status WriteFeedbackCsv(ReservedFile& file, const ethercat::ExecutionResult& result);

/// Writes `result.feedback` atomically to `path` (a temporary file beside it, streamed as above,
/// then a rename): NOT_FOUND for a missing directory, RESOURCE_EXHAUSTED naming the directory
/// when the disk is full, and nothing at `path` changes on an error.
absl::Status WriteFeedbackCsv(const std::string& path, const ethercat::ExecutionResult& result);

/// True when `text` begins like a feedback record (schema line or feedback header), so a reader
/// that also takes other CSVs (the renderer takes traj.csv too) can tell which contract applies.
bool LooksLikeFeedbackCsv(absl::string_view text);

/// Parses feedback.csv text; INVALID_ARGUMENT "<name>:<line>: ..." naming the column. Zero data
/// rows is a valid record (a run refused before its first cycle); time must increase.
absl::StatusOr<FeedbackRecord> ParseFeedbackCsv(absl::string_view text, absl::string_view name);
/// Reads feedback.csv: NOT_FOUND for a missing file, otherwise as ParseFeedbackCsv.
absl::StatusOr<FeedbackRecord> ReadFeedbackCsv(const std::string& path);

}  // namespace inkcell::motion_exec
