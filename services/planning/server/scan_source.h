// Where the planning service gets its scans: an interface, so the plan store knows what planning
// needs of a processed scan and nothing of how or where the scan service keeps it. The cell's
// implementation reads the scan service's store (stored_scan_source.h); tests can hand in scans
// directly.
//
//   StoredScanSource scans("/var/lib/inkcell");                 // the scan service's --data-dir
//   absl::StatusOr<PlanningScan> s = scans.Load("sr-0123...");  // groove points in B, mm
#pragma once

#include <string>
#include <vector>

#include "Eigen/Geometry"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace inkcell::planning_server {

/// What planning needs of a processed scan.
struct PlanningScan {
  std::string recipe;  ///< the recipe's name the scan was processed with
  Eigen::Vector3d center_S = Eigen::Vector3d::Zero();  ///< fitted sphere centre in S, mm
  double radius_mm = 0;
  Eigen::Isometry3d T_S_B = Eigen::Isometry3d::Identity();
  double scan_total_ms = 0;                ///< the scan stage's wall time
  std::vector<Eigen::Vector3f> groove_B;   ///< groove points, ball frame B, mm
  std::vector<Eigen::Vector3f> cleaned_B;  ///< cleaned cloud, B, mm (for the preview)
};

class ScanSource {
 public:
  virtual ~ScanSource() = default;
  /// The processed scan `scan_result_id`: INVALID_ARGUMENT naming scan_result_id for a malformed
  /// id, NOT_FOUND when there is no such scan, DATA_LOSS when it is damaged. Thread-safe.
  virtual absl::StatusOr<PlanningScan> Load(absl::string_view scan_result_id) const = 0;
};

}  // namespace inkcell::planning_server
