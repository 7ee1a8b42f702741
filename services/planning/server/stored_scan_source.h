// The cell's ScanSource: processed scans read from the scan service's data directory (one cell
// shares a volume; scan_store.h has the layout). The one place the planning service meets the
// scan service's storage.
//
//   StoredScanSource scans(options.scan_data_dir);
//   absl::StatusOr<PlanOutcome> plan = PlanPath(options, scans, request);
#pragma once

#include <string>

#include "services/planning/server/scan_source.h"

namespace inkcell::planning_server {

class StoredScanSource final : public ScanSource {
 public:
  /// `scan_data_dir`: the scan service's --data-dir.
  explicit StoredScanSource(std::string scan_data_dir) : dir_(std::move(scan_data_dir)) {}
  /// scan_server::LoadStoredScan's codes.
  absl::StatusOr<PlanningScan> Load(absl::string_view scan_result_id) const override;

 private:
  const std::string dir_;
};

}  // namespace inkcell::planning_server
