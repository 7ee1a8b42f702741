// The scan service's storage and request flow, without gRPC (the server in scan_service.h only
// translates protos). Everything lives under one data directory:
//
//   DIR/uploads/<key>.bin   the bytes of an upload (key: 32 hex of the scan_id's SHA-256)
//   DIR/uploads/<key>.json  its header, written after the bytes: present ⇒ the upload is whole
//   DIR/scans/<scan_result_id>/scan.json      the scan stage's contract (scan_artifact.h) plus
//                                             scan_result_id, recipe_params, input, files
//   DIR/scans/<scan_result_id>/groove_B.ply   groove points, ball frame B, mm (for planning)
//   DIR/scans/<scan_result_id>/cleaned_B.ply  cleaned cloud, frame B, mm (for the preview)
//
// Uploads stream into a temporary file and are renamed when the size and SHA-256 check out, and
// a result directory is built under a temporary name and renamed: nothing is ever half-written.
// scan_result_id = "sr-" + 32 hex of SHA-256(input bytes' SHA-256, layout, recipe, units), so
// the same scan with the same recipe and units always names the same result, and a repeat
// returns the stored one without recomputing.
//
//   inkcell::scan_server::ScanStoreOptions o{.data_dir = "/var/lib/inkcell"};
//   INKCELL_RETURN_IF_ERROR(inkcell::scan_server::PrepareDataDir(o));
//   auto w = inkcell::scan_server::UploadWriter::Begin(o, header);   // then Append, Commit
//   auto r = inkcell::scan_server::ProcessScan(o, {.scan_id = "scan-42"});
#pragma once

#include <cstdint>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "Eigen/Geometry"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/recipe.h"
#include "common/sha256.h"
#include "nlohmann/json.hpp"
#include "services/scan/core/scan_stage.h"

namespace inkcell::scan_server {

struct ScanStoreOptions {
  std::string data_dir;                       ///< required; created when missing
  std::uint64_t max_points = 20'000'000;      ///< larger uploads/files → RESOURCE_EXHAUSTED
  std::uint64_t max_file_bytes = 1ull << 30;  ///< whole-file uploads and file_path sources
  /// file_path sources are opened beneath this directory and nowhere else (common/file_root.h:
  /// no symlink out, no "..", no FIFO or device). Empty = DATA_DIR/files, created when missing.
  std::string file_root;

  /// The file root in force: `file_root`, or DATA_DIR/files when that is empty.
  std::string EffectiveFileRoot() const;

  /// INVALID_ARGUMENT naming the flag (--data-dir, --max-points).
  absl::Status Validate() const;
};

/// Creates DIR/uploads and DIR/scans (and DIR/files when it is the file root).
absl::Status PrepareDataDir(const ScanStoreOptions& options);

/// How uploaded bytes are laid out (the API's CloudLayout).
enum class UploadLayout { kXyzF32Le, kFile };
const char* UploadLayoutName(UploadLayout layout);  ///< "xyz_f32_le", "file"

/// An upload's header (the API's ScanHeader, validated).
struct UploadInfo {
  std::string scan_id;  ///< 1–128 printable ASCII characters
  std::string ball_id;
  std::uint64_t point_count = 0;  ///< exact for kXyzF32Le; informational for kFile
  std::uint64_t total_bytes = 0;
  UploadLayout layout = UploadLayout::kXyzF32Le;
  scan::Units units = scan::Units::kAuto;
  std::string sha256_hex;  ///< of all chunk bytes, lower-case hex
};

/// Receives one upload into a temporary file.
class UploadWriter {
 public:
  /// Checks the header before anything is stored: scan_id, point_count (RESOURCE_EXHAUSTED
  /// above max_points), total_bytes = point_count × 12 for kXyzF32Le (≤ max_file_bytes for
  /// kFile), sha256_hex; ALREADY_EXISTS when scan_id was uploaded with another SHA-256. Errors
  /// name the header field ("header.total_bytes: ...").
  static absl::StatusOr<std::unique_ptr<UploadWriter>> Begin(const ScanStoreOptions& options,
                                                             UploadInfo info);
  /// Removes the temporary file unless committed.
  ~UploadWriter();
  UploadWriter(const UploadWriter&) = delete;
  UploadWriter& operator=(const UploadWriter&) = delete;

  /// Appends a chunk. INVALID_ARGUMENT when the running total passes header.total_bytes.
  absl::Status Append(absl::string_view chunk);
  /// Checks the byte count and the SHA-256 and moves the upload into place. INVALID_ARGUMENT
  /// naming header.total_bytes or header.sha256_hex on a mismatch; ALREADY_EXISTS when the same
  /// scan_id was committed meanwhile with other content. The same content again is OK.
  absl::StatusOr<UploadInfo> Commit();

  std::uint64_t received_bytes() const { return received_; }
  const UploadInfo& info() const { return info_; }

 private:
  UploadWriter(const ScanStoreOptions& options, UploadInfo info);
  ScanStoreOptions options_;
  UploadInfo info_;
  std::string tmp_path_;
  std::FILE* file_ = nullptr;
  Sha256 sha_;
  std::uint64_t received_ = 0;
  bool committed_ = false;
};

/// The committed upload of `scan_id`; NOT_FOUND when there is none.
absl::StatusOr<UploadInfo> FindUpload(const ScanStoreOptions& options, absl::string_view scan_id);

/// One ProcessScan: exactly one of scan_id / file_path.
struct ProcessRequest {
  std::string scan_id;
  std::string file_path;
  std::string recipe;                ///< built-in recipe name; "" = "size5"
  std::optional<scan::Units> units;  ///< required for file_path; for uploads must match or be unset
};

struct ProcessOutcome {
  std::string scan_result_id;
  std::string dir;        ///< DIR/scans/<scan_result_id> (absolute when data_dir is)
  nlohmann::json scan;    ///< the stored scan.json
  bool reused = false;    ///< true: the stored result was returned, nothing was computed
  double compute_ms = 0;  ///< read + scan stage + write, 0 when reused
};

/// Resolves the source (NOT_FOUND for an unknown scan_id or a missing file; INVALID_ARGUMENT for
/// a path outside file_root or an unreadable cloud, naming the field), derives scan_result_id
/// and returns the stored result, or runs the scan stage and stores it. The scan stage's errors
/// pass through (INVALID_ARGUMENT, FAILED_PRECONDITION/OUT_OF_RANGE when no ball is found).
absl::StatusOr<ProcessOutcome> ProcessScan(const ScanStoreOptions& options,
                                           const ProcessRequest& request);

/// True for "sr-" followed by 32 lower-case hex characters.
bool IsScanResultId(absl::string_view id);

/// A stored scan result read back, for the planning service.
struct StoredScan {
  nlohmann::json scan;      ///< scan.json
  std::string recipe;       ///< recipe name it was processed with
  scan::ScanResult result;  ///< sphere, T_S_B, units, counts, timings, groove_B, cleaned_B
};

/// Reads DIR/scans/<id>. INVALID_ARGUMENT naming scan_result_id for a malformed id, NOT_FOUND
/// when there is no such result, DATA_LOSS when its files are unreadable or scan.json is not the
/// contract (scan_artifact.h: unknown schema, a missing or mistyped member, named).
absl::StatusOr<StoredScan> LoadStoredScan(const std::string& data_dir, absl::string_view id);

}  // namespace inkcell::scan_server
